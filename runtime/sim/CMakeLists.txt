# furrow-sim: the arable-field sequence generator (library furrow::sim + command furrow-sim).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)

add_library(furrow_sim STATIC
  src/scenario.cpp
  src/trajectory.cpp
  src/sensors.cpp
  src/field.cpp
  src/renderer.cpp
  src/writers.cpp
  src/generator.cpp
  $<TARGET_OBJECTS:furrow_sim_bag>)
add_library(furrow::sim ALIAS furrow_sim)

# The ROS1 message headers use std::allocator<void>::rebind, removed in C++20: the bag writer
# is compiled as C++17 on its own (it only sees furrow's plain headers).
add_library(furrow_sim_bag OBJECT src/bag_writer.cpp)
set_target_properties(furrow_sim_bag PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON
                                                POSITION_INDEPENDENT_CODE ON)
target_compile_options(furrow_sim_bag PRIVATE -Wall -Wextra)
target_include_directories(furrow_sim_bag PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${CMAKE_CURRENT_SOURCE_DIR}/../../include)
target_include_directories(furrow_sim_bag SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS}
  /usr/include/pluginlib /usr/include/class_loader /usr/include/rcpputils /usr/include/rcutils
  /usr/include/ament_index_cpp)
target_link_libraries(furrow_sim_bag PRIVATE Eigen3::Eigen GeographicLib::GeographicLib)
target_include_directories(furrow_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# ROS1 bag storage from Debian (librosbag-storage-dev, libsensor-msgs-dev)
target_link_libraries(furrow_sim
  PUBLIC furrow::core ${OpenCV_LIBS} Threads::Threads
  PRIVATE yaml-cpp rosbag_storage roscpp_serialization rostime cpp_common console_bridge
          boost_filesystem)
target_include_directories(furrow_sim SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
set_target_properties(furrow_sim PROPERTIES POSITION_INDEPENDENT_CODE ON)
furrow_target_options(furrow_sim)

add_executable(furrow-sim tools/furrow_sim.cpp)
target_link_libraries(furrow-sim PRIVATE furrow::sim)
furrow_target_options(furrow-sim)
install(TARGETS furrow-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

target_link_libraries(furrow_runtime INTERFACE furrow_sim)
