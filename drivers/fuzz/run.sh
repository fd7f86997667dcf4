#!/usr/bin/env bash
# Build the drivers' libFuzzer targets with clang-14 and run them: the stream lexer for SECONDS
# (default 60), the NMEA and UBX parsers for PARSER_SECONDS each (default SECONDS / 2).
# Usage: drivers/fuzz/run.sh [SECONDS [PARSER_SECONDS]]   (env: FURROW_FUZZ_BUILD_DIR, FURROW_FUZZ_JOBS)
# Seeds: the gpsd captures in $FURROW_SHARED_DATA_DIR/gpsd (whole files for the lexer, single
# sentences / payloads for the parsers). A crash leaves crash-* files in the run directory and
# makes the script fail.
# Why the parsers get less time: their inputs are one sentence / one payload and their coverage
# levels off early. From an empty corpus (a fresh clone) the NMEA fuzzer reached cov 385 within
# 260k runs of its 30 s, the level a 60 s run over the corpus of earlier runs ends at, and the
# UBX fuzzer reached its 41 within 63k runs (under a second); the lexer, whose inputs are whole
# multi-frame streams, was still finding new coverage at the end of its 60 s, so it keeps them.
# With FURROW_FUZZ_JOBS >= 2 the lexer runs on one core while the parsers run one after the
# other on another (libFuzzer is single-threaded): max(SECONDS, 2 * PARSER_SECONDS) of wall
# time instead of the sum.
set -euo pipefail
seconds="${1:-60}"
parser_seconds="${2:-$(( (seconds + 1) / 2 ))}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="${FURROW_FUZZ_BUILD_DIR:-$root/build-fuzz}"
data="${FURROW_SHARED_DATA_DIR:-$root/../shared/data}"
jobs="${FURROW_FUZZ_JOBS:-2}"

cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++-14 -DFURROW_FUZZ=ON \
  -DFURROW_BUILD_TESTS=OFF -DFURROW_BUILD_BENCH=OFF -DFURROW_BUILD_RUNTIME=OFF >/dev/null
cmake --build "$build" --target fuzz_lexer fuzz_nmea fuzz_ubx -j"$jobs"

work="$build/fuzz-run"
mkdir -p "$work"/{corpus_lexer,corpus_nmea,corpus_ubx,seeds_lexer,seeds_nmea,seeds_ubx}
if [ -d "$data/gpsd" ]; then
  cp -f --no-preserve=mode "$data"/gpsd/*.log "$work/seeds_lexer/" 2>/dev/null || true
  # one seed per distinct NMEA address (the sentence without "*hh")
  grep -ah '^\$' "$data"/gpsd/*.log | tr -d '\r' | sed 's/\*..$//' | awk -F, '!seen[$1]++' |
    { i=0; while IFS= read -r line; do i=$((i+1)); printf '%s' "$line" > "$work/seeds_nmea/s$i"; done; }
  # UBX payloads: a selector byte + payload, extracted with a tiny parser
  python3 - "$data/gpsd" "$work/seeds_ubx" <<'PY' || true
import os, struct, sys
src, dst = sys.argv[1], sys.argv[2]
sel = {0x07: 0, 0x14: 1, 0x36: 2, 0x03: 3, 0x04: 4, 0x3C: 5}
n = 0
for f in sorted(os.listdir(src)):
    if not f.endswith('.log'): continue
    d = open(os.path.join(src, f), 'rb').read()
    i = 0
    while i + 8 <= len(d) and n < 200:
        if d[i] == 0xB5 and d[i+1] == 0x62:
            cls, mid, ln = d[i+2], d[i+3], struct.unpack('<H', d[i+4:i+6])[0]
            if cls == 1 and mid in sel:
                open(os.path.join(dst, '%s_%d' % (f, n)), 'wb').write(bytes([sel[mid]]) + d[i+6:i+6+ln]); n += 1
            i += 8 + ln
        else:
            i += 1
PY
fi

declare -A max_len=([lexer]=4096 [nmea]=256 [ubx]=128)  # a few frames / one sentence / one payload
declare -A budget=([lexer]="$seconds" [nmea]="$parser_seconds" [ubx]="$parser_seconds")
# fuzz_one T: runs fuzz_T for its budget; the exit status goes to fuzz_T.rc, the output to fuzz_T.log.
fuzz_one() {
  local t="$1" rc=0
  (cd "$work" && "$build/drivers/fuzz_$t" -max_total_time="${budget[$t]}" -max_len="${max_len[$t]}" \
      -print_final_stats=1 -artifact_prefix="$work/crash_$t-" "corpus_$t" "seeds_$t" >"$work/fuzz_$t.log" 2>&1) || rc=$?
  echo "$rc" >"$work/fuzz_$t.rc"
}
rm -f "$work"/fuzz_*.rc
echo "== fuzz_lexer for ${seconds}s, fuzz_nmea and fuzz_ubx for ${parser_seconds}s each ($jobs jobs)"
if [ "$jobs" -ge 2 ]; then
  fuzz_one lexer &
  lexer_pid=$!
  fuzz_one nmea
  fuzz_one ubx
  wait "$lexer_pid"
else
  for t in lexer nmea ubx; do fuzz_one "$t"; done
fi

status=0
for t in lexer nmea ubx; do
  log="$work/fuzz_$t.log"
  echo "== fuzz_$t (${budget[$t]}s)"
  if [ "$(cat "$work/fuzz_$t.rc" 2>/dev/null || echo 1)" != 0 ]; then
    status=1
    tail -n 40 "$log"
  fi
  grep -E "INITED|DONE|stat::number_of_executed_units|stat::average_exec_per_sec" "$log" || true
done
ls "$work"/crash_* 2>/dev/null && status=1
exit $status
