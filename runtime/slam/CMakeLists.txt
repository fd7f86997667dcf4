# The SLAM pipeline (library furrow::slam): sensor sources and dataset readers, rig
# configuration, front end, tracking, local mapping, GNSS fusion; the furrow-slam tool.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(yaml-cpp REQUIRED)

# The flat YAML reader of the rig and robot configuration files (internal/furrow/slam/yaml_keys.hpp,
# implemented in src/yaml_keys.cpp), for furrow::slam and furrow::live only: its declarations
# use yaml-cpp types, and yaml-cpp is no public dependency, so it is no public header.
add_library(furrow_slam_yaml INTERFACE)
target_include_directories(furrow_slam_yaml INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/internal)
target_link_libraries(furrow_slam_yaml INTERFACE yaml-cpp)

# Every src/*.cpp is part of the library, except the ROS1 bag reader (bag.cmake: rosbag).
file(GLOB furrow_slam_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER furrow_slam_sources EXCLUDE REGEX "/bag_[^/]*\\.cpp$")
add_library(furrow_slam STATIC ${furrow_slam_sources})
add_library(furrow::slam ALIAS furrow_slam)
target_include_directories(furrow_slam PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(furrow_slam PUBLIC furrow::core ${OpenCV_LIBS} PRIVATE furrow_slam_yaml)
target_include_directories(furrow_slam SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
find_package(Threads REQUIRED)
target_link_libraries(furrow_slam PUBLIC Threads::Threads)
furrow_target_options(furrow_slam)
# One instantiation of the solver for the whole library (src/solver_instances.cpp).
target_compile_definitions(furrow_slam PRIVATE FURROW_SOLVER_EXTERN_TEMPLATES)

# ROS1 bag reading (Rosario dataset): see src/bag_source.cpp.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bag.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/bag.cmake)
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/furrow_slam.cpp)
  add_executable(furrow-slam tools/furrow_slam.cpp)
  target_link_libraries(furrow-slam PRIVATE furrow_slam furrow::eval)
  furrow_target_options(furrow-slam)
  install(TARGETS furrow-slam RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

target_link_libraries(furrow_runtime INTERFACE furrow_slam)
