find_package(GTest REQUIRED)
include(GoogleTest)

# Where the shared real-data folder is; tests that need it skip with a message
# when it is absent.
get_filename_component(FRACRECON_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" ABSOLUTE)

# One executable per *_test.cc, linked against the module it tests.
# Labels: "unit" for tests/unit, "integration" for tests/integration.
function(fracrecon_add_tests dir label)
  cmake_parse_arguments(ARG "" "PATTERN;EXCLUDE" "LIBS" ${ARGN})
  if(NOT ARG_PATTERN)
    set(ARG_PATTERN "*_test.cc")
  endif()
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/${ARG_PATTERN})
  if(ARG_EXCLUDE)
    list(FILTER sources EXCLUDE REGEX "${ARG_EXCLUDE}")
  endif()
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    string(REPLACE "/" "_" prefix ${dir})
    set(target ${prefix}_${name})
    add_executable(${target} ${src})
    target_link_libraries(${target} PRIVATE ${ARG_LIBS} fracrecon_test_support fracrecon_large_allocations fracrecon_warnings
      GTest::gtest GTest::gtest_main GTest::gmock)
    # Prefix test names with the executable so `ctest -R io_dicom` selects by file.
    gtest_discover_tests(${target} TEST_PREFIX "${target}." PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endforeach()
endfunction()

add_library(fracrecon_test_support INTERFACE)
target_include_directories(fracrecon_test_support INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_definitions(fracrecon_test_support INTERFACE
  FRACRECON_SHARED_DIR="${FRACRECON_SHARED_DIR}"
  FRACRECON_BINARY_DIR="${CMAKE_BINARY_DIR}")

fracrecon_add_tests(unit/core unit LIBS fracrecon_core)
fracrecon_add_tests(unit/io unit LIBS fracrecon_io fracrecon_io_dicom)
fracrecon_add_tests(unit/phantom unit LIBS fracrecon_phantom)
fracrecon_add_tests(unit/evaluate unit LIBS fracrecon_evaluate fracrecon_phantom)
fracrecon_add_tests(unit/segment unit LIBS fracrecon_segment)
fracrecon_add_tests(unit/surface unit LIBS fracrecon_surface)
fracrecon_add_tests(unit/partition unit LIBS fracrecon_partition)
fracrecon_add_tests(unit/classify unit LIBS fracrecon_classify fracrecon_phantom fracrecon_pipeline fracrecon_io)
fracrecon_add_tests(unit/solve unit LIBS fracrecon_solve fracrecon_io)
fracrecon_add_tests(unit/analyze unit LIBS fracrecon_analyze)
fracrecon_add_tests(unit/pipeline unit LIBS fracrecon_pipeline)
fracrecon_add_tests(integration integration LIBS fracrecon_engine EXCLUDE "/server_[^/]*$")
if(FRACRECON_WITH_SERVER)
  fracrecon_add_tests(unit/server unit LIBS fracrecon_server_core)
  # The REST and TLS tests speak HTTP with Beast and make certificates with OpenSSL.
  find_package(OpenSSL REQUIRED)
  find_package(Boost 1.74 REQUIRED)
  fracrecon_add_tests(integration integration PATTERN "server_*_test.cc"
    LIBS fracrecon_server_api fracrecon_server_dicom fracrecon_io_dicom fracrecon_phantom
         Boost::headers OpenSSL::SSL OpenSSL::Crypto nlohmann_json::nlohmann_json)
  # server_cli_test runs the built CLI (bin/fracrecon) against the in-process server.
  if(TARGET integration_server_cli_test)
    add_dependencies(integration_server_cli_test fracrecon)
  endif()
  # These run the real fracrecond as a child process (SIGKILL restarts, memory
  # under hostile input, log output searched for patient data).
  foreach(name restart hostile_input phi)
    if(TARGET integration_server_${name}_test)
      add_dependencies(integration_server_${name}_test fracrecond)
    endif()
  endforeach()
  # Peers beyond C++ (tests/python): a Python gRPC client with stubs generated at
  # test time, and Debian's Orthanc pushing to the C-STORE SCP. Debian's python3
  # (its python3-grpcio); each skips (exit 77) with a message when what it needs is absent.
  find_program(FRACRECON_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(FRACRECON_SYSTEM_PYTHON3)
    foreach(name grpc_client orthanc)
      add_test(NAME integration_python_${name}
        COMMAND ${FRACRECON_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/python/${name}_test.py
          --fracrecond $<TARGET_FILE:fracrecond> --fracrecon $<TARGET_FILE:fracrecon>
          --proto ${PROJECT_SOURCE_DIR}/proto --work ${CMAKE_BINARY_DIR}/test-tmp/python_${name})
      set_tests_properties(integration_python_${name} PROPERTIES
        LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 900 ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
    endforeach()
  endif()
endif()
