# Microbenchmarks. bench/micro/*.cpp: one Google Benchmark executable (furrow-bench-micro),
# core only. Each other bench/<name>/ with a CMakeLists.txt is its own benchmark (e.g. bench/ba:
# the local-BA comparison against Ceres, furrow-bench-ba).
find_package(benchmark REQUIRED)
file(GLOB micro_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/micro/*.cpp)
if(micro_sources)
  add_executable(furrow-bench-micro ${micro_sources})
  target_link_libraries(furrow-bench-micro PRIVATE furrow::core benchmark::benchmark_main)
  furrow_target_options(furrow-bench-micro)
endif()
file(GLOB children LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(child ${children})
  if(IS_DIRECTORY ${child} AND EXISTS ${child}/CMakeLists.txt)
    add_subdirectory(${child})
  endif()
endforeach()
