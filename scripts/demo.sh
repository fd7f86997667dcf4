#!/usr/bin/env bash
# furrow's main job, on a fresh Debian bookworm machine:
#   bash scripts/demo.sh [--no-deps] [ARGS...]
# Installs the packages (scripts/install-deps.sh: apt-get update + install what is missing),
# builds furrow (RelWithDebInfo) in ${FURROW_BUILD_DIR:-<repo>/build} and runs the demo:
#   - the stereo-inertial SLAM on a generated field sequence when furrow-slam exists: furrow-sim
#     generates configs/sim/rosario_like_01.yaml shortened to ${FURROW_DEMO_DURATION_S:-60} s into
#     ${FURROW_DEMO_DIR:-<build>/demo}/rosario_like_01 (reused when already complete), then
#     furrow-slam runs on it in deterministic mode (ARGS are passed to furrow-slam, e.g.
#     --realtime) and prints the ATE against the ground truth and the trajectory plot's path;
#   - otherwise the local bundle-adjustment benchmark furrow-bench-ba (ARGS are passed to it)
#     when that target exists,
#   - otherwise the core test suite.
# Options: --no-deps skips the package installation.
set -euo pipefail
src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FURROW_BUILD_DIR:-$src/build}"
jobs="${FURROW_JOBS:-$(nproc 2>/dev/null || echo 2)}"
deps=1
if [ "${1:-}" = "--no-deps" ]; then deps=0; shift; fi

[ "$deps" -eq 1 ] && bash "$src/scripts/install-deps.sh"
generator=(-G Ninja)
command -v ninja >/dev/null 2>&1 || generator=()
cmake -S "$src" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo

# Targets are read from the generated build system, so the demo follows what exists.
targets="$(cmake --build "$build" --target help 2>/dev/null || true)"
has_target() { grep -Eq "(^|[[:space:]])$1(:|\$)" <<<"$targets"; }
find_exe() {
  local exe
  exe="$(find "$build" -type f -name "$1" -perm -u+x | head -n1)"
  [ -n "$exe" ] || { echo "demo.sh: $1 was built but not found under $build" >&2; exit 1; }
  echo "$exe"
}

if has_target furrow-slam && has_target furrow-sim; then
  cmake --build "$build" -j "$jobs" --target furrow-sim furrow-slam
  sim="$(find_exe furrow-sim)"
  slam="$(find_exe furrow-slam)"
  duration="${FURROW_DEMO_DURATION_S:-60}"
  work="${FURROW_DEMO_DIR:-$build/demo}"
  seq="$work/rosario_like_01"
  out="$work/rosario_like_01_slam"
  stamp="$seq/.demo-complete-${duration}s"
  mkdir -p "$work"
  if [ -f "$stamp" ]; then
    echo "demo.sh: reusing the generated sequence $seq ($duration s)"
  else
    rm -rf "$seq"
    echo "demo.sh: generating $duration s of configs/sim/rosario_like_01.yaml into $seq"
    t0=$(date +%s.%N)
    "$sim" --scenario "$src/configs/sim/rosario_like_01.yaml" --duration "$duration" \
      --set output.bag=false --out "$seq"
    t1=$(date +%s.%N)
    awk -v a="$t0" -v b="$t1" 'BEGIN { printf "demo.sh: sequence generated in %.1f s\n", b - a }'
    touch "$stamp"
  fi
  echo "demo.sh: running $slam --euroc $seq --out $out --deterministic $*"
  t0=$(date +%s.%N)
  "$slam" --euroc "$seq" --out "$out" --deterministic "$@"
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" -v d="$duration" \
    'BEGIN { printf "demo.sh: SLAM on %d s of data took %.1f s (%.1fx real time)\n", d, b - a, d / (b - a) }'
  if [ -f "$out/ate.json" ]; then
    echo "demo.sh: ATE: $(cat "$out/ate.json")"
    echo "demo.sh: trajectory plot: $out/trajectory.png (and .svg); outputs in $out"
  fi
  exit 0
fi

if has_target furrow-bench-ba; then
  cmake --build "$build" -j "$jobs" --target furrow-bench-ba
  exe="$(find_exe furrow-bench-ba)"
  echo "demo.sh: running $exe $*"
  exec "$exe" "$@"
fi
echo "demo.sh: furrow-slam and furrow-bench-ba do not exist yet; running the core test suite instead"
core_tests="$(sed -nE 's/^(core_test_[A-Za-z0-9_]+):.*/\1/p' <<<"$targets")"
[ -n "$core_tests" ] || { echo "demo.sh: no core tests found" >&2; exit 1; }
# shellcheck disable=SC2086
cmake --build "$build" -j "$jobs" --target $core_tests
ctest --test-dir "$build" --output-on-failure -L core -j "$jobs"
