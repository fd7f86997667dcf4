# Shared part of furrow's cross toolchain files (aarch64-linux-gnu.cmake, arm-linux-gnueabihf.cmake).
# The including file sets FURROW_CROSS_TRIPLE, FURROW_CROSS_QEMU and CMAKE_SYSTEM_PROCESSOR.
#
# Inputs (all optional):
#   CMAKE_SYSROOT / FURROW_SYSROOT (cache or environment)  the target's root file system, e.g.
#       made by scripts/make-sysroot.sh. Without one, the cross compiler's own default
#       (Debian's /usr/<triple>, libc only) is used and nothing else is found.
#   FURROW_TARGET_CPU  e.g. cortex-a72 (Raspberry Pi 4), cortex-a76 (Pi 5), cortex-a78ae
#       (Jetson Orin): passed as -mcpu=. Default: the compiler's generic baseline.
#   FURROW_FP_CONTRACT  off (default: same floating-point results as x86-64) or fast (FMA).
#
# The compilers are the triple-prefixed GCC found on PATH (no absolute paths here); the
# emulator for try_run and ctest is qemu-user with -L <sysroot>.
if(NOT FURROW_CROSS_TRIPLE)
  message(FATAL_ERROR "linux-gnu-cross.cmake is included by a toolchain file, not used directly")
endif()

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_LIBRARY_ARCHITECTURE ${FURROW_CROSS_TRIPLE})

# ---- the sysroot -----------------------------------------------------------------------------
if(NOT CMAKE_SYSROOT)
  if(FURROW_SYSROOT)
    set(CMAKE_SYSROOT "${FURROW_SYSROOT}")
  elseif(DEFINED ENV{FURROW_SYSROOT} AND NOT "$ENV{FURROW_SYSROOT}" STREQUAL "")
    set(CMAKE_SYSROOT "$ENV{FURROW_SYSROOT}")
  endif()
endif()
if(CMAKE_SYSROOT)
  get_filename_component(CMAKE_SYSROOT "${CMAKE_SYSROOT}" ABSOLUTE)
  if(NOT EXISTS "${CMAKE_SYSROOT}/usr/lib/${FURROW_CROSS_TRIPLE}")
    message(FATAL_ERROR "CMAKE_SYSROOT='${CMAKE_SYSROOT}' has no usr/lib/${FURROW_CROSS_TRIPLE}: "
                        "not a ${FURROW_CROSS_TRIPLE} root file system (scripts/make-sysroot.sh makes one)")
  endif()
  set(FURROW_SYSROOT "${CMAKE_SYSROOT}")
  set(_furrow_runtime_root "${CMAKE_SYSROOT}")
else()
  # Debian's cross libc (libc6-dev-<arch>-cross) lives here; qemu needs it to run binaries.
  set(_furrow_runtime_root "/usr/${FURROW_CROSS_TRIPLE}")
endif()
# try_compile projects re-read this file: hand them the same inputs.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES FURROW_SYSROOT FURROW_TARGET_CPU FURROW_FP_CONTRACT)

# ---- what is searched where ------------------------------------------------------------------
# Programs (compilers, qemu, pkg-config) come from the build machine; libraries, headers and
# CMake packages only from the sysroot.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# ---- compilers -------------------------------------------------------------------------------
if(NOT CMAKE_CXX_COMPILER)
  find_program(FURROW_CROSS_CXX NAMES ${FURROW_CROSS_TRIPLE}-g++ ${FURROW_CROSS_TRIPLE}-g++-12)
  if(NOT FURROW_CROSS_CXX)
    message(FATAL_ERROR "${FURROW_CROSS_TRIPLE}-g++ not found on PATH "
                        "(Debian: apt-get install g++-${FURROW_CROSS_TRIPLE})")
  endif()
  set(CMAKE_CXX_COMPILER "${FURROW_CROSS_CXX}")
endif()
if(NOT CMAKE_C_COMPILER)
  find_program(FURROW_CROSS_CC NAMES ${FURROW_CROSS_TRIPLE}-gcc ${FURROW_CROSS_TRIPLE}-gcc-12)
  if(FURROW_CROSS_CC)
    set(CMAKE_C_COMPILER "${FURROW_CROSS_CC}")
  endif()
endif()
# Floating-point contraction: GCC fuses a*b + c into one FMA instruction wherever the target has
# one (every aarch64 core; armhf with -mcpu of a VFPv4 core), while the x86-64 baseline has none.
# Fused results differ from the x86-64 build's in the last bits, so code paths that are
# bit-identical there (and tests comparing them with ==) differ on ARM. Default `off`: every
# operation rounded as written, the same numbers as the x86-64 build. `-DFURROW_FP_CONTRACT=fast`
# lets the compiler fuse (a little faster and more accurate on the target).
if(NOT FURROW_FP_CONTRACT)
  set(FURROW_FP_CONTRACT off)
endif()
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=${FURROW_FP_CONTRACT}")
set(CMAKE_C_FLAGS_INIT "-ffp-contract=${FURROW_FP_CONTRACT}")
if(FURROW_TARGET_CPU)
  string(APPEND CMAKE_CXX_FLAGS_INIT " -mcpu=${FURROW_TARGET_CPU}")
  string(APPEND CMAKE_C_FLAGS_INIT " -mcpu=${FURROW_TARGET_CPU}")
endif()

# ---- linking against the sysroot -------------------------------------------------------------
# Shared libraries' own dependencies (e.g. OpenCV core -> BLAS/LAPACK, which Debian keeps in
# alternatives subfolders) are resolved through -rpath-link, as the target's loader would.
if(CMAKE_SYSROOT)
  set(_furrow_link "")
  foreach(d lib/${FURROW_CROSS_TRIPLE} usr/lib/${FURROW_CROSS_TRIPLE}
            usr/lib/${FURROW_CROSS_TRIPLE}/blas usr/lib/${FURROW_CROSS_TRIPLE}/lapack)
    string(APPEND _furrow_link " -Wl,-rpath-link,${CMAKE_SYSROOT}/${d}")
  endforeach()
  set(CMAKE_EXE_LINKER_FLAGS_INIT "${_furrow_link}")
  set(CMAKE_SHARED_LINKER_FLAGS_INIT "${_furrow_link}")
  set(CMAKE_MODULE_LINKER_FLAGS_INIT "${_furrow_link}")

  # pkg-config (e.g. libgpiod) must read the sysroot's .pc files and prefix their paths.
  set(ENV{PKG_CONFIG_DIR} "")
  set(ENV{PKG_CONFIG_LIBDIR}
      "${CMAKE_SYSROOT}/usr/lib/${FURROW_CROSS_TRIPLE}/pkgconfig:${CMAKE_SYSROOT}/usr/lib/pkgconfig:${CMAKE_SYSROOT}/usr/share/pkgconfig")
  set(ENV{PKG_CONFIG_SYSROOT_DIR} "${CMAKE_SYSROOT}")
endif()

# ---- running target binaries on the build machine --------------------------------------------
if(NOT CMAKE_CROSSCOMPILING_EMULATOR)
  find_program(FURROW_CROSS_QEMU_EXE NAMES ${FURROW_CROSS_QEMU} ${FURROW_CROSS_QEMU}-static)
  if(FURROW_CROSS_QEMU_EXE)
    set(CMAKE_CROSSCOMPILING_EMULATOR "${FURROW_CROSS_QEMU_EXE};-L;${_furrow_runtime_root}")
  endif()
endif()
