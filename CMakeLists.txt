cmake_minimum_required(VERSION 3.22)
project(furrow VERSION 0.1.0 DESCRIPTION "GNSS-stereo-inertial SLAM for arable farms" LANGUAGES CXX)

# ---- options ---------------------------------------------------------------------------------
option(FURROW_BUILD_TESTS   "Build the Catch2 test suites"                 ON)
option(FURROW_BUILD_BENCH   "Build the microbenchmarks (Ceres, Google Benchmark)" ON)
option(FURROW_BUILD_RUNTIME "Build the runtime (OpenCV) and its tools"     ON)
option(FURROW_BUILD_DRIVERS "Build the sensor drivers"                     ON)
option(FURROW_CORE_ONLY     "Only the header-only core and its tests (e.g. a bare cross build)" OFF)
set(FURROW_SANITIZE "" CACHE STRING "Sanitizers for furrow's own compiled targets, e.g. address,undefined")
set(FURROW_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Real data used by the tests (read-only)")

if(FURROW_CORE_ONLY)
  set(FURROW_BUILD_RUNTIME OFF)
  set(FURROW_BUILD_DRIVERS OFF)
  set(FURROW_BUILD_BENCH OFF)
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
include(FurrowTargetOptions)

# ---- dependencies of the core ----------------------------------------------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(GeographicLib REQUIRED)

# ---- furrow::core: the header-only estimation core -------------------------------------------
add_library(furrow_core INTERFACE)
add_library(furrow::core ALIAS furrow_core)
set_target_properties(furrow_core PROPERTIES EXPORT_NAME core)
target_include_directories(furrow_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(furrow_core INTERFACE cxx_std_20)
target_link_libraries(furrow_core INTERFACE Eigen3::Eigen GeographicLib::GeographicLib)

install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS furrow_core EXPORT furrowTargets)
install(EXPORT furrowTargets NAMESPACE furrow:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)
configure_package_config_file(cmake/furrowConfig.cmake.in
  ${PROJECT_BINARY_DIR}/furrowConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)
# Header-only unless the drivers (static libraries, component `drivers`) are installed too: then
# the version file also checks the consumer's pointer size.
set(furrow_arch_independent ARCH_INDEPENDENT)
if(FURROW_BUILD_DRIVERS AND EXISTS ${PROJECT_SOURCE_DIR}/drivers/CMakeLists.txt)
  set(furrow_arch_independent "")
endif()
write_basic_package_version_file(${PROJECT_BINARY_DIR}/furrowConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ${furrow_arch_independent})
install(FILES
  ${PROJECT_BINARY_DIR}/furrowConfig.cmake
  ${PROJECT_BINARY_DIR}/furrowConfigVersion.cmake
  cmake/FindGeographicLib.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/furrow)

# ---- the rest --------------------------------------------------------------------------------
foreach(dir drivers runtime)
  string(TOUPPER ${dir} DIR)
  if(FURROW_BUILD_${DIR} AND EXISTS ${PROJECT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
# Deployment (README "Running on the robot"): the furrow-run service unit, pointing at the
# installed furrow-run, its users and groups, and the udev rules of the devices.
if(TARGET furrow-run)
  configure_file(configs/systemd/furrow-run@.service.in ${PROJECT_BINARY_DIR}/furrow-run@.service @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/furrow-run@.service configs/systemd/furrow.sysusers
          DESTINATION ${CMAKE_INSTALL_DATADIR}/furrow/systemd)
  install(FILES configs/udev/60-furrow.rules DESTINATION ${CMAKE_INSTALL_DATADIR}/furrow/udev)
endif()
# The benchmarks before the tests: Ninja starts the ready compile jobs in the order they are
# declared, and the benchmarks' heavy sources (bench/ba: ~120 s) are then not the last job of a
# 2-core build with the other core idle (scripts/test.sh, "Build time").
if(FURROW_BUILD_BENCH AND EXISTS ${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(FURROW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
