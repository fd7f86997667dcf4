#!/usr/bin/env bash
# Proves the installed package works for an outside project:
#   1. configures furrow (core only, no tests) and `cmake --install`s it to a temporary prefix,
#   2. configures tests/consumer with CMAKE_PREFIX_PATH=<prefix> (find_package(furrow CONFIG)),
#   3. builds and runs it, and checks its output.
#
#   scripts/check-consumer.sh [--drivers] [WORK_DIR]   (default: a fresh mktemp directory, removed after)
#
#   --drivers  installs furrow with its drivers too (FURROW_BUILD_DRIVERS, no runtime) and also
#              builds and runs the consumer's furrow::drivers program (component `drivers`)
set -euo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
drivers=0
if [ "${1:-}" = "--drivers" ]; then drivers=1; shift; fi
if [ $# -ge 1 ]; then
  work="$1"; rm -rf "$work"; mkdir -p "$work"; keep=1
else
  work="$(mktemp -d)"; keep=0
fi
cleanup() { [ "$keep" -eq 1 ] || rm -rf "$work"; }
trap cleanup EXIT
prefix="$work/prefix"
gen=()
command -v ninja >/dev/null && gen=(-G Ninja)

echo "== check-consumer: install furrow to $prefix"
what=(-DFURROW_CORE_ONLY=ON)
[ "$drivers" -eq 1 ] && what=(-DFURROW_BUILD_DRIVERS=ON -DFURROW_BUILD_RUNTIME=OFF -DFURROW_BUILD_BENCH=OFF)
cmake -S "$src" -B "$work/furrow-build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release \
  "${what[@]}" -DFURROW_BUILD_TESTS=OFF -DCMAKE_INSTALL_PREFIX="$prefix" >/dev/null
cmake --build "$work/furrow-build"
cmake --install "$work/furrow-build"
for f in include/furrow/lie/se3.hpp include/furrow/common/types.hpp include/furrow/common/error.hpp; do
  [ -f "$prefix/$f" ] || { echo "check-consumer: $prefix/$f was not installed" >&2; exit 1; }
done
config="$(find "$prefix" -name furrowConfig.cmake | head -n1)"
[ -n "$config" ] || { echo "check-consumer: no furrowConfig.cmake under $prefix" >&2; exit 1; }
echo "   package config: ${config#"$prefix"/}"

echo "== check-consumer: build tests/consumer against it"
# A copy of the consumer outside the source tree, so nothing can reach furrow's sources by a
# relative path.
cp -r "$src/tests/consumer" "$work/consumer-src"
cmake -S "$work/consumer-src" -B "$work/consumer-build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" -DFURROW_EXPECTED_PREFIX="$prefix" -DFURROW_CONSUMER_DRIVERS="$drivers"
cmake --build "$work/consumer-build"

echo "== check-consumer: run"
out="$("$work/consumer-build/furrow_consumer")" || { echo "$out"; echo "check-consumer: consumer exited non-zero" >&2; exit 1; }
echo "$out"
version="$(sed -n 's/^project(furrow VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")"
grep -qx "furrow-consumer: furrow $version" <<<"$out" || {
  echo "check-consumer: consumer did not report furrow $version" >&2; exit 1; }
[ "$(grep -c ' ok$' <<<"$out")" -eq 3 ] || { echo "check-consumer: expected 3 passing checks" >&2; exit 1; }
grep -qx "furrow-consumer: OK" <<<"$out" || { echo "check-consumer: no OK line" >&2; exit 1; }
if [ "$drivers" -eq 1 ]; then
  out="$("$work/consumer-build/furrow_consumer_drivers")" || {
    echo "$out"; echo "check-consumer: drivers consumer exited non-zero" >&2; exit 1; }
  echo "$out"
  [ "$(grep -c ' ok$' <<<"$out")" -eq 2 ] || { echo "check-consumer: expected 2 passing driver checks" >&2; exit 1; }
  grep -qx "furrow-consumer-drivers: OK" <<<"$out" || { echo "check-consumer: no drivers OK line" >&2; exit 1; }
fi
echo "check-consumer: passed"
