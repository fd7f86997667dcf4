# Slow 0.35 m/s survey, 50 m rows, low sun with long row shadows.
# furrow-sim --scenario configs/sim/rosario_like_05.yaml --out DIR
name: rosario_like_05
duration_s: 200
seed: 15
field:
  row_length_m: 50
  plant_height_min_m: 0.3
  plant_height_max_m: 0.5
light:
  sun_azimuth_deg: 260
  sun_elevation_deg: 18
  ambient: 0.35
motion:
  speed_mps: 0.35
  speed_variation_mps: 0.05
  turn_speed_mps: 0.25
  turn_row_skip: 3
  speed_change_every_m: 15
gnss:
  field_heading_deg: 60
