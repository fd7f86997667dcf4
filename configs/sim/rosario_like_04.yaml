# Long 150 m rows at 0.9 m/s, young plants (more soil visible).
# furrow-sim --scenario configs/sim/rosario_like_04.yaml --out DIR
name: rosario_like_04
duration_s: 300
seed: 14
field:
  row_length_m: 150
  plant_height_min_m: 0.2
  plant_height_max_m: 0.35
  leaves_per_plant: 12
  canopy_width_m: 0.24
light:
  sun_azimuth_deg: 150
  sun_elevation_deg: 55
motion:
  speed_mps: 0.9
  speed_variation_mps: 0.1
  speed_change_every_m: 40
  turn_speed_mps: 0.35
gnss:
  field_heading_deg: -20
  origin_lat_deg: -33.012
  origin_lon_deg: -60.931
