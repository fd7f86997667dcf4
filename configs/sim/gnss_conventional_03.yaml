# Conventional receiver: dropouts of 5-20 s and fix-quality changes.
# furrow-sim --scenario configs/sim/gnss_conventional_03.yaml --out DIR
name: gnss_conventional_03
duration_s: 300
seed: 23
field:
  row_length_m: 100
gnss:
  sigma_m: 0.5
  dropout_every_s: 70
  dropout_length_s: 15
  degraded_every_s: 110
  degraded_length_s: 30
  degraded_sigma_scale: 3.0
