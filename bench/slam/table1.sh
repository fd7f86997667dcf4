#!/usr/bin/env bash
# The paper's Table 1 on furrow's generated sequences: each sequence x mode (vi, loose, tight)
# x N runs of furrow-slam, ATE (SE(3) alignment) by furrow-eval, and the Markdown table in the
# paper's format (mean (std), best in bold, change against vi), twice: online (trajectory.tum,
# every frame as the robot had it: vi and tight as tracked, loose through the pose graph's
# then-latest T_E_W as VINS-Fusion publishes it) and offline (vi, tight: keyframes.tum as the
# map holds them at the end; loose: trajectory_smoothed.tum, the pose graph's final smoothing
# of every frame, which also uses later fixes). Also the raw error of the GNSS
# fixes themselves (gnss.csv vs the RTK-free truth) and a smoothness figure (RMS of the second
# difference of position) per run, and a top-view figure per sequence (WORK/fig_SEQ.{svg,png}:
# truth, vi, loose, tight; the paper's Figures 7 and 9). On sequences whose fixes have
# dropouts (gaps over 5 s in gnss.csv, the conventional set), also each loose and tight run's
# recovery after each dropout (furrow-eval recovery: seconds until its error is back within
# 1.25 x its level before the dropout + 2 cm for 5 s; WORK/recovery.csv). A benchmark, not a
# test: it takes hours at full length.
#
#   bench/slam/table1.sh [--build DIR] [--work DIR] [--runs N] [--duration S] [--realtime]
#                        [--sequences "rosario_like_01 rosario_like_02 ..."]
#
# Defaults: build/ , /tmp/furrow-table1, 5 runs, full-length scenarios, deterministic mode
# (5 identical runs then give std 0: use --realtime for the paper's run-to-run spread).
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
. "$here/bench/slam/common.sh"
build="$here/build"; work=/tmp/furrow-table1; runs=5; duration=""; mode_flag="--deterministic"
sequences="rosario_like_01 rosario_like_02 rosario_like_03 rosario_like_04 rosario_like_05 rosario_like_06"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --realtime) mode_flag="--realtime"; shift ;;
    --sequences) sequences=$2; shift 2 ;;
    -h|--help) sed -n 2,21p "$0"; exit 0 ;;
    *) echo "table1.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
sim="$build/runtime/sim/furrow-sim"; slam="$build/runtime/slam/furrow-slam"; ev="$build/runtime/eval/furrow-eval"
for b in "$sim" "$slam" "$ev"; do [[ -x $b ]] || { echo "table1.sh: $b not built" >&2; exit 2; }; done
mkdir -p "$work"
results="$work/results.csv"; extra="$work/extra.csv"
echo "method,sequence,ate_m" > "$results"
offline="$work/results_offline.csv"; echo "method,sequence,ate_m" > "$offline"
echo "method,sequence,run,ate_m,smoothness_m,wall_s,gnss_attached" > "$extra"
recovery="$work/recovery.csv"; echo "method,sequence,run,from_s,for_s,level_m,peak_m,recovery_s" > "$recovery"
: > "$work/gnss_raw.txt"
for seq in $sequences; do
  dir="$work/seq/$seq${duration:+_${duration}s}"
  make_sequence "$sim" "$here/configs/sim/$seq.yaml" "$dir" /dev/null "$duration"
  for mode in vi loose tight; do
    for ((r = 1; r <= runs; r++)); do
      out="$work/runs/$seq/$mode/$r"; mkdir -p "$out"
      t0=$(date +%s.%N)
      if "$slam" --euroc "$dir" --out "$out" --mode "$mode" $mode_flag --no-eval > "$out/stdout.txt" 2> "$out/stderr.txt"; then
        t1=$(date +%s.%N)
        ate=$("$ev" ape --ref "$dir/groundtruth.tum" --est "$out/trajectory.tum" --json |
              python3 -c 'import json,sys; print(json.load(sys.stdin)["rmse"])')
        smooth=$(python3 - "$out/trajectory.tum" <<'PY'
import sys, math
p = [list(map(float, l.split()[1:4])) for l in open(sys.argv[1]) if l.strip() and not l.startswith('#')]
d2 = [sum((p[i+1][k] - 2*p[i][k] + p[i-1][k])**2 for k in range(3)) for i in range(1, len(p) - 1)]
print(math.sqrt(sum(d2) / max(1, len(d2))))
PY
)
        att=$(grep -o '"gnss_attached":[0-9]*' "$out/run.jsonl" | tail -1 | cut -d: -f2 || true)
        echo "$mode,$seq,$ate" >> "$results"
        off="$out/keyframes.tum"; [[ $mode == loose ]] && off="$out/trajectory_smoothed.tum"
        ate_off=$("$ev" ape --ref "$dir/groundtruth.tum" --est "$off" --json |
                  python3 -c 'import json,sys; print(json.load(sys.stdin)["rmse"])')
        echo "$mode,$seq,$ate_off" >> "$offline"
        echo "$mode,$seq,$r,$ate,$smooth,$(echo "$t1 - $t0" | bc),${att:-}" >> "$extra"
        if [[ $mode != vi ]] && ! "$ev" recovery --ref "$dir/groundtruth.tum" --est "$out/trajectory.tum" \
             --gaps "$dir/gnss.csv" --json > "$out/recovery.json"; then
          echo "table1.sh: no recovery figures for $seq $mode run $r (see above)" >&2
        elif [[ $mode != vi ]]; then
          python3 -c 'import json,sys
for o in json.load(open(sys.argv[1]))["outages"]:
    if o["skipped"]:  # a dropout at the very start or end: no figure
        print("%s,%.2f,%.2f,,,skipped" % (sys.argv[2], o["from_s"], o["for_s"]))
        continue
    print("%s,%.2f,%.2f,%.4f,%.4f,%s" % (sys.argv[2], o["from_s"], o["for_s"], o["level_m"], o["peak_m"],
          "%.2f" % o["recovery_s"] if o["recovered"] else "none"))' "$out/recovery.json" "$mode,$seq,$r" >> "$recovery"
        fi
      else
        echo "$mode,$seq,fail" >> "$results"
      fi
    done
  done
  # The paper's Figures 7 and 9: top view of the truth and the first run of each mode.
  "$ev" plot --ref "$dir/groundtruth.tum" --est "$work/runs/$seq/vi/1/trajectory.tum" \
    --est "$work/runs/$seq/loose/1/trajectory.tum" --est "$work/runs/$seq/tight/1/trajectory.tum" \
    --label vi --label loose --label tight --title "$seq" --out "$work/fig_$seq" >/dev/null ||
    echo "table1.sh: no figure for $seq (a run failed)" >&2
  # The fixes' own error: conventional receiver vs the antenna truth (gnss_rtk.csv is RTK-grade).
  python3 - "$dir" >> "$work/gnss_raw.txt" <<'PY'
import sys, math, csv
d = sys.argv[1]
def rows(f):
    return [r for r in csv.reader(l for l in open(f) if not l.startswith('#'))]
a = {int(r[0]): r for r in rows(d + '/gnss.csv')}
b = {int(r[0]): r for r in rows(d + '/gnss_rtk.csv')}
R = 6378137.0
e = []
for t, r in a.items():
    if t not in b: continue
    la, lo, h = map(float, r[1:4]); lb, lob, hb = map(float, b[t][1:4])
    dn = math.radians(la - lb) * R; de = math.radians(lo - lob) * R * math.cos(math.radians(lb)); du = h - hb
    e.append(dn * dn + de * de + du * du)
print(f"{d}: raw GNSS error rms {math.sqrt(sum(e) / len(e)):.3f} m over {len(e)} fixes")
PY
done
echo "online (trajectory.tum):" | tee "$work/table1.md"
"$ev" table --results "$results" --baseline vi | tee -a "$work/table1.md"
echo "offline (vi, tight: keyframes.tum; loose: trajectory_smoothed.tum):" | tee -a "$work/table1.md"
"$ev" table --results "$offline" --baseline vi | tee -a "$work/table1.md"
cat "$work/gnss_raw.txt"
if [[ $(wc -l < "$recovery") -gt 1 ]]; then
  echo "recovery after the fixes' dropouts (loose, tight; worst over the runs):"
  python3 - "$recovery" <<'PY'
import csv, sys
worst = {}
skipped = {}
for r in csv.DictReader(open(sys.argv[1])):
    k = (r["sequence"], r["method"])
    if r["recovery_s"] == "skipped":
        skipped[k] = skipped.get(k, 0) + 1
        continue
    v = float("inf") if r["recovery_s"] == "none" else float(r["recovery_s"])
    n, w = worst.get(k, (0, 0.0))
    worst[k] = (n + 1, max(w, v))
for (seq, m), (n, w) in sorted(worst.items()):
    print("  %-22s %-6s %3d dropout(s) x runs, worst recovery %s%s" % (seq, m, n, "none (not recovered)" if w == float("inf") else "%.1f s" % w,
          ", %d at the start or end not measured" % skipped[(seq, m)] if (seq, m) in skipped else ""))
PY
fi
echo "per-run figures: $extra; recoveries: $recovery"
