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

# Large allocations on transparent huge pages (core/large_allocations.h). It
# replaces the process's global operator new, so it is no module: each
# executable links it. Sanitizer builds keep ASan's operator new (empty here).
if(FRACRECON_SANITIZE)
  add_library(fracrecon_large_allocations INTERFACE)
else()
  add_library(fracrecon_large_allocations OBJECT core/large_allocations.cc)
  target_include_directories(fracrecon_large_allocations PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(fracrecon_large_allocations PRIVATE fracrecon_warnings)
  target_compile_definitions(fracrecon_large_allocations INTERFACE FRACRECON_LARGE_ALLOCATIONS=1)
endif()

add_library(fracrecon_engine INTERFACE)
target_link_libraries(fracrecon_engine INTERFACE
  fracrecon_core fracrecon_io fracrecon_io_dicom fracrecon_segment fracrecon_surface fracrecon_partition fracrecon_classify fracrecon_solve fracrecon_analyze fracrecon_pipeline fracrecon_phantom fracrecon_evaluate)
