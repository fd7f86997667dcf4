# The runtime: everything above the header-only core that needs OpenCV & co, and its tools.
# Components (each a subfolder with its own CMakeLists.txt) link themselves into the
# aggregate target furrow::runtime that the runtime tests use:
#   eval/  trajectory evaluation (furrow-eval)
#   sim/   the arable-field sequence generator (furrow-sim)
#   slam/  the stereo-inertial (+GNSS) SLAM pipeline (furrow-slam)
#   live/  the live runtime on the drivers (furrow-run; only with FURROW_BUILD_DRIVERS)
add_library(furrow_runtime INTERFACE)
add_library(furrow::runtime ALIAS furrow_runtime)
target_link_libraries(furrow_runtime INTERFACE furrow::core)
foreach(component eval sim slam live)
  if(component STREQUAL "live" AND NOT TARGET furrow_drivers)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt)
    add_subdirectory(${component})
  endif()
endforeach()
