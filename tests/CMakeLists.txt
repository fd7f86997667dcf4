# Test suites: every tests/<suite>/test_*.cpp becomes one Catch2 executable and one ctest test
# named <suite>.<name>. Suites whose code is not built (runtime, drivers) are skipped.
find_package(Catch2 2.13 REQUIRED)

add_library(furrow_catch_main STATIC catch_main.cpp)
target_link_libraries(furrow_catch_main PUBLIC Catch2::Catch2)
furrow_target_options(furrow_catch_main)

set(FURROW_TEST_SUITES core)
if(FURROW_BUILD_RUNTIME)
  list(APPEND FURROW_TEST_SUITES runtime)
endif()
if(FURROW_BUILD_DRIVERS)
  list(APPEND FURROW_TEST_SUITES drivers)
endif()

foreach(suite ${FURROW_TEST_SUITES})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/test_*.cpp)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    set(exe ${suite}_${name})
    add_executable(${exe} ${src})
    target_link_libraries(${exe} PRIVATE furrow_catch_main furrow::core)
    target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
    if(suite STREQUAL "runtime")
      target_link_libraries(${exe} PRIVATE furrow::runtime)
      # Tests that run the command-line tools need them built first.
      if(TARGET furrow-slam)
        add_dependencies(${exe} furrow-slam)
      endif()
    elseif(suite STREQUAL "drivers")
      target_link_libraries(${exe} PRIVATE furrow::drivers)
    endif()
    target_compile_definitions(${exe} PRIVATE
      FURROW_SHARED_DATA_DIR="${FURROW_SHARED_DATA_DIR}"
      FURROW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    furrow_target_options(${exe})
    string(REPLACE "test_" "" short ${name})
    add_test(NAME ${suite}.${short} COMMAND ${exe})
    set_tests_properties(${suite}.${short} PROPERTIES LABELS ${suite} TIMEOUT 900)
  endforeach()
endforeach()
