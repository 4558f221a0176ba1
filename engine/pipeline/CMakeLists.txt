file(GLOB PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
fracrecon_module(pipeline
  SOURCES ${PIPELINE_SOURCES}
  DEPS fracrecon_core fracrecon_io fracrecon_io_dicom fracrecon_segment fracrecon_surface
    fracrecon_classify fracrecon_solve fracrecon_analyze
  PRIVATE_DEPS TBB::tbb nlohmann_json::nlohmann_json spdlog::spdlog)
