#!/usr/bin/env bash
# Issue 8's soak run: furrow-run plays a long generated field sequence (configs/sim/long_run.yaml,
# cut to --minutes) in real time through the real driver stack, while this script samples the
# process's resident memory (VmRSS) every 60 s. Prints the RSS per minute, its growth from
# minute 2 to the end, and the reader → SLAM queues' high-water marks and drops of every
# health line (so a queue that grows shows), and the run's summary.
#
#   bench/live/hil_soak.sh [--build DIR] [--work DIR] [--minutes M] [--seq DIR]
#
# Defaults: build/, /tmp/furrow-hil-soak, 20 minutes; --seq reuses a generated sequence.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
build="$here/build"; work=/tmp/furrow-hil-soak; minutes=20; seq=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --minutes) minutes=$2; shift 2 ;;
    --seq) seq=$2; shift 2 ;;
    -h|--help) sed -n 2,10p "$0"; exit 0 ;;
    *) echo "hil_soak.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
sim="$build/runtime/sim/furrow-sim"; run="$build/runtime/live/furrow-run"
for b in "$sim" "$run"; do [[ -x $b ]] || { echo "hil_soak.sh: $b not built" >&2; exit 2; }; done
mkdir -p "$work"
if [[ -z $seq ]]; then
  seq="$work/seq_${minutes}min"  # one per length: a shorter one is not reused for a longer run
  # furrow-sim writes furrow.yaml before the images: only a finished sequence is reused.
  if [[ ! -f $seq/.complete ]]; then
    rm -rf "$seq"
    "$sim" --scenario "$here/configs/sim/long_run.yaml" --duration $((minutes * 60 + 30)) --out "$seq" > "$work/sim.log"
    touch "$seq/.complete"
  fi
fi
out="$work/out"; rm -rf "$out"
"$run" --config "$here/configs/robot/rosario_like.yaml" --hil "$seq" --out "$out" --duration $((minutes * 60)) \
  > "$work/run.log" 2>&1 &
pid=$!
rss="$work/rss.txt"; : > "$rss"
for ((m = 0; m <= minutes; ++m)); do
  kb=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  [[ -n $kb ]] || break
  echo "$m $kb" >> "$rss"
  for ((s = 0; s < 60; ++s)); do kill -0 $pid 2>/dev/null || break; sleep 1; done
done
wait $pid || { echo "hil_soak.sh: furrow-run failed, see $work/run.log" >&2; exit 1; }
echo "minute  VmRSS [MB]"
awk '{printf "%6d  %8.1f\n", $1, $2 / 1024}' "$rss"
python3 - "$rss" "$out/health.jsonl" <<'PY'
import json, sys
rows = [tuple(map(int, l.split())) for l in open(sys.argv[1]) if l.strip()]
after = [kb for m, kb in rows if m >= 2]
if len(after) >= 2:
    print("RSS from minute 2 to the end: %.1f -> %.1f MB (%+.1f MB, max %.1f MB)" %
          (after[0] / 1024, after[-1] / 1024, (after[-1] - after[0]) / 1024, max(after) / 1024))
hw = {}
drops = {}
for line in open(sys.argv[2]):
    d = json.loads(line)
    if d.get("type") != "health":
        continue
    for name, s in d.get("sensors", {}).items():
        hw.setdefault(name, []).append(s.get("queue_high_water", 0))
        drops[name] = s.get("dropped", 0)
for name in hw:
    print("queue %-7s high-water first/last/max %d/%d/%d, dropped %d" % (name, hw[name][0], hw[name][-1], max(hw[name]), drops[name]))
PY
tail -n 1 "$out/health.jsonl"
