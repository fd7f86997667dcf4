# furrow::drivers: sensor drivers (GNSS NMEA/UBX over serial, MPU-9250 over I2C + GPIO, V4L2).
# Layers: pure parsers (no system calls), protocol drivers over small interfaces, Linux transports.
# Installed and exported as the optional package component `drivers`
# (find_package(furrow CONFIG COMPONENTS drivers) -> furrow::drivers; cmake/furrowConfig.cmake.in
# finds the same dependencies again, so keep the two lists in step).
find_package(PkgConfig REQUIRED)
# The prefix FURROW_GPIOD names the imported target PkgConfig::FURROW_GPIOD, which the exported
# static library refers to and the package config recreates.
pkg_check_modules(FURROW_GPIOD REQUIRED IMPORTED_TARGET libgpiod)
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d imgcodecs)

set(FURROW_DRIVERS_PARSER_SOURCES
  src/gnss/stream_lexer.cpp
  src/gnss/nmea.cpp
  src/gnss/ubx.cpp
  src/gnss/epoch_assembler.cpp
  src/gnss/solution_json.cpp)

# The pure layer on its own (also what the fuzzers link).
add_library(furrow_drivers_parsers STATIC ${FURROW_DRIVERS_PARSER_SOURCES})
target_include_directories(furrow_drivers_parsers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_drivers_parsers PUBLIC furrow::core)
set_target_properties(furrow_drivers_parsers PROPERTIES POSITION_INDEPENDENT_CODE ON)
furrow_target_options(furrow_drivers_parsers)

file(GLOB FURROW_DRIVERS_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/src/io/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/gnss/receiver*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/imu/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/camera/*.cpp)
add_library(furrow_drivers STATIC ${FURROW_DRIVERS_SOURCES})
add_library(furrow::drivers ALIAS furrow_drivers)
target_include_directories(furrow_drivers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
find_package(Threads REQUIRED)
# OpenCV is public (camera/frames.hpp uses cv::Mat); libgpiod stays an implementation detail
target_link_libraries(furrow_drivers
  PUBLIC furrow_drivers_parsers furrow::core ${OpenCV_LIBS} Threads::Threads
  PRIVATE PkgConfig::FURROW_GPIOD)
# (installed: OpenCV's imported targets carry their include directories)
target_include_directories(furrow_drivers SYSTEM PUBLIC $<BUILD_INTERFACE:${OpenCV_INCLUDE_DIRS}>)
furrow_target_options(furrow_drivers)

set_target_properties(furrow_drivers_parsers PROPERTIES EXPORT_NAME drivers_parsers)
set_target_properties(furrow_drivers PROPERTIES EXPORT_NAME drivers)
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS furrow_drivers_parsers furrow_drivers EXPORT furrowDriversTargets)
install(EXPORT furrowDriversTargets NAMESPACE furrow:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)

foreach(tool gnss_cat imu_cat cam_cat)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/${tool}.cpp)
    string(REPLACE "_" "-" exe furrow-${tool})
    add_executable(${exe} tools/${tool}.cpp)
    target_link_libraries(${exe} PRIVATE furrow_drivers)
    furrow_target_options(${exe})
    install(TARGETS ${exe})
  endif()
endforeach()

# ---- libFuzzer targets (clang only) --------------------------------------------------------
option(FURROW_FUZZ "Build the libFuzzer targets of the drivers (needs CMAKE_CXX_COMPILER=clang++-14)" OFF)
if(FURROW_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FURROW_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  # UB anywhere in the parsers must stop the fuzzer (and leave a crash artifact)
  target_compile_options(furrow_drivers_parsers PRIVATE -fsanitize=fuzzer-no-link,address,undefined
                                                        -fno-sanitize-recover=all)
  target_link_options(furrow_drivers_parsers INTERFACE -fsanitize=address,undefined)
  file(GLOB fuzzers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_*.cpp)
  foreach(src ${fuzzers})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE furrow_drivers_parsers)
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    furrow_target_options(${name})
  endforeach()
endif()
