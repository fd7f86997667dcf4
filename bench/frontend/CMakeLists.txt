# Front-end benchmark: furrow's evenly distributed ORB extraction and stereo matching on real
# EuRoC images, side by side with OpenCV's plain ORB on the same images and budget.
if(TARGET furrow::slam)
  add_executable(furrow-bench-frontend bench_frontend.cpp)
  target_link_libraries(furrow-bench-frontend PRIVATE furrow::slam benchmark::benchmark)
  target_compile_definitions(furrow-bench-frontend PRIVATE FURROW_SHARED_DATA_DIR="${FURROW_SHARED_DATA_DIR}")
  furrow_target_options(furrow-bench-frontend)
endif()
