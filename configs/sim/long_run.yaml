# Soak and drift: 25 minutes over a 140 m field, standstills, speed changes.
# furrow-sim --scenario configs/sim/long_run.yaml --out DIR
name: long_run
duration_s: 1500
seed: 31
field:
  row_length_m: 140
light:
  cloud_cover: 0.3
  exposure_variation: 0.1
motion:
  speed_mps: 0.7
  standstill_every_m: 120
  standstill_s: 5
output:
  bag: false  # 22,500 stereo pairs: ~11 GB of raw images in a bag; use --set output.bag=true if needed
