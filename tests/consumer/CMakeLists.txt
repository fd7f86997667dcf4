# A tiny outside project that uses an *installed* furrow, as a user would:
#   cmake -S tests/consumer -B /tmp/consumer -DCMAKE_PREFIX_PATH=<furrow install prefix>
# scripts/check-consumer.sh installs furrow to a temporary prefix, builds this, runs it and
# checks its output. It is not part of furrow's own build.
cmake_minimum_required(VERSION 3.22)
project(furrow_consumer LANGUAGES CXX)

find_package(furrow 0.1 CONFIG REQUIRED)

# When the caller names the prefix it installed to, make sure that is the furrow found (and not,
# say, a source tree or another installation on the default search path).
if(FURROW_EXPECTED_PREFIX)
  get_filename_component(_expected "${FURROW_EXPECTED_PREFIX}" REALPATH)
  get_filename_component(_found "${furrow_DIR}" REALPATH)
  string(FIND "${_found}/" "${_expected}/" _pos)
  if(NOT _pos EQUAL 0)
    message(FATAL_ERROR "furrow found at ${furrow_DIR}, not under ${FURROW_EXPECTED_PREFIX}")
  endif()
  get_target_property(_inc furrow::core INTERFACE_INCLUDE_DIRECTORIES)
  foreach(d ${_inc})
    get_filename_component(d "${d}" REALPATH)
    string(FIND "${d}/" "${_expected}/" _pos)
    if(d MATCHES "furrow" AND NOT _pos EQUAL 0)
      message(FATAL_ERROR "furrow::core include directory ${d} is outside ${FURROW_EXPECTED_PREFIX}")
    endif()
  endforeach()
endif()
message(STATUS "furrow ${furrow_VERSION} from ${furrow_DIR}")

add_executable(furrow_consumer main.cpp)
target_link_libraries(furrow_consumer PRIVATE furrow::core)
target_compile_definitions(furrow_consumer PRIVATE FURROW_FOUND_VERSION="${furrow_VERSION}")
