# The SLAM pipeline (library furrow::slam): dataset readers, rig configuration, front end,
# local mapping. Grows with the stereo-inertial runtime issue.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(yaml-cpp REQUIRED)

add_library(furrow_slam STATIC
  src/asl_dataset.cpp
  src/config.cpp
  src/orb_extractor.cpp
  src/stereo_matcher.cpp)
add_library(furrow::slam ALIAS furrow_slam)
target_include_directories(furrow_slam PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(furrow_slam PUBLIC furrow::core ${OpenCV_LIBS} PRIVATE yaml-cpp)
target_include_directories(furrow_slam SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
furrow_target_options(furrow_slam)

target_link_libraries(furrow_runtime INTERFACE furrow_slam)
