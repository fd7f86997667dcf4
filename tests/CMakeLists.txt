# Test suites: every tests/<suite>/test_*.cpp becomes one Catch2 executable and one ctest test
# named <suite>.<name>. Suites whose code is not built (runtime, drivers) are skipped.
#
# FURROW_TEST_PCH (default OFF; scripts/test.sh turns it on): the test sources share one
# precompiled header of Catch2 and the Eigen modules the core uses (built once, by
# furrow_test_pch, with the tests' flags), instead of each parsing them again (about 2 s of CPU
# per test source). It changes build time only: the header is force-included, the sources still
# include what they use.
find_package(Catch2 2.13 REQUIRED)
option(FURROW_TEST_PCH "Precompiled header (Catch2 + Eigen) for the test sources" OFF)
# FURROW_TEST_OPTIMIZED (default empty; scripts/test.sh sets it in its sanitize stage): ctest
# names (suite.name) whose executables get FURROW_TEST_OPTIMIZED_FLAGS (default -O1) after the
# build type's flags, e.g. the numerically heavy tests of a -O0 sanitizer build, which otherwise
# spend minutes in unoptimised Eigen code. They do not use the precompiled header (built with
# the other -O level). The solver's code itself is compiled once, in furrow_catch_main, at the
# build type's flags (FURROW_SOLVER_EXTERN_TEMPLATES), whatever this list holds.
set(FURROW_TEST_OPTIMIZED "" CACHE STRING "Tests (suite.name) compiled with FURROW_TEST_OPTIMIZED_FLAGS")
set(FURROW_TEST_OPTIMIZED_FLAGS "-O1" CACHE STRING "Extra compile flags of the FURROW_TEST_OPTIMIZED tests")

# Catch2's main, plus the one instantiation of the solver (float and double) that every test
# executable links: the tests are compiled with FURROW_SOLVER_EXTERN_TEMPLATES, so a test
# source that uses the solver does not instantiate it again (GCC spends ~15 CPU s per scalar
# type and source on it at -O0; scripts/test.sh, "Build time").
add_library(furrow_catch_main STATIC catch_main.cpp support/solver_instances.cpp)
target_link_libraries(furrow_catch_main PUBLIC Catch2::Catch2 furrow::core)
furrow_target_options(furrow_catch_main)

# The compile definitions every test executable gets (the PCH target needs the same ones).
set(furrow_test_definitions
  FURROW_SHARED_DATA_DIR="${FURROW_SHARED_DATA_DIR}"
  FURROW_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  FURROW_SOLVER_EXTERN_TEMPLATES)
if(FURROW_TEST_PCH)
  # An object library with an empty source that only builds the header, with the tests' flags.
  set(pch_source ${CMAKE_CURRENT_BINARY_DIR}/furrow_test_pch.cpp)
  file(CONFIGURE OUTPUT ${pch_source} CONTENT "// builds the tests' precompiled header\n")
  add_library(furrow_test_pch OBJECT ${pch_source})
  target_link_libraries(furrow_test_pch PRIVATE Catch2::Catch2 furrow::core)
  target_compile_definitions(furrow_test_pch PRIVATE ${furrow_test_definitions})
  furrow_target_options(furrow_test_pch)
  target_precompile_headers(furrow_test_pch PRIVATE <catch2/catch.hpp> <Eigen/Core> <Eigen/Geometry>)
endif()

set(FURROW_TEST_SUITES core)
if(FURROW_BUILD_RUNTIME)
  list(APPEND FURROW_TEST_SUITES runtime)
endif()
if(FURROW_BUILD_DRIVERS)
  list(APPEND FURROW_TEST_SUITES drivers)
endif()

# The test sources that take longest to compile, heaviest first: they are declared (and so
# started by Ninja, which starts ready jobs in declaration order) before the others, so that a
# 2-core build does not end with one of them compiling alone (scripts/test.sh, "Build time").
# Only the order changes; every test_*.cpp is still built and run.
set(furrow_test_heavy_first
  core/test_solver core/test_solver_speculative core/test_solver_alloc core/test_solver_noise
  core/test_preintegration core/test_reprojection core/test_inertial_residual
  core/test_gnss_residual core/test_relative_pose)

foreach(suite ${FURROW_TEST_SUITES})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/test_*.cpp)
  set(heavy "")
  foreach(h ${furrow_test_heavy_first})
    set(h ${CMAKE_CURRENT_SOURCE_DIR}/${h}.cpp)
    if(h IN_LIST sources)
      list(REMOVE_ITEM sources ${h})
      list(APPEND heavy ${h})
    endif()
  endforeach()
  set(sources ${heavy} ${sources})
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    # The live runtime's tests need furrow::live, which is built only with the drivers.
    if(suite STREQUAL "runtime" AND name MATCHES "^test_live_" AND NOT TARGET furrow_live)
      continue()
    endif()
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
      if(TARGET furrow-run)
        add_dependencies(${exe} furrow-run)
      endif()
    elseif(suite STREQUAL "drivers")
      target_link_libraries(${exe} PRIVATE furrow::drivers)
    endif()
    target_compile_definitions(${exe} PRIVATE ${furrow_test_definitions})
    furrow_target_options(${exe})
    string(REPLACE "test_" "" short ${name})
    if("${suite}.${short}" IN_LIST FURROW_TEST_OPTIMIZED)
      separate_arguments(optimized_flags UNIX_COMMAND "${FURROW_TEST_OPTIMIZED_FLAGS}")
      target_compile_options(${exe} PRIVATE ${optimized_flags})
    elseif(FURROW_TEST_PCH)
      target_precompile_headers(${exe} REUSE_FROM furrow_test_pch)
    endif()
    add_test(NAME ${suite}.${short} COMMAND ${exe})
    set_tests_properties(${suite}.${short} PROPERTIES LABELS ${suite} TIMEOUT 900)
  endforeach()
endforeach()
# Tests that start furrow's commands as child processes (runtime.slam_cli: furrow-slam;
# runtime.live_hil: furrow-run; runtime.live_record: furrow-slam). In a cross build the child is a target binary as well, which
# the build machine's kernel cannot execute (qemu-user follows no execve, and no binfmt_misc
# registration is assumed). Each command then gets a build-machine shell wrapper that execs it
# through CMAKE_CROSSCOMPILING_EMULATOR (exec: signals reach the emulated process), and the
# tests find the wrappers through FURROW_SLAM_EXE and FURROW_RUN_EXE.
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  set(emulator "")
  foreach(word IN LISTS CMAKE_CROSSCOMPILING_EMULATOR)
    string(REPLACE "'" "'\\''" word "${word}")
    string(APPEND emulator "'${word}' ")
  endforeach()
  set(wrapped_env "")
  foreach(tool_var furrow-slam:FURROW_SLAM_EXE furrow-run:FURROW_RUN_EXE)
    string(REPLACE ":" ";" tool_var "${tool_var}")
    list(GET tool_var 0 tool)
    list(GET tool_var 1 var)
    if(TARGET ${tool})
      set(wrapper ${CMAKE_CURRENT_BINARY_DIR}/emulated/${tool})
      file(GENERATE OUTPUT ${wrapper}
        CONTENT "#!/bin/sh\n# ${tool} through the emulator (generated by tests/CMakeLists.txt)\nexec ${emulator}'$<TARGET_FILE:${tool}>' \"$@\"\n"
        FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
      list(APPEND wrapped_env "${var}=${wrapper}")
    endif()
  endforeach()
  foreach(t runtime.slam_cli runtime.live_hil runtime.live_record)
    if(TEST ${t} AND wrapped_env)
      set_tests_properties(${t} PROPERTIES ENVIRONMENT "${wrapped_env}")
    endif()
  endforeach()
endif()
# Real-time tests (sensor streams played at their own pace) run alone: beside another test on a
# 2-core machine the SLAM could fall behind and drop frames for reasons outside the code.
foreach(t runtime.live_hil runtime.live_record runtime.live_faults)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES RUN_SERIAL TRUE LABELS "runtime;realtime")
  endif()
endforeach()
