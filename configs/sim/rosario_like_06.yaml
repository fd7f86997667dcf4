# The hard one: rough ground, 1 m/s, clouds and exposure changes, weeds, motion blur.
# furrow-sim --scenario configs/sim/rosario_like_06.yaml --out DIR
name: rosario_like_06
duration_s: 270
seed: 16
field:
  row_length_m: 120
  plant_height_min_m: 0.25
  plant_height_max_m: 0.6
  weed_density_per_m2: 1.5
  gap_probability: 0.08
light:
  sun_azimuth_deg: 200
  sun_elevation_deg: 50
  cloud_cover: 0.55
  cloud_speed_mps: 8
  exposure_variation: 0.25
camera:
  motion_blur: true
  exposure_time_s: 0.012
  noise_sigma: 3.0
motion:
  speed_mps: 0.8
  speed_variation_mps: 0.2
  speed_change_every_m: 15
  standstill_every_m: 90
  roll_amplitude_deg: 1.6
  pitch_amplitude_deg: 1.4
  heave_amplitude_m: 0.02
  roughness_wavelength_m: 0.45
imu:
  vibration_accel_mps2: 0.25
  vibration_gyro_radps: 0.01
gnss:
  field_heading_deg: 140
