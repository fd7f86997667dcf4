# Sysroot probe: a small program that links every target library the drivers and the runtime
# use (OpenCV core/imgproc/features2d/calib3d/imgcodecs, GeographicLib, libgpiod, yaml-cpp,
# cairo) and exercises each once. scripts/cross-build.sh --full builds it with the cross
# toolchain and runs it through the emulator, so a broken sysroot shows up before furrow's own
# (larger) build does. Not part of furrow's build.
cmake_minimum_required(VERSION 3.22)
project(furrow_sysroot_probe LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_LIST_DIR}/../../cmake")
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc features2d calib3d imgcodecs)
find_package(GeographicLib REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

add_executable(furrow_sysroot_probe probe.cpp)
target_link_libraries(furrow_sysroot_probe PRIVATE
  opencv_core opencv_imgproc opencv_features2d opencv_calib3d opencv_imgcodecs
  GeographicLib::GeographicLib yaml-cpp PkgConfig::GPIOD PkgConfig::CAIRO)
enable_testing()
add_test(NAME probe COMMAND furrow_sysroot_probe)
