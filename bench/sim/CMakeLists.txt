# furrow-bench-sim: rendering speed of the field generator (stereo pairs per second).
if(NOT TARGET furrow::sim)  # the runtime is not built (e.g. -DFURROW_BUILD_RUNTIME=OFF)
  return()
endif()
add_executable(furrow-bench-sim bench_render.cpp)
target_link_libraries(furrow-bench-sim PRIVATE furrow::sim benchmark::benchmark)
furrow_target_options(furrow-bench-sim)
