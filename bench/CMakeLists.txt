# Benchmarks print figures; they are not tests. One executable per bench_*.cc.
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cc)
list(FILTER BENCH_SOURCES EXCLUDE REGEX "/bench_load\\.cc$")  # needs the server's libraries (below)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE fracrecon_engine fracrecon_large_allocations fracrecon_warnings TBB::tbb CLI11::CLI11)
endforeach()

# Google Benchmark micro-benchmarks of the hot kernels (Debian libbenchmark-dev);
# skipped when the package is absent. bench/run drives the whole pipeline.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(micro_benchmarks micro_benchmarks.cc)
  target_link_libraries(micro_benchmarks PRIVATE fracrecon_solve fracrecon_surface fracrecon_segment fracrecon_core
    fracrecon_vtk fracrecon_large_allocations fracrecon_warnings benchmark::benchmark)
else()
  message(STATUS "Google Benchmark not found (apt-get install libbenchmark-dev): micro_benchmarks not built")
endif()

# bench_load: the service in-process on loopback (GetJob latency under concurrent
# clients, jobs/hour); built only with the server (server/ defines its libraries).
if(FRACRECON_WITH_SERVER)
  add_executable(bench_load bench_load.cc)
  target_link_libraries(bench_load PRIVATE fracrecon_server_api fracrecon_phantom fracrecon_large_allocations
    fracrecon_warnings CLI11::CLI11)
endif()
