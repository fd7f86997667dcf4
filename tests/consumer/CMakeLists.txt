# A tiny outside project that uses an *installed* furrow, as a user would:
#   cmake -S tests/consumer -B /tmp/consumer -DCMAKE_PREFIX_PATH=<furrow install prefix>
# scripts/check-consumer.sh installs furrow to a temporary prefix, builds this, runs it and
# checks its output. It is not part of furrow's own build.
cmake_minimum_required(VERSION 3.22)
project(furrow_consumer LANGUAGES CXX)

# FURROW_CONSUMER_DRIVERS=ON: also the optional component `drivers` (furrow::drivers).
option(FURROW_CONSUMER_DRIVERS "Also build a program using the installed furrow::drivers" OFF)
if(FURROW_CONSUMER_DRIVERS)
  find_package(furrow 0.1 CONFIG REQUIRED COMPONENTS drivers)
else()
  find_package(furrow 0.1 CONFIG REQUIRED)
endif()

# When the caller names the prefix it installed to, make sure that is the furrow found (and not,
# say, a source tree or another installation on the default search path).
if(FURROW_EXPECTED_PREFIX)
  get_filename_component(_expected "${FURROW_EXPECTED_PREFIX}" REALPATH)
  get_filename_component(_found "${furrow_DIR}" REALPATH)
  string(FIND "${_found}/" "${_expected}/" _pos)
  if(NOT _pos EQUAL 0)
    message(FATAL_ERROR "furrow found at ${furrow_DIR}, not under ${FURROW_EXPECTED_PREFIX}")
  endif()
  set(_targets furrow::core)
  if(FURROW_CONSUMER_DRIVERS)
    list(APPEND _targets furrow::drivers furrow::drivers_parsers)
  endif()
  foreach(_t ${_targets})
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    foreach(d ${_inc})
      get_filename_component(d "${d}" REALPATH)
      string(FIND "${d}/" "${_expected}/" _pos)
      if(d MATCHES "furrow" AND NOT _pos EQUAL 0)
        message(FATAL_ERROR "${_t} include directory ${d} is outside ${FURROW_EXPECTED_PREFIX}")
      endif()
    endforeach()
  endforeach()
endif()
message(STATUS "furrow ${furrow_VERSION} from ${furrow_DIR}")

add_executable(furrow_consumer main.cpp)
target_link_libraries(furrow_consumer PRIVATE furrow::core)
target_compile_definitions(furrow_consumer PRIVATE FURROW_FOUND_VERSION="${furrow_VERSION}")

if(FURROW_CONSUMER_DRIVERS)
  add_executable(furrow_consumer_drivers drivers.cpp)
  target_link_libraries(furrow_consumer_drivers PRIVATE furrow::drivers)
endif()
