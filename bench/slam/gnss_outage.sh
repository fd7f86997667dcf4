#!/usr/bin/env bash
# What a GNSS outage costs the tight fusion, over several sequences: for each generated
# sequence, furrow-slam --mode tight --deterministic on its fixes (fault-free) and on
# the same fixes with an outage cut out (none with AT <= t - t0 < AT+FOR, t0 the sequence's
# first ground-truth stamp), and the ratio of the two online ATEs (trajectory.tum, SE(3)
# alignment by furrow-eval). Issue 8's fault goal asks for <= 1.25 with all its faults in real
# time (bench/live/hil_faults.sh, one sequence); this is the GNSS outage alone, deterministic, so
# a change can be judged over more than one sequence. Also how the gap run recovers (furrow-eval
# recovery: seconds after the outage until its error is back within 1.25 x its level before the
# outage + 2 cm for 5 s, and its peak error). A benchmark, not a test.
#
#   bench/slam/gnss_outage.sh [--build DIR] [--work DIR] [--gap AT:FOR] [--duration S]
#                             [--config-set "KEY: VALUE"] [--sequences "rosario_like_01 ..."]
#
# Defaults: build/ , /tmp/furrow-gnss-outage, an outage of 30 s from 80 s, the six
# rosario_like sequences at full length. --config-set (repeatable) overrides a key of the
# sequences' furrow.yaml in both runs. Prints one line per sequence, the mean and the worst ratio
# and recovery time.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
. "$here/bench/slam/common.sh"
build="$here/build"; work=/tmp/furrow-gnss-outage; gap=80:30; duration=""; sets=()
sequences="rosario_like_01 rosario_like_02 rosario_like_03 rosario_like_04 rosario_like_05 rosario_like_06"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --gap) gap=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --config-set) sets+=("$2"); shift 2 ;;
    --sequences) sequences=$2; shift 2 ;;
    -h|--help) sed -n 2,18p "$0"; exit 0 ;;
    *) echo "gnss_outage.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ $gap =~ ^[0-9]+:[0-9]+$ ]] || { echo "gnss_outage.sh: --gap wants AT:FOR in whole seconds, got '$gap'" >&2; exit 2; }
at=${gap%%:*}; for_s=${gap##*:}
sim="$build/runtime/sim/furrow-sim"; slam="$build/runtime/slam/furrow-slam"; ev="$build/runtime/eval/furrow-eval"
for b in "$sim" "$slam" "$ev"; do [[ -x $b ]] || { echo "gnss_outage.sh: $b not built" >&2; exit 2; }; done
mkdir -p "$work"
ate() { "$ev" ape --ref "$1" --est "$2" --json | python3 -c 'import json,sys; print("%.4f" % json.load(sys.stdin)["rmse"])'; }
printf "%-18s %10s %10s %7s %8s %8s %11s\n" sequence clean_ate_m gap_ate_m ratio fixes_cut peak_m recovery_s
ratios=(); recoveries=()
for seq in $sequences; do
  dir="$work/seq/$seq${duration:+_${duration}s}"
  make_sequence "$sim" "$here/configs/sim/$seq.yaml" "$dir" "$work/sim_$seq.log" "$duration"
  cfg="$work/$seq.yaml"; rig_config "$dir/furrow.yaml" "$cfg" "${sets[@]}"
  # The sequence's start: the first ground-truth stamp [s], to whole nanoseconds.
  t0_ns=$(awk '!/^#/ && NF { split($1, s, "."); printf "%s%s\n", s[1], substr(s[2] "000000000", 1, 9); exit }' "$dir/groundtruth.tum")
  awk -F, -v a="$((10#$t0_ns + at * 1000000000))" -v b="$((10#$t0_ns + (at + for_s) * 1000000000))" \
    '/^#/ || $1 < a || $1 >= b' "$dir/gnss.csv" > "$work/${seq}_gap_gnss.csv"
  cut=$(( $(awk '!/^#/' "$dir/gnss.csv" | wc -l) - $(awk '!/^#/' "$work/${seq}_gap_gnss.csv" | wc -l) ))
  for run in clean gap; do
    out="$work/runs/$seq/$run"; mkdir -p "$out"
    gnss="$dir/gnss.csv"; [[ $run == gap ]] && gnss="$work/${seq}_gap_gnss.csv"
    "$slam" --euroc "$dir" --gnss "$gnss" --config "$cfg" --out "$out" --mode tight --deterministic --no-eval \
      > "$out/stdout.txt" 2> "$out/stderr.txt" || { echo "gnss_outage.sh: furrow-slam failed on $seq ($run), see $out" >&2; exit 1; }
  done
  a=$(ate "$dir/groundtruth.tum" "$work/runs/$seq/clean/trajectory.tum")
  b=$(ate "$dir/groundtruth.tum" "$work/runs/$seq/gap/trajectory.tum")
  r=$(python3 -c "print('%.3f' % ($b / $a))"); ratios+=("$r")
  # No recovery figure (e.g. an outage with no pose before it): "-", and furrow-eval says why.
  peak=-; rec=-
  if js=$("$ev" recovery --ref "$dir/groundtruth.tum" --est "$work/runs/$seq/gap/trajectory.tum" \
          --outage "$at:$for_s" --json); then
    read -r peak rec < <(python3 -c 'import json,sys; o = json.loads(sys.argv[1])["outages"][0]
print("%.4f %s" % (o["peak_m"], "%.1f" % o["recovery_s"] if o["recovered"] else "none"))' "$js") || { peak=-; rec=-; }
  fi
  recoveries+=("$rec")
  printf "%-18s %10s %10s %7s %8s %8s %11s\n" "$seq" "$a" "$b" "$r" "$cut" "$peak" "$rec"
done
(( ${#ratios[@]} > 0 )) || { echo "gnss_outage.sh: no sequence given" >&2; exit 2; }
python3 - "$at" "$for_s" "${ratios[*]}" "${recoveries[*]}" <<'PY'
import sys
at, for_s = sys.argv[1], sys.argv[2]
r = [float(x) for x in sys.argv[3].split()]
rec = sys.argv[4].split()
if "none" in rec:
    worst = "none (%d run(s) not recovered)" % rec.count("none")
elif "-" in rec:
    worst = "n/a (%d run(s) without a figure)" % rec.count("-")
else:
    worst = "%.1f s" % max(map(float, rec))
print("outage of %s s from %s s: mean ratio %.3f, worst %.3f; worst recovery %s" % (for_s, at, sum(r) / len(r), max(r), worst))
PY
