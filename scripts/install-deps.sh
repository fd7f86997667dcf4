#!/usr/bin/env bash
# Installs every Debian bookworm package furrow needs (native build, tests, benchmarks,
# cross builds). Idempotent; run as root (or with sudo available).
#   scripts/install-deps.sh            native build + tests + benches
#   scripts/install-deps.sh --cross    also the aarch64/armhf cross compilers and qemu-user
set -euo pipefail
cross=0
for a in "$@"; do
  case "$a" in
    --cross) cross=1 ;;
    *) echo "install-deps.sh: unknown option '$a'" >&2; exit 2 ;;
  esac
done
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
pkgs=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libgeographiclib-dev geographiclib-tools
  libopencv-dev libgpiod-dev catch2
  libceres-dev libbenchmark-dev
  # plots (SVG and PNG from one drawing code) and YAML configs with line numbers in errors
  libcairo2-dev libyaml-cpp-dev
  # real stereo images with ground-truth disparity (aloe) used by the stereo-matching tests
  opencv-doc
  # ROS1 bag I/O for the Rosario dataset's format
  librosbag-storage-dev libsensor-msgs-dev librcpputils-dev libament-index-cpp-dev
  # fuzzing (libFuzzer) and the gpsd tools used to validate furrow's NMEA output
  clang-14 libclang-rt-14-dev gpsd-clients
  # systemd-analyze and systemd-sysusers check the shipped service unit and users (configs/systemd)
  systemd
)
if [ "$cross" -eq 1 ]; then
  pkgs+=(g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user mmdebstrap)
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "install-deps.sh: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "install-deps.sh: all packages present"
fi
