# furrow-bench-sim: rendering speed of the field generator (stereo pairs per second).
add_executable(furrow-bench-sim bench_render.cpp)
target_link_libraries(furrow-bench-sim PRIVATE furrow::sim benchmark::benchmark)
furrow_target_options(furrow-bench-sim)
