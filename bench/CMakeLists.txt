# Benchmarks: bench/*_bench.cpp, each a Google Benchmark executable; `make bench` builds them.
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
add_custom_target(benchmarks)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(${name} PRIVATE granprobe_lib benchmark::benchmark)
  add_dependencies(benchmarks ${name})
endforeach()
# A helper of bench/campaign_bench.sh (not a benchmark).
add_executable(tile_state EXCLUDE_FROM_ALL ${CMAKE_CURRENT_SOURCE_DIR}/tile_state.cpp)
target_link_libraries(tile_state PRIVATE granprobe_lib)
add_dependencies(benchmarks tile_state)
