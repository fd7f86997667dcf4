#pragma once
/// @file
/// The scenario of a generated arable-field sequence: every parameter of the field, the
/// robot's motion, the sensors and the outputs, with its unit and default. A scenario is read
/// from a YAML file (nested maps, e.g. `gnss: {sigma_m: 0.5}`), and single keys can be
/// overridden with dotted names (`gnss.sigma_m=1.0`). Unknown or ill-typed keys are errors
/// naming the key (and the YAML line).

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <variant>
#include <vector>

namespace furrow::sim {

/// Field geometry and appearance.
struct FieldParams {
  double row_spacing_m = 0.52;      ///< distance between soybean rows
  double row_length_m = 100.0;      ///< length of the rows (the robot drives along them)
  int rows_margin = 40;             ///< extra rows planted on each side of the driven area
  double plant_spacing_m = 0.10;    ///< distance between plant clusters along a row
  double plant_height_min_m = 0.2;  ///< smallest plant height
  double plant_height_max_m = 0.6;  ///< tallest plant height
  double canopy_width_m = 0.16;     ///< typical width of a plant's leaf cluster
  int leaves_per_plant = 16;        ///< leaves of a full-size plant (scaled with height)
  double leaf_length_m = 0.09;      ///< typical leaf length
  double gap_probability = 0.03;    ///< probability that a plant is missing
  double weed_density_per_m2 = 0.4; ///< weeds between the rows
  double stone_density_per_m2 = 3.0;///< stones on the soil
  double residue_density_per_m2 = 8.0;  ///< straw residue pieces on the soil
  double clod_density_per_m2 = 40.0;    ///< soil clods
  double soil_albedo = 0.22;        ///< mean soil reflectance (grey)
  double leaf_albedo = 0.34;        ///< mean leaf reflectance (grey)
  int tyre_track_every_rows = 6;    ///< tyre tracks of the seeder every N furrows (0: none)
  double headland_m = 8.0;          ///< unplanted strip at both row ends
  std::string edge = "trees";       ///< field edge beyond the headland: trees, fence or none
  double edge_margin_m = 4.0;       ///< distance from the headland / last row to the edge
  double tree_spacing_m = 9.0;      ///< distance between trees along the edge
  double tree_height_m = 9.0;       ///< typical tree height
};

/// Lighting.
struct LightParams {
  double sun_azimuth_deg = 135.0;    ///< sun azimuth, clockwise from north
  double sun_elevation_deg = 45.0;   ///< sun elevation above the horizon
  double sun_intensity = 1.0;        ///< direct sun relative to the sky's diffuse light
  double ambient = 0.45;             ///< diffuse sky light
  double cloud_cover = 0.2;          ///< fraction of the sky covered by clouds (0..1)
  double cloud_speed_mps = 3.0;      ///< cloud drift (changes the sun's visibility in time)
  double exposure = 1.0;             ///< camera exposure gain
  double exposure_variation = 0.0;   ///< relative amplitude of slow auto-exposure changes
};

/// The rectified stereo camera (defaults: the Rosario dataset's ZED).
struct CameraParams {
  int width = 672;                   ///< image width [px]
  int height = 376;                  ///< image height [px]
  double fx = 347.656;               ///< focal length [px]
  double fy = 347.656;               ///< focal length [px]
  double cx = 339.376;               ///< principal point [px]
  double cy = 198.590;               ///< principal point [px]
  double baseline_m = 0.1187;        ///< stereo baseline
  double rate_hz = 15.0;             ///< frame rate
  double height_m = 1.0;             ///< left camera height above the ground (level robot)
  double pitch_deg = 20.0;           ///< downward pitch of the optical axis
  double forward_m = 0.25;           ///< camera position ahead of the IMU
  double noise_sigma = 2.0;          ///< sensor noise [grey levels]
  double vignetting = 0.25;          ///< relative darkening at the image corners
  bool motion_blur = false;          ///< render motion blur over the exposure time
  double exposure_time_s = 0.008;    ///< exposure time (for motion blur)
  int blur_samples = 3;              ///< poses averaged for motion blur
  double max_plant_distance_m = 40.0;///< plants beyond are rendered as ground texture
};

/// The robot's motion.
struct MotionParams {
  double speed_mps = 0.6;            ///< cruise speed in the rows
  double speed_variation_mps = 0.15; ///< amplitude of speed changes within a row
  double speed_change_every_m = 25.0;///< distance between speed changes
  double turn_speed_mps = 0.3;       ///< speed in the headland U-turns
  int turn_row_skip = 4;             ///< the next pass is this many rows over
  double standstill_every_m = 60.0;  ///< distance between standstills (0: none)
  double standstill_s = 3.0;         ///< duration of a standstill
  double start_standstill_s = 2.0;   ///< standstill at the start
  double accel_time_s = 3.0;         ///< duration of a speed change
  double imu_height_m = 0.5;         ///< IMU (body) height above the ground
  double roll_amplitude_deg = 0.6;   ///< ground-roughness roll
  double pitch_amplitude_deg = 0.5;  ///< ground-roughness pitch
  double heave_amplitude_m = 0.008;  ///< ground-roughness heave
  double roughness_wavelength_m = 0.3;  ///< main wavelength of the ground roughness
  double start_row_offset = 0.5;     ///< lateral start in furrow units (0.5: between rows)
  int first_pass_row = 0;            ///< index of the first driven furrow
};

/// The IMU (defaults near the Rosario IMU's Allan deviation).
struct ImuParams {
  double rate_hz = 142.0;            ///< sampling rate
  double gyro_noise = 2.9e-4;        ///< gyro white noise [rad/s/√Hz]
  double accel_noise = 6.4e-4;       ///< accel white noise [m/s²/√Hz]
  double gyro_walk = 7.5e-5;         ///< gyro bias random walk [rad/s²/√Hz]
  double accel_walk = 2.6e-4;        ///< accel bias random walk [m/s³/√Hz]
  double gyro_bias_init = 2e-3;      ///< σ of the initial gyro bias [rad/s]
  double accel_bias_init = 2e-2;     ///< σ of the initial accel bias [m/s²]
  double vibration_accel_mps2 = 0.05;///< engine/chassis vibration amplitude (accel)
  double vibration_gyro_radps = 0.003;  ///< vibration amplitude (gyro)
  double vibration_freq_hz = 23.0;   ///< main vibration frequency
  double gyro_full_scale_dps = 250.0;   ///< gyro saturation
  double accel_full_scale_g = 4.0;   ///< accel saturation [g]
  double jitter_ns = 0.0;            ///< σ of the time-stamp jitter [ns]
  double gap_every_s = 0.0;          ///< period of data gaps (0: none)
  double gap_length_s = 0.0;         ///< length of a gap
  bool noise = true;                 ///< false: exact (noise, biases, vibration off)
};

/// GNSS.
struct GnssParams {
  double rate_hz = 5.0;              ///< fix rate
  std::vector<double> lever_arm_m = {0.22183, 0.01088, -0.17570};  ///< t_BA, antenna in body
  double origin_lat_deg = -33.0350;  ///< local ENU origin latitude
  double origin_lon_deg = -60.8860;  ///< local ENU origin longitude
  double origin_h_m = 25.0;          ///< local ENU origin ellipsoidal height
  double geoid_separation_m = 15.0;  ///< geoid above the ellipsoid (for the NMEA MSL height)
  double field_heading_deg = 30.0;   ///< azimuth of the rows, clockwise from north
  double sigma_m = 0.5;              ///< white error σ per axis of the conventional receiver
  double sigma_up_scale = 1.0;       ///< white-error σ of the height relative to sigma_m
  double bias_sigma_h_m = 0.0;       ///< slowly varying bias, horizontal σ
  double bias_sigma_v_m = 0.0;       ///< slowly varying bias, vertical σ
  double bias_tau_s = 120.0;         ///< correlation time of the bias (Gauss-Markov)
  double outlier_probability = 0.0;  ///< probability of a multipath outlier per fix
  double outlier_sigma_m = 5.0;      ///< size of the outliers
  double dropout_every_s = 0.0;      ///< period of dropouts (0: none)
  double dropout_length_s = 10.0;    ///< length of a dropout
  double degraded_every_s = 0.0;     ///< period of degraded-quality (single-point) phases
  double degraded_length_s = 20.0;   ///< length of a degraded phase
  double degraded_sigma_scale = 3.0; ///< error σ multiplier during a degraded phase
  double reported_sigma_scale = 1.0; ///< reported σ / true σ (below 1: understated)
  double rtk_sigma_m = 0.02;         ///< RTK ground-truth track σ per axis
  int satellites = 10;               ///< typical number of satellites
};

/// Clock offsets (added to each sensor's time stamps; the truth is on the IMU time base).
struct ClockParams {
  std::int64_t start_ns = 1600000000000000000;  ///< first time stamp (Unix time) [ns]
  std::int64_t cam_offset_ns = 0;    ///< camera stamp - true time [ns]
  std::int64_t gnss_offset_ns = 0;   ///< GNSS stamp - true time [ns]
};

/// What is written.
struct OutputParams {
  bool images = true;                ///< write the PNG images
  bool bag = true;                   ///< write sequence.bag
  std::string bag_compression = "lz4";  ///< none, lz4 or bz2
  bool previews = true;              ///< write preview.png and trajectory.png
  int png_compression = 1;           ///< PNG compression level (0-9)
  int threads = 2;                   ///< render threads (left/right in parallel)
};

struct Scenario {
  std::string name = "default";      ///< scenario name
  double duration_s = 120.0;         ///< sequence duration
  std::uint64_t seed = 1;            ///< random seed
  FieldParams field;
  LightParams light;
  CameraParams camera;
  MotionParams motion;
  ImuParams imu;
  GnssParams gnss;
  ClockParams clock;
  OutputParams output;

  /// Throws InvalidInput naming the key when a value is out of its range.
  void validate() const;
};

/// One scenario key: its dotted name, unit, help and a typed reference into a Scenario.
struct ScenarioKey {
  std::string name;
  std::string unit;
  std::string help;
  std::variant<double*, int*, bool*, std::string*, std::int64_t*, std::uint64_t*,
               std::vector<double>*>
      target;
};

/// Every key of `s`, with references into it.
std::vector<ScenarioKey> scenarioKeys(Scenario& s);

/// Loads a scenario YAML file over the defaults. Throws InvalidInput naming the key and line.
Scenario loadScenario(const std::string& path);

/// Applies `key=value` (value parsed as YAML). Throws InvalidInput naming the key.
void applyOverride(Scenario& s, const std::string& assignment);

/// Help text: every key with unit and default.
std::string scenarioHelp();

/// The scenario as YAML (all keys), e.g. to store next to the sequence.
std::string scenarioToYaml(const Scenario& s);

}  // namespace furrow::sim
