file(GLOB PHANTOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
fracrecon_module(phantom
  SOURCES ${PHANTOM_SOURCES}
  DEPS fracrecon_core fracrecon_io fracrecon_io_dicom
  PRIVATE_DEPS fracrecon_vtk TBB::tbb)
# The phantom's voxel loops run on Eigen fixed-size vectors, which are ~40x
# slower unoptimised; Debug (and the sanitizer build, which is Debug) gets -O1
# here so that unit tests that generate phantoms stay in seconds.
target_compile_options(fracrecon_phantom PRIVATE $<$<CONFIG:Debug>:-O1>)
