#!/usr/bin/env bash
# Builds (or reuses) a Debian bookworm sysroot for cross-compiling furrow.
#
#   scripts/make-sysroot.sh ARCH [DIR] [--core|--full]
#
#   ARCH    arm64 (alias aarch64) or armhf (alias arm)
#   DIR     where the sysroot goes; default ${FURROW_SYSROOT_CACHE:-/var/cache/furrow-sysroots}/
#           bookworm-ARCH-{core,full}
#   --core  the minimal set for furrow::core and its tests (libc, libstdc++, Eigen,
#           GeographicLib, Catch2)
#   --full  (default) also what the drivers and the runtime link: libgpiod, OpenCV (all of
#           libopencv-dev: its CMake package needs every module present), yaml-cpp, cairo,
#           ROS1 bag storage and sensor_msgs (furrow-sim's bag writer, furrow_slam's BagSource)
#
# Extra packages: FURROW_SYSROOT_EXTRA_PACKAGES="libfoo-dev libbar-dev".
# Mirror: FURROW_DEBIAN_MIRROR (default http://deb.debian.org/debian).
#
# The sysroot is extracted with `mmdebstrap --variant=extract` (no maintainer scripts run, no
# emulation needed). Because no maintainer scripts run, the update-alternatives links of BLAS
# and LAPACK (which OpenCV's core library needs) are created here by hand.
#
# A stamp file in DIR records the architecture, the Debian suites and the sorted package list;
# when it matches, the existing sysroot is reused as is. Builds go to a temporary directory that
# is renamed into place only when complete, under a lock, so an interrupted or concurrent run
# never leaves a half-made sysroot behind. The last line on stdout is the sysroot's path.
set -euo pipefail

usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }

arch=""
dir=""
set_name="full"
for a in "$@"; do
  case "$a" in
    --core) set_name="core" ;;
    --full) set_name="full" ;;
    -h|--help) usage ;;
    -*) echo "make-sysroot.sh: unknown option '$a'" >&2; usage ;;
    *)
      if [ -z "$arch" ]; then arch="$a"
      elif [ -z "$dir" ]; then dir="$a"
      else echo "make-sysroot.sh: too many arguments" >&2; usage
      fi ;;
  esac
done
[ -n "$arch" ] || usage

case "$arch" in
  arm64|aarch64) deb_arch=arm64; triple=aarch64-linux-gnu ;;
  armhf|arm)     deb_arch=armhf; triple=arm-linux-gnueabihf ;;
  *) echo "make-sysroot.sh: unsupported ARCH '$arch' (arm64 or armhf)" >&2; exit 2 ;;
esac

cache="${FURROW_SYSROOT_CACHE:-/var/cache/furrow-sysroots}"
[ -n "$dir" ] || dir="$cache/bookworm-$deb_arch-$set_name"
mirror="${FURROW_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
security="${FURROW_DEBIAN_SECURITY_MIRROR:-http://deb.debian.org/debian-security}"

pkgs=(libc6-dev libstdc++-12-dev libeigen3-dev libgeographiclib-dev catch2)
if [ "$set_name" = "full" ]; then
  # OpenCV's CMake package (OpenCVConfig.cmake) is in libopencv-dev, which pulls in every
  # module: the per-module -dev packages alone cannot be found by find_package(OpenCV).
  pkgs+=(libgpiod-dev libopencv-dev libyaml-cpp-dev libcairo2-dev)
  # ROS1 bags (the Rosario dataset's format); rosbag/bag.h also needs the pluginlib,
  # class_loader, rcpputils, rcutils and ament_index_cpp headers.
  pkgs+=(librosbag-storage-dev libsensor-msgs-dev librcpputils-dev libament-index-cpp-dev)
fi
# shellcheck disable=SC2206
pkgs+=(${FURROW_SYSROOT_EXTRA_PACKAGES:-})
pkg_list="$(printf '%s\n' "${pkgs[@]}" | sort -u | paste -sd, -)"
stamp_text="furrow-sysroot v1
arch=$deb_arch
suites=bookworm bookworm-updates bookworm-security
mirror=$mirror
packages=$pkg_list"

stamp="$dir/.furrow-sysroot-stamp"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$stamp_text" ]; then
  # A sysroot cached before /dev was dropped (see below): drop it now.
  [ -d "$dir/dev" ] && rm -rf "$dir/dev"
  echo "make-sysroot.sh: reusing $dir" >&2
  echo "$dir"
  exit 0
fi

command -v mmdebstrap >/dev/null || {
  echo "make-sysroot.sh: mmdebstrap not found (scripts/install-deps.sh --cross installs it)" >&2
  exit 1
}

parent="$(dirname "$dir")"
mkdir -p "$parent"
exec 9>"$dir.lock"
flock 9
# Another run may have finished the same sysroot while this one waited for the lock.
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$stamp_text" ]; then
  echo "make-sysroot.sh: reusing $dir (built by a concurrent run)" >&2
  echo "$dir"
  exit 0
fi

tmp="$dir.tmp.$$"
rm -rf "$tmp"
trap 'rm -rf "$tmp"' EXIT
echo "make-sysroot.sh: building the $deb_arch ($set_name) sysroot in $dir" >&2
start=$(date +%s)
# Sources are given explicitly so mmdebstrap never reads them from stdin (CI has none).
mmdebstrap --quiet --variant=extract --architectures="$deb_arch" \
  --aptopt='Acquire::Retries "3"' \
  --include="$pkg_list" \
  bookworm "$tmp" \
  "deb $mirror bookworm main" \
  "deb $mirror bookworm-updates main" \
  "deb $security bookworm-security main" </dev/null >&2

libdir="$tmp/usr/lib/$triple"
[ -d "$libdir" ] || { echo "make-sysroot.sh: $libdir missing after extraction" >&2; exit 1; }
# update-alternatives did not run: point the generic BLAS/LAPACK sonames at the reference
# implementations that the packages put in subfolders.
for lib in blas lapack; do
  if [ -e "$libdir/$lib/lib$lib.so.3" ] && [ ! -e "$libdir/lib$lib.so.3" ]; then
    ln -sf "$lib/lib$lib.so.3" "$libdir/lib$lib.so.3"
  fi
done
# The dynamic loader must be where the binaries' PT_INTERP says (qemu -L resolves it there).
case "$deb_arch" in
  arm64) interp=lib/ld-linux-aarch64.so.1 ;;
  armhf) interp=lib/ld-linux-armhf.so.3 ;;
esac
[ -e "$tmp/$interp" ] || { echo "make-sysroot.sh: dynamic loader /$interp missing in the sysroot" >&2; exit 1; }
# No /dev: qemu-user -L looks paths up in the sysroot first, and mmdebstrap's device nodes there
# (without a devpts under dev/pts) make openpty() and the like fail for the emulated tests;
# without it they fall through to the build machine's /dev. A build needs no device nodes.
rm -rf "$tmp/dev"
# Keep the sysroot small: documentation, locales and apt's download cache are not needed.
rm -rf "$tmp/usr/share/doc" "$tmp/usr/share/man" "$tmp/usr/share/locale" "$tmp/var/cache/apt/archives"/*.deb

printf '%s\n' "$stamp_text" >"$tmp/.furrow-sysroot-stamp"
rm -rf "$dir"
mv "$tmp" "$dir"
trap - EXIT
echo "make-sysroot.sh: $dir ready in $(( $(date +%s) - start )) s ($(du -sh "$dir" | cut -f1))" >&2
echo "$dir"
