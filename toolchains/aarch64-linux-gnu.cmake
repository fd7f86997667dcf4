# Cross toolchain for 64-bit ARM Linux (Raspberry Pi 4/5 with a 64-bit OS, NVIDIA Jetson):
#   cmake -S . -B build-arm64 -G Ninja \
#     -DCMAKE_TOOLCHAIN_FILE=toolchains/aarch64-linux-gnu.cmake \
#     -DCMAKE_SYSROOT=$(scripts/make-sysroot.sh arm64 | tail -n1)
# See toolchains/README.md and linux-gnu-cross.cmake for the options.
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(FURROW_CROSS_TRIPLE aarch64-linux-gnu)
set(FURROW_CROSS_QEMU qemu-aarch64)
include("${CMAKE_CURRENT_LIST_DIR}/linux-gnu-cross.cmake")
