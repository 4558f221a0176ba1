file(GLOB CLASSIFY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
fracrecon_module(classify
  SOURCES ${CLASSIFY_SOURCES}
  DEPS fracrecon_core fracrecon_partition
  PRIVATE_DEPS TBB::tbb)
