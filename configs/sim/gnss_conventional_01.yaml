# Conventional receiver: slowly varying bias (larger in height), covariance understated.
# furrow-sim --scenario configs/sim/gnss_conventional_01.yaml --out DIR
name: gnss_conventional_01
duration_s: 240
seed: 21
field:
  row_length_m: 80
gnss:
  sigma_m: 0.4
  bias_sigma_h_m: 1.0
  bias_sigma_v_m: 2.0
  bias_tau_s: 90
  reported_sigma_scale: 0.5
