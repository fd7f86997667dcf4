# Afternoon, 80 m rows, taller plants, standstills, moderate roughness.
# furrow-sim --scenario configs/sim/rosario_like_03.yaml --out DIR
name: rosario_like_03
duration_s: 240
seed: 13
field:
  row_length_m: 80
  plant_height_min_m: 0.35
  plant_height_max_m: 0.6
  weed_density_per_m2: 0.8
light:
  sun_azimuth_deg: 280
  sun_elevation_deg: 40
  cloud_cover: 0.35
motion:
  speed_mps: 0.7
  standstill_every_m: 40
  standstill_s: 4
  roll_amplitude_deg: 0.8
  pitch_amplitude_deg: 0.7
  heave_amplitude_m: 0.012
gnss:
  field_heading_deg: 200
