# Microbenchmarks. bench/micro/*.cpp: one Google Benchmark executable (furrow-bench-micro).
# bench/ba: the local-BA comparison against Ceres (furrow-bench-ba), in its own CMakeLists.
find_package(benchmark REQUIRED)
file(GLOB micro_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/micro/*.cpp)
if(micro_sources)
  add_executable(furrow-bench-micro ${micro_sources})
  target_link_libraries(furrow-bench-micro PRIVATE furrow::core benchmark::benchmark_main)
  furrow_target_options(furrow-bench-micro)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/ba/CMakeLists.txt)
  add_subdirectory(ba)
endif()
