# Conventional receiver with every fault at once.
# furrow-sim --scenario configs/sim/gnss_conventional_04.yaml --out DIR
name: gnss_conventional_04
duration_s: 300
seed: 24
field:
  row_length_m: 100
light:
  cloud_cover: 0.4
gnss:
  sigma_m: 0.5
  bias_sigma_h_m: 0.8
  bias_sigma_v_m: 1.6
  bias_tau_s: 120
  outlier_probability: 0.02
  outlier_sigma_m: 5.0
  dropout_every_s: 90
  dropout_length_s: 10
  degraded_every_s: 130
  degraded_length_s: 25
  reported_sigma_scale: 0.6
