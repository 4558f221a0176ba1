# libFuzzer targets (FRACRECON_FUZZ=ON, clang only; script/fuzz builds them in
# build-fuzz and runs each from a seed corpus the target writes itself):
#   fuzz_dicom_series   the DICOM front end: one or more uploaded files as a
#                       series directory through ScanDicomDirectory and
#                       ReadDicomSeries (what CommitSeries runs)
#   fuzz_rest_request   raw HTTP/1.1 bytes sent to an in-process RestServer over
#                       the real service core: Beast parsing, headers and
#                       tokens, path routing, Protobuf-JSON bodies, uploads
# The whole build is instrumented for coverage (root CMakeLists.txt) and runs
# under ASan + UBSan (FRACRECON_SANITIZE, forced on).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "FRACRECON_FUZZ needs clang: configure with CC=clang CXX=clang++")
endif()

add_executable(fuzz_dicom_series dicom_series_fuzzer.cc)
target_link_libraries(fuzz_dicom_series PRIVATE fracrecon_io_dicom fracrecon_warnings)
target_link_options(fuzz_dicom_series PRIVATE -fsanitize=fuzzer)

if(FRACRECON_WITH_SERVER)
  # The service core, the REST adapter and the DICOM adapter compiled into the
  # target itself, without the engine's pipeline stages (core/stages.cc) and
  # without gRPC's service: the target runs its own no-op stage, so the
  # ITK/VTK stages need not be built with the fuzzer (pipeline_stubs.cc stands in
  # for the few pipeline calls the core makes outside the stages).
  file(GLOB FUZZ_SERVER_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/server/core/*.cc
       ${PROJECT_SOURCE_DIR}/server/api/*.cc ${PROJECT_SOURCE_DIR}/server/dicom/*.cc)
  list(REMOVE_ITEM FUZZ_SERVER_SOURCES ${PROJECT_SOURCE_DIR}/server/core/stages.cc
       ${PROJECT_SOURCE_DIR}/server/api/grpc_service.cc)
  find_package(SQLite3 REQUIRED)
  find_package(OpenSSL REQUIRED)
  find_package(Boost 1.74 REQUIRED)
  add_executable(fuzz_rest_request rest_request_fuzzer.cc pipeline_stubs.cc ${FUZZ_SERVER_SOURCES})
  target_include_directories(fuzz_rest_request PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_rest_request PRIVATE fracrecon_core fracrecon_io_dicom fracrecon_proto
    fracrecon_warnings spdlog::spdlog TBB::tbb SQLite::SQLite3 OpenSSL::SSL OpenSSL::Crypto
    Boost::headers nlohmann_json::nlohmann_json DCMTK::dcmnet DCMTK::dcmdata)
  target_link_options(fuzz_rest_request PRIVATE -fsanitize=fuzzer)
endif()
