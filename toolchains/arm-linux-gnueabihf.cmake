# Cross toolchain for 32-bit ARM Linux, hard-float (Debian armhf: ARMv7-A with VFPv3-D16,
# e.g. a Raspberry Pi 2/3/4 running a 32-bit Debian):
#   cmake -S . -B build-armhf -G Ninja \
#     -DCMAKE_TOOLCHAIN_FILE=toolchains/arm-linux-gnueabihf.cmake \
#     -DCMAKE_SYSROOT=$(scripts/make-sysroot.sh armhf | tail -n1)
# See toolchains/README.md and linux-gnu-cross.cmake for the options.
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(FURROW_CROSS_TRIPLE arm-linux-gnueabihf)
set(FURROW_CROSS_QEMU qemu-arm)
include("${CMAKE_CURRENT_LIST_DIR}/linux-gnu-cross.cmake")
