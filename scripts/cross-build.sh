#!/usr/bin/env bash
# Cross-compiles furrow for a 64- or 32-bit ARM Linux target and runs its tests under qemu-user.
#
#   scripts/cross-build.sh ARCH [--full] [--no-test] [--build-dir DIR] [--cpu CPU] [-- CMAKE_ARGS...]
#
#   ARCH         arm64 (aarch64: Raspberry Pi 4/5 with a 64-bit OS, Jetson) or armhf (32-bit ARMv7)
#   (default)    the core tests, plus the drivers and their tests once drivers/ exists
#                (what CI's cross stages build); benchmarks and the runtime are left out
#   --full       also the runtime (OpenCV & co) and its tools and tests; builds and runs the
#                sysroot probe (toolchains/probe) first
#   --no-test    build only, do not run ctest through the emulator
#   --build-dir  default <repo>/build-cross-ARCH (with --full: build-cross-ARCH-full)
#   --cpu CPU    tune for a core, e.g. cortex-a72 (Pi 4), cortex-a76 (Pi 5), cortex-a78ae (Jetson
#                Orin); sets FURROW_TARGET_CPU (-mcpu=CPU)
#   CMAKE_ARGS   passed to furrow's configure, e.g. -DCMAKE_BUILD_TYPE=RelWithDebInfo
#
# The sysroot comes from scripts/make-sysroot.sh (cached in ${FURROW_SYSROOT_CACHE:-
# /var/cache/furrow-sysroots}); FURROW_SYSROOT=DIR uses an existing one instead (e.g. a copy of
# the target's own root file system). Needs g++-<triple>, qemu-user and mmdebstrap
# (scripts/install-deps.sh --cross).
#
# Tests under the emulator: ctest runs every test through qemu-user -L <sysroot>
# (CMAKE_CROSSCOMPILING_EMULATOR). Tests that start furrow's own commands (runtime.slam_cli:
# furrow-slam, runtime.live_hil: furrow-run) get build-machine wrappers that run the command
# through the emulator too (tests/CMakeLists.txt). The tests' temporary files go to
# <build>/test-tmp (TMPDIR), so that an emulated run neither shares fixed-name files with a
# native test run on the same machine nor reuses the smoke sequence a native build generated.
#
# Left out of the emulated run by default (FURROW_CROSS_CTEST_EXCLUDE, a ctest -E regex; set it
# to the empty string to run them too; the script prints what it leaves out):
#   runtime.slam_system, runtime.slam_gnss_faults: each runs the whole SLAM over the 20 s smoke
#   sequence several times. Under qemu-aarch64 furrow-slam needs 24x the CPU time of the native
#   build (smoke sequence, tight, --deterministic: 174.8 CPU s against 7.3; 605 s wall at load
#   ~11), and natively these two take 36 s and 78 s (scripts/test.sh, "Build time"), so they
#   would need ~860 s and ~1900 s of CPU under the emulator, at or over their 900 s ctest
#   timeout even on an idle machine. The same code runs natively in every stage of
#   scripts/test.sh. runtime.slam_cli (several furrow-slam runs, 43 s natively) stays in: at
#   load ~11 it got through its usage, generated-sequence and EuRoC cases through the emulator
#   wrapper and then hit the 900 s timeout; on a quieter machine it should fit (not measured).
#   runtime.live_hil: plays the smoke sequence in real time into the live SLAM; emulated, the
#   SLAM cannot keep up by construction (measured, load ~11: 19 of 301 stereo frames processed,
#   the rest dropped by the bounded queue, exposure->pose p99 9.9 s, 16 poses published instead
#   of >= 250; the test then hit its 900 s timeout). Real-time figures mean something only on
#   the target itself. runtime.live_record and runtime.live_faults run the same real-time HIL
#   (not run emulated, for the same reason).
set -euo pipefail
src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
jobs="${FURROW_JOBS:-$(nproc 2>/dev/null || echo 2)}"

usage() { sed -n '2,44p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
arch="" full=0 run_tests=1 build="" cpu="" extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --full) full=1 ;;
    --no-test) run_tests=0 ;;
    --build-dir) shift; build="${1:?--build-dir needs a directory}" ;;
    --cpu) shift; cpu="${1:?--cpu needs a CPU name}" ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) usage ;;
    -*) echo "cross-build.sh: unknown option '$1'" >&2; usage ;;
    *) [ -z "$arch" ] || usage; arch="$1" ;;
  esac
  shift
done
case "$arch" in
  arm64|aarch64) arch=arm64; toolchain="$src/toolchains/aarch64-linux-gnu.cmake" ;;
  armhf|arm)     arch=armhf; toolchain="$src/toolchains/arm-linux-gnueabihf.cmake" ;;
  *) usage ;;
esac
[ -n "$build" ] || build="$src/build-cross-$arch$([ "$full" -eq 1 ] && echo -full)"

has_drivers=0
[ -f "$src/drivers/CMakeLists.txt" ] && has_drivers=1
if [ -n "${FURROW_SYSROOT:-}" ]; then
  sysroot="$FURROW_SYSROOT"
else
  set_name=--core
  { [ "$full" -eq 1 ] || [ "$has_drivers" -eq 1 ]; } && set_name=--full
  sysroot="$(bash "$src/scripts/make-sysroot.sh" "$arch" "$set_name" | tail -n1)"
fi
echo "cross-build.sh: $arch, sysroot $sysroot, build in $build"

generator=(-G Ninja)
command -v ninja >/dev/null 2>&1 || generator=()
common=(-DCMAKE_TOOLCHAIN_FILE="$toolchain" -DCMAKE_SYSROOT="$sysroot")
[ -n "$cpu" ] && common+=(-DFURROW_TARGET_CPU="$cpu")

if [ "$full" -eq 1 ]; then
  echo "== sysroot probe (OpenCV, GeographicLib, libgpiod, yaml-cpp, cairo)"
  cmake -S "$src/toolchains/probe" -B "$build/probe" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "${common[@]}"
  cmake --build "$build/probe" -j "$jobs"
  if [ "$run_tests" -eq 1 ]; then
    ctest --test-dir "$build/probe" -V --no-tests=error
  fi
fi

args=(-DCMAKE_BUILD_TYPE=Release -DFURROW_BUILD_BENCH=OFF)
if [ "$full" -eq 1 ]; then
  args+=(-DFURROW_BUILD_RUNTIME=ON -DFURROW_BUILD_DRIVERS=ON)
elif [ "$has_drivers" -eq 1 ]; then
  args+=(-DFURROW_BUILD_RUNTIME=OFF -DFURROW_BUILD_DRIVERS=ON)
else
  args+=(-DFURROW_CORE_ONLY=ON)
fi
echo "== furrow"
cmake -S "$src" -B "$build" "${generator[@]}" "${args[@]}" "${common[@]}" "${extra[@]}"
cmake --build "$build" -j "$jobs"
if [ "$run_tests" -eq 1 ]; then
  mkdir -p "$build/test-tmp"
  exclude="${FURROW_CROSS_CTEST_EXCLUDE-^runtime\.(slam_system|slam_gnss_faults|live_hil|live_record|live_faults)\$}"
  ctest_args=()
  if [ -n "$exclude" ]; then
    ctest_args=(-E "$exclude")
    echo "cross-build.sh: not run under the emulator (too slow, see the header): ctest -E '$exclude'"
  fi
  TMPDIR="$build/test-tmp" ctest --test-dir "$build" --output-on-failure --no-tests=error -j "$jobs" "${ctest_args[@]}"
fi
