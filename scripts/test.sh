#!/usr/bin/env bash
# furrow's test command (what CI runs through .ci/run). On a fresh Debian bookworm machine:
#   bash scripts/test.sh
# Stages, in order (each one's output also goes to <build>/logs/<stage>.log):
#   deps         scripts/install-deps.sh --cross (apt-get update + install what is missing)
#   native       RelWithDebInfo build of everything (-O2, -g1), ctest
#   sanitize     Debug build (-O0, asserts on, -g1) with ASan+UBSan of the core (and drivers)
#                tests, compiled with clang++-14 (see "Build time"), ctest
#   cross-arm64  aarch64 cross build of the core (and drivers) tests against a Debian sysroot
#                (scripts/make-sysroot.sh, cached), ctest through qemu-aarch64
#   cross-armhf  the same for 32-bit ARM (arm-linux-gnueabihf, qemu-arm)
#   consumer     cmake --install to a temporary prefix + the outside project tests/consumer
#   fuzz         drivers/fuzz/run.sh 60 30: the lexer 60 s, the NMEA and UBX parsers 30 s each,
#                the lexer in parallel with the parsers (only when that script exists)
# Ends with a summary (stage, result, test counts, seconds) and the closing line
# `N passed, N failed` over the ctest tests of all stages, where the consumer check and the
# fuzzing run count as one test each, and a stage that fails before its tests run (deps,
# configure, build) counts as one failed test. Exit status is 0 only when every stage passed.
#
# Options:
#   --no-deps            skip the deps stage (packages already installed)
#   --stages a,b,...     run only these stages (names above)
#   --skip a,b,...       run all but these stages
# Environment:
#   FURROW_CI_BUILD_DIR  build directories (default <repo>/build-ci)
#   FURROW_CI_JOBS       parallel build and test jobs (default: the number of cores)
#   FURROW_SYSROOT_CACHE where sysroots are kept between runs (default /var/cache/furrow-sysroots)
#   FURROW_FUZZ_SECONDS  seconds for the stream-lexer fuzzer in the fuzz stage (default 60)
#   FURROW_FUZZ_PARSER_SECONDS  seconds for each parser fuzzer (default FURROW_FUZZ_SECONDS / 2)
#   FURROW_CI_NATIVE_FLAGS    CMAKE_CXX_FLAGS_RELWITHDEBINFO of the native stage (default -O2 -g1 -DNDEBUG)
#   FURROW_CI_SANITIZE_FLAGS  CMAKE_CXX_FLAGS_DEBUG of the sanitize stage (default -g1)
#   FURROW_CI_SANITIZE_CXX    C++ compiler of the sanitize stage (default clang++-14; g++ gives
#                             the GCC build it used before)
#   FURROW_CI_SANITIZE_OPTIMIZED  tests (suite.name, ;-separated) built with -O1 in the sanitize
#                             stage (default core.preintegration;core.preintegration_euroc)
#   FURROW_CI_CROSS_FLAGS     CMAKE_CXX_FLAGS_RELEASE of the cross stages (default -O1 -DNDEBUG)
#
# Build time (CI must stay well under 40 minutes on 2 cores). Everything below is passed as
# cache variables or arguments from this script; a user's own build keeps CMake's defaults.
#   - native and sanitize: -g1 (line tables and function names: enough for ASan/UBSan reports
#     and backtraces) instead of -g; the same code at the same -O level. Full -g costs about a
#     sixth of the compile time of a test source (test_priors.cpp under ASan: 37.8 -> 32.6 CPU
#     s with -g1). -O1 for the sanitizers was not taken: it makes that source 25 % slower to
#     compile (47 CPU s), a cost paid by every test source, while only core.preintegration is
#     slow under ASan (163 CPU s at -O0; the other core tests take under 2 s each).
#   - FURROW_TEST_PCH=ON (tests/CMakeLists.txt) in native, sanitize and the cross stages: one
#     precompiled header (Catch2 + Eigen) per build instead of each test source parsing them.
#   - fuzz: the parsers' fuzzers get half the lexer's time and run while it runs (see
#     drivers/fuzz/run.sh for why that keeps the fuzzing meaningful).
#   - sanitize: core.preintegration and core.preintegration_euroc (FURROW_TEST_OPTIMIZED in
#     tests/CMakeLists.txt) are compiled with -O1 (still ASan+UBSan, asserts on): at -O0 they ran
#     162 + 150 s (unoptimised Eigen under ASan), at -O1 12 + 13 s; their compile goes from 146 to
#     about 172 CPU s (and they skip the PCH). Net about -260 CPU s. The other tests run in under
#     2 s each at -O0 except the solver tests (73 s together), where -O1's +25 % compile cost
#     (their sources are the heaviest) would eat the gain: left at -O0.
#   - cross stages: -O1 -DNDEBUG instead of Release's -O3 (FURROW_CI_CROSS_FLAGS; a user's own
#     scripts/cross-build.sh keeps Release). The test sources' compile time is ~70 % GCC
#     template instantiation (-ftime-report on the solver tests), which no -O level changes:
#     aarch64, test_solver.cpp, -O3 207 -> -O1 184 CPU s (-11 %). The tests under qemu
#     take a few seconds either way.
#   - sanitize: compiled with clang++-14 (Debian clang-14 + libclang-rt-14-dev, which
#     install-deps.sh installs for the fuzz stage; the deps stage covers them). Same flags:
#     -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer, Debug (-O0,
#     asserts on) -g1, the same PCH (CMake adds -fpch-instantiate-templates for clang) and -O1
#     tests, the same ASAN_OPTIONS/UBSAN_OPTIONS. clang's `undefined` group holds every check of
#     GCC 12's plus float-cast-overflow and function, so nothing is checked less. A source compiles
#     ~3x cheaper: test_gnss_residual.cpp under ASan+UBSan, back to back on the same machine, GCC
#     87.4 CPU s, clang 28.9. The tests run as fast (solver_alloc 10.6 CPU s GCC, 11.0 clang;
#     preintegration at -O1 17.0 / 14.5). Whole stage (27 tests pass): GCC 1523 CPU s (797 s
#     wall at load ~2), clang 969 CPU s, of which 142 ctest (measured at load 8-12: 2556 s wall
#     there, so no wall figure; 969 CPU s is ~500 s on an idle 2-core machine).
#   - where native goes (GCC run before these changes: 1916 CPU s, 1466 s wall at load ~2,
#     .ninja_log): 2619 job-s of compiles: core tests 1261 (test_solver 324, solver_alloc 154,
#     solver_speculative 143, solver_noise 104, preintegration 103, reprojection 89),
#     runtime/slam 653 (tracking 203 and local_mapping 188, each instantiating the solver),
#     benches 215 (bench_ba 124), runtime tests 179, drivers and their tests 95, links 60; then
#     ctest 107 s wall at -j2 (slam_gnss_faults 78, slam_cli 43, slam_system 36: already two
#     tests at a time all along). The benches stay in this stage (the only one with Ceres and
#     Google Benchmark, so they cannot rot).
#   - build order: Ninja 1.11 starts the ready jobs in the order build.ninja declares them, and
#     before this the benchmarks were declared last, so the native build ended with bench_ba.cpp
#     compiling alone for its last ~90 s (1263-1354 s of 1356) while the other core idled; the
#     sanitize and cross builds ended on the solver tests the same way. CMakeLists.txt now adds bench/ before
#     tests/, and tests/CMakeLists.txt declares the heaviest test sources first (only the order
#     changes; the ctest names are the same).
#   - the solver's templates (session 6): GCC 12 spent 63 % of test_solver.cpp's -O0 compile in
#     overload resolution (-ftime-report: 168 of 268 CPU s), mostly inside the per-block lambdas
#     of solver/problem.hpp, which instantiated the Eigen expressions once per (block, block)
#     pair of every functor type. They now only call kernels instantiated once per shape
#     (R, D...); and LevenbergMarquardt<float/double> is instantiated once for all tests
#     (tests/support/solver_instances.cpp, in furrow_catch_main) and once for furrow::slam,
#     under FURROW_SOLVER_EXTERN_TEMPLATES. Measured with g++ -O0 -ftime-report, one source
#     each: a TU adding an InertialResidual to a Problem 39.7 -> 20.2 CPU s, a TU calling
#     LevenbergMarquardt<double>::solve 13.8 -> 2.4 CPU s (extern, back to back), test_solver.cpp 272 ->
#     174 CPU s (overload resolution 168 -> 86). Same arithmetic: the solver tests and the
#     Ceres bench give the same costs to every printed digit.
#   Not taken:
#   - splitting tests/core/test_solver.cpp (the heaviest source: 126 s native, 255 s under
#     ASan) by theme into 4 executables: the themes that test float and double (BA, dense
#     comparison) each instantiate the whole solver for both scalars again, so the 4 sources
#     took about 410 CPU s natively against 256 s for the one (same load); the build is CPU-bound on
#     2 cores, not bound by that one source.
#   - -DEIGEN_UNROLLING_LIMIT=0 (no change in compile time, and it changes the code tested).
#   - clang for the native and cross stages: they test GCC, the project's compiler.
#   - furrow's own headers in the PCH: parsing the solver and residual headers costs 0.7 CPU s
#     per source (Eigen + Catch2 alone 2.3 CPU s, with them 3.0, -O2 -g1); the cost is the
#     instantiation, which a GCC PCH does not share. Bigger GCC garbage-collector parameters:
#     collection is 5 % of test_lie.cpp's compile (-ftime-report), instantiation 50 %.
#   Every test still runs in every stage it ran in; the ctest names are unchanged.
set -uo pipefail

src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${FURROW_CI_BUILD_DIR:-$src/build-ci}"
jobs="${FURROW_CI_JOBS:-$(nproc 2>/dev/null || echo 2)}"
fuzz_seconds="${FURROW_FUZZ_SECONDS:-60}"
fuzz_parser_seconds="${FURROW_FUZZ_PARSER_SECONDS:-$(( (fuzz_seconds + 1) / 2 ))}"
native_flags="${FURROW_CI_NATIVE_FLAGS:--O2 -g1 -DNDEBUG}"
sanitize_flags="${FURROW_CI_SANITIZE_FLAGS:--g1}"
sanitize_optimized="${FURROW_CI_SANITIZE_OPTIMIZED-core.preintegration;core.preintegration_euroc}"
cross_flags="${FURROW_CI_CROSS_FLAGS:--O1 -DNDEBUG}"
sanitize_cxx="${FURROW_CI_SANITIZE_CXX:-clang++-14}"
all_stages=(deps native sanitize cross-arm64 cross-armhf consumer fuzz)

only=""
skip=""
while [ $# -gt 0 ]; do
  case "$1" in
    --no-deps) skip="$skip,deps" ;;
    --stages) shift; only="${1:-}" ;;
    --stages=*) only="${1#*=}" ;;
    --skip) shift; skip="$skip,${1:-}" ;;
    --skip=*) skip="$skip,${1#*=}" ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) echo "test.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
for s in ${only//,/ } ${skip//,/ }; do
  case " ${all_stages[*]} " in
    *" $s "*) ;;
    *) echo "test.sh: unknown stage '$s' (stages: ${all_stages[*]})" >&2; exit 2 ;;
  esac
done
wanted() {
  local s="$1"
  if [ -n "$only" ] && [[ ",$only," != *",$s,"* ]]; then return 1; fi
  [[ ",$skip," != *",$s,"* ]]
}

mkdir -p "$out/logs" "$out/counts"
generator=(-G Ninja)
command -v ninja >/dev/null 2>&1 || generator=()
has_drivers=0
[ -f "$src/drivers/CMakeLists.txt" ] && has_drivers=1

# ---- helpers -----------------------------------------------------------------------------------
# run_ctest STAGE DIR [ctest args]: runs the tests of DIR, records "passed failed" for STAGE.
run_ctest() {
  local stage="$1" dir="$2"
  shift 2
  local log="$out/logs/$stage.ctest.log" rc
  ctest --test-dir "$dir" --output-on-failure --no-tests=error -j "$jobs" "$@" 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  local line passed=0 failed=0 total
  line="$(grep -Eo '[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -n1)"
  if [ -n "$line" ]; then
    failed="$(sed -E 's/.*passed, ([0-9]+) tests? failed.*/\1/' <<<"$line")"
    total="$(sed -E 's/.*out of ([0-9]+)/\1/' <<<"$line")"
    passed=$((total - failed))
  fi
  if [ "$rc" -ne 0 ] && [ "$failed" -eq 0 ]; then failed=1; fi  # e.g. no tests found
  echo "$passed $failed" >"$out/counts/$stage"
  return "$rc"
}

# configure_build STAGE DIR [cmake args]: configure + build everything in DIR.
configure_build() {
  local stage="$1" dir="$2"
  shift 2
  echo "+ cmake -S $src -B $dir $*"
  cmake -S "$src" -B "$dir" "${generator[@]}" "$@" || return 1
  echo "+ cmake --build $dir -j $jobs"
  cmake --build "$dir" -j "$jobs" || return 1
}

# ---- stages ------------------------------------------------------------------------------------
stage_deps() {
  bash "$src/scripts/install-deps.sh" --cross
}

stage_native() {
  # -O2 as RelWithDebInfo, line tables only (-g1): see "Build time" above.
  configure_build native "$out/native" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFURROW_TEST_PCH=ON \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$native_flags" || return 1
  run_ctest native "$out/native"
}

stage_sanitize() {
  # shellcheck disable=SC2054  # the comma is part of the sanitizer list
  local args=(-DCMAKE_BUILD_TYPE=Debug -DFURROW_SANITIZE=address,undefined
              "-DCMAKE_CXX_COMPILER=$sanitize_cxx"
              "-DCMAKE_CXX_FLAGS_DEBUG=$sanitize_flags" -DFURROW_TEST_PCH=ON
              "-DFURROW_TEST_OPTIMIZED=$sanitize_optimized"
              -DFURROW_BUILD_RUNTIME=OFF -DFURROW_BUILD_BENCH=OFF)
  [ "$has_drivers" -eq 1 ] || args+=(-DFURROW_CORE_ONLY=ON)
  configure_build sanitize "$out/sanitize" "${args[@]}" || return 1
  export ASAN_OPTIONS="detect_leaks=1:detect_stack_use_after_return=1:check_initialization_order=1:strict_string_checks=1"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  run_ctest sanitize "$out/sanitize"
}

# stage_cross ARCH: scripts/cross-build.sh (sysroot, toolchain, build), then ctest via qemu.
stage_cross() {
  local arch="$1"
  # -O1 instead of Release's -O3 for these test builds: see "Build time" above.
  bash "$src/scripts/cross-build.sh" "$arch" --no-test --build-dir "$out/cross-$arch" -- -DFURROW_TEST_PCH=ON \
    "-DCMAKE_CXX_FLAGS_RELEASE=$cross_flags" || return 1
  run_ctest "cross-$arch" "$out/cross-$arch"
}
stage_cross-arm64() { stage_cross arm64; }
stage_cross-armhf() { stage_cross armhf; }

stage_consumer() {
  bash "$src/scripts/check-consumer.sh" "$out/consumer" || return 1
  echo "1 0" >"$out/counts/consumer"
}

stage_fuzz() {
  if [ ! -f "$src/drivers/fuzz/run.sh" ]; then
    echo "no drivers/fuzz/run.sh yet: nothing to fuzz"
    echo "skipped" >"$out/counts/fuzz.skipped"
    return 0
  fi
  FURROW_FUZZ_BUILD_DIR="$out/fuzz" FURROW_FUZZ_JOBS="$jobs" \
    bash "$src/drivers/fuzz/run.sh" "$fuzz_seconds" "$fuzz_parser_seconds" || return 1
  echo "1 0" >"$out/counts/fuzz"
}

# CPU seconds (user + system) used so far by finished child processes: the honest measure of a
# stage's cost when other work shares the cores (an idle 2-core machine needs about cpu/2 s
# for the parallel build parts).
# Sets cpu_ms. Called directly, not in $(...): `times` must run in this shell.
cpu_now() {
  times >"$out/.times"
  cpu_ms=$(awk 'function ms(t,  m) { m = t; sub(/m.*/, "", m); sub(/^[0-9]+m/, "", t); sub(/s$/, "", t); return int((m * 60 + t) * 1000) }
       NR == 2 { print ms($1) + ms($2) }' "$out/.times")
}

# ---- run ---------------------------------------------------------------------------------------
declare -A result seconds cpu
run_start=$(date +%s)
echo "furrow test.sh: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), build in $out"
for s in "${all_stages[@]}"; do
  wanted "$s" || { result[$s]="-"; continue; }
  rm -f "$out/counts/$s" "$out/counts/$s.skipped"
  echo
  echo "================ stage $s ($(date -u +%H:%M:%S) UTC) ================"
  t0=$(date +%s)
  cpu_now; c0=$cpu_ms
  ( set -o pipefail; "stage_$s" ) 2>&1 | tee "$out/logs/$s.log"
  rc=${PIPESTATUS[0]}
  seconds[$s]=$(( $(date +%s) - t0 ))
  cpu_now; cpu[$s]=$(( (cpu_ms - c0) / 1000 ))
  if [ "$rc" -eq 0 ]; then
    result[$s]="PASS"
    [ -f "$out/counts/$s.skipped" ] && result[$s]="SKIP"
  else
    result[$s]="FAIL"
    # Failed before any test ran (or outside ctest): one failure for the stage.
    [ -f "$out/counts/$s" ] || echo "0 1" >"$out/counts/$s"
  fi
  echo "---------------- stage $s: ${result[$s]} in ${seconds[$s]} s (${cpu[$s]} CPU s) ----------------"
done

total_passed=0
total_failed=0
status=0
cpu_now
{
  echo
  echo "================ summary ================"
  printf '%-12s %-6s %7s %7s %8s %8s\n' stage result passed failed wall_s cpu_s
  for s in "${all_stages[@]}"; do
    if [ "${result[$s]}" = "-" ]; then
      printf '%-12s %s\n' "$s" "not run (deselected)"
      continue
    fi
    p=-; f=-
    if [ -f "$out/counts/$s" ]; then
      read -r p f <"$out/counts/$s"
      total_passed=$((total_passed + p))
      total_failed=$((total_failed + f))
    fi
    printf '%-12s %-6s %7s %7s %8s %8s\n' "$s" "${result[$s]}" "$p" "$f" "${seconds[$s]}" "${cpu[$s]}"
    [ "${result[$s]}" = "FAIL" ] && status=1
  done
  echo "total: $(( $(date +%s) - run_start )) s wall, $(( cpu_ms / 1000 )) s CPU; load average now $(cut -d' ' -f1-3 /proc/loadavg); logs in $out/logs"
  if [ "$status" -eq 0 ] && [ "$total_passed" -eq 0 ]; then
    echo "no test ran"
    status=1
    total_failed=$((total_failed + 1))
  fi
  echo "${total_passed} passed, ${total_failed} failed"
} >"$out/summary.txt"
cat "$out/summary.txt"
exit "$status"
