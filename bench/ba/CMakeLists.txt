# furrow-bench-ba: furrow's Schur Levenberg-Marquardt against Ceres 2.1 on the same synthetic
# local-BA problems (the same residual code, whitening, loss, start and iteration count).
# Ceres is a benchmark-only dependency.
find_package(Ceres REQUIRED)
add_executable(furrow-bench-ba bench_ba.cpp)
target_link_libraries(furrow-bench-ba PRIVATE furrow::core Ceres::ceres)
furrow_target_options(furrow-bench-ba)
