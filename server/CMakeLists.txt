# fracrecond: the reconstruction service (ARCHITECTURE §6).
#   fracrecon_proto       generated Protobuf + gRPC code of proto/fracrecon/v1 (one library)
#   fracrecon_server_core the protocol-free service core: job manager, stores, uploads
#   fracrecon_server_api  the gRPC and REST adapters over the core
#   fracrecon_server_dicom the DICOM C-STORE receiver (DCMTK) feeding the core
#   fracrecond            the composition root (main.cc)
find_package(Protobuf REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian 12's gRPC ships no usable CMake package for grpc++; pkg-config works.
pkg_check_modules(GRPCPP REQUIRED IMPORTED_TARGET grpc++)
find_program(FRACRECON_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
find_library(FRACRECON_GRPCPP_REFLECTION grpc++_reflection)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Boost 1.74 REQUIRED)  # Beast and Asio are header-only

set(FRACRECON_PROTO_ROOT ${PROJECT_SOURCE_DIR}/proto)
set(FRACRECON_PROTO_GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${FRACRECON_PROTO_GEN})
set(PROTO_SOURCES)
foreach(name result reconstruction)
  set(proto ${FRACRECON_PROTO_ROOT}/fracrecon/v1/${name}.proto)
  set(out ${FRACRECON_PROTO_GEN}/fracrecon/v1/${name})
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND protobuf::protoc --proto_path=${FRACRECON_PROTO_ROOT}
            --cpp_out=${FRACRECON_PROTO_GEN} --grpc_out=${FRACRECON_PROTO_GEN}
            --plugin=protoc-gen-grpc=${FRACRECON_GRPC_CPP_PLUGIN} ${proto}
    DEPENDS ${proto} protobuf::protoc
    COMMENT "protoc ${name}.proto")
  list(APPEND PROTO_SOURCES ${out}.pb.cc ${out}.grpc.pb.cc)
endforeach()
# Generated code builds without the project's warning flags (it is not ours).
add_library(fracrecon_proto STATIC ${PROTO_SOURCES})
target_include_directories(fracrecon_proto SYSTEM PUBLIC ${FRACRECON_PROTO_GEN})
target_link_libraries(fracrecon_proto PUBLIC protobuf::libprotobuf PkgConfig::GRPCPP)

file(GLOB SERVER_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cc)
add_library(fracrecon_server_core STATIC ${SERVER_CORE_SOURCES})
target_include_directories(fracrecon_server_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fracrecon_server_core
  PUBLIC fracrecon_core fracrecon_pipeline fracrecon_io_dicom spdlog::spdlog TBB::tbb
  PRIVATE fracrecon_warnings SQLite::SQLite3 OpenSSL::Crypto nlohmann_json::nlohmann_json)

file(GLOB SERVER_API_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/api/*.cc)
add_library(fracrecon_server_api STATIC ${SERVER_API_SOURCES})
target_link_libraries(fracrecon_server_api
  PUBLIC fracrecon_server_core fracrecon_proto
  # fracrecon_server_dicom: STOW-RS parts are read by the DICOM adapter (no DCMTK in api/).
  PRIVATE fracrecon_warnings Boost::headers nlohmann_json::nlohmann_json OpenSSL::SSL fracrecon_server_dicom)
if(FRACRECON_GRPCPP_REFLECTION)
  target_link_libraries(fracrecon_server_api PRIVATE ${FRACRECON_GRPCPP_REFLECTION})
  target_compile_definitions(fracrecon_server_api PRIVATE FRACRECON_HAVE_GRPC_REFLECTION=1)
endif()

# The DICOM C-STORE receiver: DCMTK stays in this adapter library.
file(GLOB SERVER_DICOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dicom/*.cc)
add_library(fracrecon_server_dicom STATIC ${SERVER_DICOM_SOURCES})
target_link_libraries(fracrecon_server_dicom
  PUBLIC fracrecon_server_core
  PRIVATE fracrecon_warnings DCMTK::dcmnet DCMTK::dcmdata spdlog::spdlog)

add_executable(fracrecond main.cc)
target_compile_definitions(fracrecond PRIVATE FRACRECON_VERSION="${PROJECT_VERSION}")
target_link_libraries(fracrecond PRIVATE fracrecon_server_api fracrecon_server_dicom fracrecon_large_allocations
  fracrecon_warnings CLI11::CLI11)
