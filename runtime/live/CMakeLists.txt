# The live runtime (library furrow::live): bounded queues between device reader threads and the
# SLAM thread, NMEA 0183 and JSON/UDP publishers, the robot configuration, hardware-in-the-loop
# playback through the real drivers; the furrow-run tool. Needs the drivers.
file(GLOB furrow_live_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(furrow_live STATIC ${furrow_live_sources})
add_library(furrow::live ALIAS furrow_live)
target_include_directories(furrow_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# No libutil: the ptys come from posix_openpt (libc); the tests' openpty is in libc since glibc
# 2.34 (bookworm, the targets' sysroots: 2.36).
target_link_libraries(furrow_live PUBLIC furrow_slam furrow::drivers PRIVATE furrow_slam_yaml)
furrow_target_options(furrow_live)

add_executable(furrow-run tools/furrow_run.cpp)
target_link_libraries(furrow-run PRIVATE furrow_live)
furrow_target_options(furrow-run)
install(TARGETS furrow-run RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

target_link_libraries(furrow_runtime INTERFACE furrow_live)
