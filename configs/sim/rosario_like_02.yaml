# Midday, 100 m rows, speed changes 0.4-0.8 m/s, a fence at the edge.
# furrow-sim --scenario configs/sim/rosario_like_02.yaml --out DIR
name: rosario_like_02
duration_s: 180
seed: 12
field:
  row_length_m: 100
  plant_height_min_m: 0.25
  plant_height_max_m: 0.55
  edge: "fence"
light:
  sun_azimuth_deg: 10
  sun_elevation_deg: 62
  cloud_cover: 0.25
motion:
  speed_mps: 0.6
  speed_variation_mps: 0.2
  speed_change_every_m: 20
gnss:
  field_heading_deg: 95
