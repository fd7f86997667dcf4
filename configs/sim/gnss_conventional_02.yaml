# Conventional receiver: multipath outliers near the tree line.
# furrow-sim --scenario configs/sim/gnss_conventional_02.yaml --out DIR
name: gnss_conventional_02
duration_s: 240
seed: 22
field:
  row_length_m: 80
  edge: "trees"
  tree_height_m: 14
gnss:
  sigma_m: 0.6
  outlier_probability: 0.04
  outlier_sigma_m: 6.0
  bias_sigma_h_m: 0.3
  bias_sigma_v_m: 0.6
