# furrow-eval: trajectory evaluation (library furrow::eval + command furrow-eval).
# Readers (TUM, KITTI, EuRoC, x y z), association, alignment, APE/RPE matching evo, cairo plots
# (SVG + PNG), paper-style tables, GeoJSON/KML export.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

add_library(furrow_eval STATIC
  src/trajectory_io.cpp
  src/metrics.cpp
  src/plot.cpp
  src/table.cpp
  src/export.cpp
  src/cli.cpp)
add_library(furrow::eval ALIAS furrow_eval)
target_include_directories(furrow_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(furrow_eval PUBLIC furrow::core PRIVATE PkgConfig::CAIRO)
set_target_properties(furrow_eval PROPERTIES POSITION_INDEPENDENT_CODE ON)
furrow_target_options(furrow_eval)

add_executable(furrow-eval tools/furrow_eval.cpp)
target_link_libraries(furrow-eval PRIVATE furrow::eval)
furrow_target_options(furrow-eval)
install(TARGETS furrow-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

target_link_libraries(furrow_runtime INTERFACE furrow_eval)
