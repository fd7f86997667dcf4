#!/usr/bin/env bash
# Issue 8's fault-injection run: a generated field sequence played in real time through the real
# driver stack (furrow-run --hil), once without faults and once with
#   - the GNSS receiver's pty closed for 30 s, then a new one behind the same device link,
#   - 20 consecutive failed I2C transactions of the MPU-9250,
#   - 2 s without camera frames,
# each mid-run. Prints, for both runs: the SLAM trajectory's ATE (trajectory.tum), the published
# pose's ATE (nav.tum, the navigator at each NMEA epoch), both against the IMU-rate ground truth
# with SE(3) alignment, and the recovery counters; then the ratio faults / fault-free.
# A benchmark, not a test (real time: about 2 × the sequence length). runtime.live_faults is
# the short version in ctest.
#
#   bench/live/hil_faults.sh [--build DIR] [--work DIR] [--scenario configs/sim/NAME.yaml]
#                            [--duration S] [--gnss AT:FOR] [--i2c AT:N] [--camera AT:FOR]
#
# Defaults: build/, /tmp/furrow-hil-faults, rosario_like_01 cut to 120 s, GNSS 40:30, I2C 30:20,
# camera 80:2 (seconds after the sequence start).
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
build="$here/build"; work=/tmp/furrow-hil-faults; scenario="$here/configs/sim/rosario_like_01.yaml"
duration=120; gnss=40:30; i2c=30:20; camera=80:2
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --scenario) scenario=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --gnss) gnss=$2; shift 2 ;;
    --i2c) i2c=$2; shift 2 ;;
    --camera) camera=$2; shift 2 ;;
    -h|--help) sed -n 2,17p "$0"; exit 0 ;;
    *) echo "hil_faults.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
sim="$build/runtime/sim/furrow-sim"; run="$build/runtime/live/furrow-run"; ev="$build/runtime/eval/furrow-eval"
for b in "$sim" "$run" "$ev"; do [[ -x $b ]] || { echo "hil_faults.sh: $b not built" >&2; exit 2; }; done
mkdir -p "$work"
seq="$work/seq"
if [[ ! -f $seq/.complete ]]; then
  rm -rf "$seq"
  "$sim" --scenario "$scenario" --duration "$duration" --out "$seq" > "$work/sim.log"
  touch "$seq/.complete"
fi
gt="$seq/mav0/state_groundtruth_estimate0/data.csv"
ate() { "$ev" ape --ref "$gt" --est "$1" --max-dt 0.004 --json | python3 -c 'import json,sys; print("%.4f" % json.load(sys.stdin)["rmse"])'; }
summary() { tail -n 1 "$1/health.jsonl"; }
for name in clean faults; do
  out="$work/$name"; rm -rf "$out"
  args=(--config "$here/configs/robot/rosario_like.yaml" --hil "$seq" --out "$out")
  [[ $name == faults ]] && args+=(--hil-fault "gnss:$gnss" --hil-fault "i2c:$i2c" --hil-fault "camera:$camera")
  /usr/bin/time -f "%e s wall, %U s user, %M kB max RSS" "$run" "${args[@]}" > "$out.log" 2> "$out.time" || {
    echo "hil_faults.sh: furrow-run failed ($name), see $out.log" >&2; exit 1; }
done
printf "%-8s %10s %10s  %s\n" run traj_ate_m nav_ate_m "recovery (from the summary line)"
for name in clean faults; do
  out="$work/$name"
  rec=$(summary "$out" | python3 -c 'import json,sys; d=json.load(sys.stdin); print("gnss opens %d disconnects %d epochs %d | imu bus_errors %d samples %d | camera dropped %d, frames %d | nav fixes applied %d | nmea epochs %d (geo %d)" % (d["gnss_serial"]["opens"], d["gnss_serial"]["disconnects"], d["gnss_epochs"], d["imu_driver"]["bus_errors"], d["imu_samples"], d["hil_camera_frames_dropped"], d["stereo_frames"], d["nav"]["fixes_applied"], d["nmea_epochs"], d["geo_poses"]))')
  printf "%-8s %10s %10s  %s\n" "$name" "$(ate "$out/trajectory.tum")" "$(ate "$out/nav.tum")" "$rec"
  echo "         $(cat "$out.time")"
  summary "$out" | python3 -c 'import json,sys; d=json.load(sys.stdin); l=d["latency_ms"]; n=d["nav_lag_ms"]; q=d["queues"]["slam"]; print("         exposure -> pose: median %.1f ms, p99 %.1f ms | IMU sample -> published nav pose: median %.1f ms, p99 %.1f ms, max %.1f ms | SLAM queue: high water %d, refused %d" % (l["median"], l["p99"], n["median"], n["p99"], n["max"], q["high_water"], q["dropped"]))'
done
t0=$(ate "$work/clean/trajectory.tum"); t1=$(ate "$work/faults/trajectory.tum")
n0=$(ate "$work/clean/nav.tum"); n1=$(ate "$work/faults/nav.tum")
python3 -c "print('faults / fault-free: trajectory %.2f, published pose %.2f (the issue asks <= 1.25)' % ($t1/$t0, $n1/$n0))"
grep -h '"nav_mode"' "$work/faults/run.jsonl" | sed 's/^/  /'
