file(GLOB PARTITION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
fracrecon_module(partition
  SOURCES ${PARTITION_SOURCES}
  DEPS fracrecon_core fracrecon_surface)
