#!/usr/bin/env bash
# furrow's main job, on a fresh Debian bookworm machine:
#   bash scripts/demo.sh [ARGS...]
# Installs the packages (scripts/install-deps.sh: apt-get update + install what is missing),
# builds furrow (RelWithDebInfo) in ${FURROW_BUILD_DIR:-<repo>/build} and runs the demo:
#   - the local bundle-adjustment benchmark furrow-bench-ba (ARGS are passed to it) when that
#     target exists,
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
if cmake --build "$build" --target help 2>/dev/null | grep -Eq '(^|[[:space:]])furrow-bench-ba(:|$)'; then
  cmake --build "$build" -j "$jobs" --target furrow-bench-ba
  exe="$(find "$build" -type f -name furrow-bench-ba -perm -u+x | head -n1)"
  [ -n "$exe" ] || { echo "demo.sh: furrow-bench-ba was built but not found under $build" >&2; exit 1; }
  echo "demo.sh: running $exe $*"
  exec "$exe" "$@"
fi
echo "demo.sh: furrow-bench-ba does not exist yet; running the core test suite instead"
core_tests="$(cmake --build "$build" --target help | sed -nE 's/^(core_test_[A-Za-z0-9_]+):.*/\1/p')"
[ -n "$core_tests" ] || { echo "demo.sh: no core tests found" >&2; exit 1; }
# shellcheck disable=SC2086
cmake --build "$build" -j "$jobs" --target $core_tests
ctest --test-dir "$build" --output-on-failure -L core -j "$jobs"
