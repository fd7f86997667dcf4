# Smoke sequence (about 20 s) for tests and quick checks: a short row, one U-turn, one stop.
name: smoke
duration_s: 20
seed: 7
field:
  row_length_m: 6
  rows_margin: 20
motion:
  speed_mps: 0.6
  speed_variation_mps: 0.1
  speed_change_every_m: 3
  accel_time_s: 1.5
  turn_speed_mps: 0.35
  standstill_every_m: 0
  start_standstill_s: 1.0
output:
  bag_compression: lz4
