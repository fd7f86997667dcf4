# Sunny morning, 60 m rows, steady 0.5 m/s, trees at the edge.
# furrow-sim --scenario configs/sim/rosario_like_01.yaml --out DIR
name: rosario_like_01
duration_s: 150
seed: 11
field:
  row_length_m: 60
  plant_height_min_m: 0.2
  plant_height_max_m: 0.45
  edge: "trees"
light:
  sun_azimuth_deg: 80
  sun_elevation_deg: 35
  cloud_cover: 0.1
motion:
  speed_mps: 0.5
  speed_variation_mps: 0.08
  roll_amplitude_deg: 0.4
  pitch_amplitude_deg: 0.35
