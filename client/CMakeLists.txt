# The fracrecon CLI: one file per subcommand (cmd_<name>.cc), registered in main.cc.
file(GLOB CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
# The remote commands (submit, status, ...) speak gRPC through the server's
# generated code (fracrecon_proto, server/CMakeLists.txt).
set(CLIENT_REMOTE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cmd_remote.cc ${CMAKE_CURRENT_SOURCE_DIR}/remote_client.cc)
if(NOT FRACRECON_WITH_SERVER)
  list(REMOVE_ITEM CLIENT_SOURCES ${CLIENT_REMOTE_SOURCES})
endif()
add_executable(fracrecon ${CLIENT_SOURCES})
target_compile_definitions(fracrecon PRIVATE FRACRECON_VERSION="${PROJECT_VERSION}")
target_link_libraries(fracrecon PRIVATE fracrecon_engine fracrecon_large_allocations fracrecon_warnings CLI11::CLI11
  spdlog::spdlog nlohmann_json::nlohmann_json)
if(FRACRECON_WITH_SERVER)
  find_package(OpenSSL REQUIRED)
  target_compile_definitions(fracrecon PRIVATE FRACRECON_WITH_REMOTE=1)
  target_link_libraries(fracrecon PRIVATE fracrecon_proto OpenSSL::Crypto)
endif()
