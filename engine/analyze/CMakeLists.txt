file(GLOB ANALYZE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
fracrecon_module(analyze
  SOURCES ${ANALYZE_SOURCES}
  DEPS fracrecon_core fracrecon_io fracrecon_solve
  PRIVATE_DEPS ZLIB::ZLIB)
