# One static library per engine module; dependencies point one way
# (see ARCHITECTURE §1): every module -> core, later stages -> earlier ones.
function(fracrecon_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(fracrecon_${name} STATIC ${ARG_SOURCES})
  target_include_directories(fracrecon_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(fracrecon_${name} PUBLIC ${ARG_DEPS} PRIVATE fracrecon_warnings ${ARG_PRIVATE_DEPS})
endfunction()

add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(phantom)
add_subdirectory(evaluate)
add_subdirectory(segment)
add_subdirectory(surface)
add_subdirectory(partition)
add_subdirectory(classify)
add_subdirectory(solve)
add_subdirectory(analyze)
add_subdirectory(pipeline)

add_library(fracrecon_engine INTERFACE)
target_link_libraries(fracrecon_engine INTERFACE
  fracrecon_core fracrecon_io fracrecon_io_dicom fracrecon_segment fracrecon_surface fracrecon_partition fracrecon_classify fracrecon_solve fracrecon_analyze fracrecon_pipeline fracrecon_phantom fracrecon_evaluate)
