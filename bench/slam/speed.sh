#!/usr/bin/env bash
# Speed and memory of the SLAM on a generated sequence, from the run log (run.jsonl) of one
# furrow-slam run per mode: tracking time per stereo frame (median, 99th percentile, max) and
# its feature extraction, the local BA's time over full windows (median, 99th percentile, LM
# iterations, map points, GNSS residuals), the whole run's wall time against the sequence's
# length, frames dropped and peak RSS. Checks issue 6's goals (tracking median <= 15 ms and
# 99th percentile <= 40 ms, local BA median <= 40 ms, a deterministic run >= 2x faster than real
# time) and issue 7's cost of GNSS (tight's local BAs that had GNSS residuals within 10 % of
# vi's BAs of the same map and keyframe index: the median of the paired ratios). Timings need
# the machine to itself: run nothing else meanwhile. A benchmark, not a test. Percentiles are
# nearest-rank.
#
#   bench/slam/speed.sh [--build DIR] [--work DIR] [--sequence NAME] [--modes "vi tight"]
#                       [--duration S] [--realtime] [--config-set "KEY: VALUE"]
#
# Defaults: build/ , /tmp/furrow-speed, rosario_like_01 at full length, modes vi and tight,
# deterministic (every frame processed, the mapper awaited); --realtime paces the input at the
# sensors' rate and drops frames when behind, as on a robot. --config-set (repeatable) overrides
# a key of the sequence's furrow.yaml in every run.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
. "$here/bench/slam/common.sh"
build="$here/build"; work=/tmp/furrow-speed; seq=rosario_like_01; modes="vi tight"; duration=""
pacing="--deterministic"; sets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --sequence) seq=$2; shift 2 ;;
    --modes) modes=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --realtime) pacing="--realtime"; shift ;;
    --config-set) sets+=("$2"); shift 2 ;;
    -h|--help) sed -n 2,19p "$0"; exit 0 ;;
    *) echo "speed.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ -n ${modes// /} ]] || { echo "speed.sh: no mode given" >&2; exit 2; }
for m in $modes; do
  [[ $m == vi || $m == loose || $m == tight ]] || { echo "speed.sh: unknown mode '$m' (vi, loose, tight)" >&2; exit 2; }
done
sim="$build/runtime/sim/furrow-sim"; slam="$build/runtime/slam/furrow-slam"
for b in "$sim" "$slam"; do [[ -x $b ]] || { echo "speed.sh: $b not built" >&2; exit 2; }; done
[[ -f $here/configs/sim/$seq.yaml ]] || { echo "speed.sh: no scenario configs/sim/$seq.yaml" >&2; exit 2; }
mkdir -p "$work"
dir="$work/seq/$seq${duration:+_${duration}s}"
make_sequence "$sim" "$here/configs/sim/$seq.yaml" "$dir" "$work/sim_$seq.log" "$duration"
cfg="$work/$seq.yaml"; rig_config "$dir/furrow.yaml" "$cfg" "${sets[@]}"
echo "machine: $(nproc) cores, $(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -n1), load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "sequence: $dir, $pacing${sets[*]:+, with ${sets[*]}}"
outs=()
for mode in $modes; do
  out="$work/runs/$seq/$mode"; rm -rf "$out"; mkdir -p "$out"
  # Wall time and peak RSS of the run (getrusage of the finished child).
  python3 - "$out" "$slam" --euroc "$dir" --config "$cfg" --out "$out" --mode "$mode" $pacing --no-eval <<'PY'
import resource, subprocess, sys, time
out = sys.argv[1]
t0 = time.monotonic()
with open(out + "/stdout.txt", "w") as o, open(out + "/stderr.txt", "w") as e:
    rc = subprocess.call(sys.argv[2:], stdout=o, stderr=e)
wall = time.monotonic() - t0
if rc != 0:
    sys.exit("speed.sh: furrow-slam failed (exit %d), see %s" % (rc, out))
open(out + "/usage.txt", "w").write("%.3f %d\n" % (wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
PY
  outs+=("$mode=$out")
done
python3 - "$dir/groundtruth.tum" "$pacing" "${outs[@]}" <<'PY'
import json, math, sys
def stamps(path):
    t = [float(l.split()[0]) for l in open(path) if l.strip() and not l.startswith("#")]
    return t[-1] - t[0]
def pct(v, q):  # nearest rank
    s = sorted(v)
    return s[max(0, math.ceil(q * len(s)) - 1)] if s else float("nan")
def med(v):
    s = sorted(v)
    n = len(s)
    return float("nan") if n == 0 else (s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2]))
length_s = stamps(sys.argv[1])
rows = {}
deterministic = sys.argv[2] == "--deterministic"
for arg in sys.argv[3:]:
    mode, out = arg.split("=", 1)
    track, extract, ba = [], [], []
    dropped = 0
    for line in open(out + "/run.jsonl"):
        j = json.loads(line)
        ev = j.get("event")
        if ev == "frame" and "track_ms" in j:
            track.append(j["track_ms"]); extract.append(j.get("extract_ms", float("nan")))
        elif ev == "local_ba":
            ba.append(j)
        elif ev == "player":
            dropped = j.get("frames_dropped", 0)
    full = max((b["window"] for b in ba), default=0)
    ba = [b for b in ba if b["window"] == full]
    wall, rss_kb = open(out + "/usage.txt").read().split()
    rows[mode] = dict(frames=len(track), track_med=med(track), track_p99=pct(track, 0.99), track_max=max(track, default=float("nan")),
                      extract_med=med(extract), ba_n=len(ba), window=full, ba_med=med([b["ba_ms"] for b in ba]),
                      ba_p99=pct([b["ba_ms"] for b in ba], 0.99), ba_iter=med([b["iterations"] for b in ba]),
                      ba_points=med([b["points"] for b in ba]), ba_gnss=med([b.get("gnss_residuals", 0) for b in ba]),
                      wall=float(wall), rt=length_s / float(wall), dropped=dropped, rss_mb=int(rss_kb) / 1024.0, bas=ba)
print("sequence length %.1f s; times in ms; local BA over full windows only" % length_s)
hdr = ("mode", "frames", "track_med", "track_p99", "track_max", "extract_med", "BAs", "window", "ba_med", "ba_p99",
       "ba_iter", "ba_points", "ba_gnss", "wall_s", "x_realtime", "dropped", "peak_rss_MB")
print("| " + " | ".join(hdr) + " |")
print("|" + "---|" * len(hdr))
for m, r in rows.items():
    print("| %s | %d | %.1f | %.1f | %.1f | %.1f | %d | %d | %.1f | %.1f | %g | %g | %g | %.1f | %.2f | %d | %.0f |" % (
        m, r["frames"], r["track_med"], r["track_p99"], r["track_max"], r["extract_med"], r["ba_n"], r["window"], r["ba_med"],
        r["ba_p99"], r["ba_iter"], r["ba_points"], r["ba_gnss"], r["wall"], r["rt"], r["dropped"], r["rss_mb"]))
def goal(name, value, op, bound):
    ok = value <= bound if op == "<=" else value >= bound
    print("  %-52s %6.2f  (goal %s %g)  %s" % (name, value, op, bound, "met" if ok else "NOT met"))
for m, r in rows.items():
    print("%s:" % m)
    goal("tracking median [ms]", r["track_med"], "<=", 15)
    goal("tracking 99th percentile [ms]", r["track_p99"], "<=", 40)
    goal("local BA median [ms]", r["ba_med"], "<=", 40)
    if deterministic:
        goal("x real time (deterministic)", r["rt"], ">=", 2)
if "vi" in rows and "tight" in rows:
    # Like for like: each tight BA that had GNSS residuals against vi's BA of the same map and
    # keyframe index (the same window until the runs part; the paired ratio's median is robust to
    # the stretches where a BA runs at half speed on this machine, seen in both modes).
    vi_at = {(b["map"], b["kf"]): b for b in rows["vi"]["bas"]}
    pairs = [(b, vi_at[(b["map"], b["kf"])]) for b in rows["tight"]["bas"]
             if b.get("gnss_residuals", 0) > 0 and (b["map"], b["kf"]) in vi_at]
    if pairs:
        print("GNSS cost: %d tight BAs with GNSS residuals (median %g of them) paired with vi's of the same keyframe index;"
              " LM iterations %.1f vs %.1f (mean)" % (len(pairs), med([t["gnss_residuals"] for t, _ in pairs]),
              sum(t["iterations"] for t, _ in pairs) / len(pairs), sum(v["iterations"] for _, v in pairs) / len(pairs)))
        per_it = med([(t["ba_ms"] / max(1, t["iterations"])) / (v["ba_ms"] / max(1, v["iterations"])) for t, v in pairs])
        print("  per LM iteration, tight / vi (median of the pairs)   %6.2f" % per_it)
        goal("tight with GNSS / vi local BA (median of the pairs)", med([t["ba_ms"] / v["ba_ms"] for t, v in pairs]), "<=", 1.10)
    else:
        print("GNSS cost: no tight BA had GNSS residuals (not aligned?)")
PY
