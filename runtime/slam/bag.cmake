# ROS1 bag reading for furrow_slam (the Rosario dataset and furrow-sim's sequence.bag), with
# Debian's rosbag_storage and sensor_msgs (librosbag-storage-dev, libsensor-msgs-dev,
# librcpputils-dev, libament-index-cpp-dev). Included by runtime/slam/CMakeLists.txt.
#
# src/bag_source.cpp is compiled on its own (an OBJECT library linked into furrow_slam) so that
# only it sees the ROS headers; users of furrow::slam get BagSource through
# furrow/slam/bag_source.hpp, which includes no ROS header. It is C++20 like the rest of furrow:
# the public header it implements (sensor_source.hpp, through furrow/imu/imu_sample.hpp) needs
# C++20, so instead of compiling it as C++17 the ROS message templates are instantiated with an
# allocator that keeps `rebind` (see the file).

# The ROS1 include directories and libraries (the pluginlib/class_loader/... folders are
# included by rosbag/bag.h). Paths are under CMAKE_SYSROOT in a cross build.
add_library(furrow_ros1 INTERFACE)
target_include_directories(furrow_ros1 SYSTEM INTERFACE
  ${CMAKE_SYSROOT}/usr/include/pluginlib ${CMAKE_SYSROOT}/usr/include/class_loader
  ${CMAKE_SYSROOT}/usr/include/rcpputils ${CMAKE_SYSROOT}/usr/include/rcutils
  ${CMAKE_SYSROOT}/usr/include/ament_index_cpp)
target_link_libraries(furrow_ros1 INTERFACE rosbag_storage roscpp_serialization rostime cpp_common
                                            console_bridge boost_filesystem)

add_library(furrow_slam_bag OBJECT src/bag_source.cpp)
set_target_properties(furrow_slam_bag PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(furrow_slam_bag PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(furrow_slam_bag SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(furrow_slam_bag PRIVATE furrow::core furrow_ros1)
furrow_target_options(furrow_slam_bag)

target_sources(furrow_slam PRIVATE $<TARGET_OBJECTS:furrow_slam_bag>)
target_link_libraries(furrow_slam PRIVATE furrow_ros1)

# The bag reader's test (tests/runtime/test_bag_source.cpp) writes bags itself with rosbag's
# writer, with the message types of src/ros1_messages.hpp; its target is made later (tests/ comes
# after runtime/), hence the deferred call (run in the top directory: paths from the project root).
function(furrow_link_ros1_into_bag_test)
  if(TARGET runtime_test_bag_source)
    target_link_libraries(runtime_test_bag_source PRIVATE furrow_ros1)
    target_include_directories(runtime_test_bag_source PRIVATE ${PROJECT_SOURCE_DIR}/runtime/slam/src)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL furrow_link_ros1_into_bag_test)
