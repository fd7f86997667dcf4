#pragma once
/// @file
/// The sensor-rig configuration of the SLAM: one YAML file per rig in `configs/`.
///
/// Keys follow ORB-SLAM3's settings files where they mean the same thing, so a user can bring
/// an existing calibration; furrow's own keys are grouped under `GNSS.`, `LocalBA.`, `Tracking.`.
/// Every key is validated: an unknown key, a missing required key, a value of the wrong type,
/// or a value outside its physically plausible range (a sign of wrong units) is an
/// `furrow::InvalidInput` naming the file, the key and its line.
///
/// | key | unit | default | meaning |
/// |---|---|---|---|
/// | `Camera.type` | – | PinHole | only `PinHole` (rectified or radial-tangential) |
/// | `Camera1.fx/fy/cx/cy` | px | required | left camera intrinsics (rectified if no distortion) |
/// | `Camera1.k1/k2/p1/p2[/k3]` | – | 0 | left radial-tangential distortion |
/// | `Camera2.fx/.../p2` | px, – | = Camera1 | right camera (unrectified rigs) |
/// | `Camera.width/height` | px | required | image size |
/// | `Camera.fps` | Hz | required | frame rate |
/// | `Camera.RGB` | – | 0 | ignored (images are converted to grey) |
/// | `Stereo.b` | m | required unless `Camera.bf` | baseline |
/// | `Camera.bf` | px·m | – | fx·baseline (ORB-SLAM2 style), alternative to `Stereo.b` |
/// | `Stereo.ThDepth` | baselines | 40 | close/far point threshold (ORB-SLAM) |
/// | `Stereo.T_c1_c2` | m | – | right camera → left camera (unrectified rigs) |
/// | `IMU.T_b_c1` | m | required | left camera → body (IMU), 4x4 row-major |
/// | `IMU.NoiseGyro` | rad/s/√Hz | required | gyro white-noise density |
/// | `IMU.NoiseAcc` | m/s²/√Hz | required | accel white-noise density |
/// | `IMU.GyroWalk` | rad/s²/√Hz | required | gyro bias random walk |
/// | `IMU.AccWalk` | m/s³/√Hz | required | accel bias random walk |
/// | `IMU.Frequency` | Hz | required | IMU rate |
/// | `IMU.Gravity` | m/s² | 9.81 | gravity magnitude |
/// | `IMU.InsertKFsWhenLost` | – | 1 | ignored (ORB-SLAM3 compatibility) |
/// | `ORBextractor.nFeatures` | – | 1200 | features per image |
/// | `ORBextractor.scaleFactor` | – | 1.2 | pyramid scale |
/// | `ORBextractor.nLevels` | – | 8 | pyramid levels |
/// | `ORBextractor.iniThFAST` / `minThFAST` | – | 20 / 7 | FAST thresholds |
/// | `GNSS.lever_arm_m` | m | [0,0,0] | antenna position t_BA in the body frame |
/// | `GNSS.origin_lat_deg/lon_deg/h_m` | deg, m | – | geodetic origin (generated sequences) |
/// | `GNSS.rate_hz` | Hz | 0 | nominal fix rate (informative) |
/// | `GNSS.sigma_m` | m | 0 | nominal receiver σ per axis (informative) |
/// | `GNSS.assoc_max_dt_s` | s | 0.3 | fix ↔ keyframe association threshold (tight; the fix is carried to the keyframe time with its velocity) |
/// | `GNSS.alignment` | – | posyaw | `posyaw` (4-DoF, W is gravity-aligned) or `se3` (the paper) |
/// | `GNSS.align_min_spread_m` | m | 8; 20 with `GNSS.bias_state: 1` | horizontal spread (RMS distance to their centroid) of the fixes before aligning; a receiver whose error drifts needs a longer path (config.cpp) |
/// | `GNSS.align_max_yaw_std_deg` | deg | 0.5 | align only once yaw is known to this |
/// | `GNSS.realign_growth` | – | 0 | 0: R_A0W held after the first fit (the paper); g ≥ 1.05: refit R_A0W and the origin on all pairs whenever their number has grown by the factor g |
/// | `GNSS.bias_state` | – | 0 | 1: estimate the receiver's slowly varying bias (a first-order Gauss-Markov process in A0) in the anchor filter; the local BA takes the fixes less it. Needs `GNSS.anchor_prior: filter` |
/// | `GNSS.bias_sigma_h_m` / `bias_sigma_v_m` | m | 0.5 / 1.5 | bias state: stationary σ of the bias, horizontal / vertical (a conventional receiver's slow error) |
/// | `GNSS.bias_tau_s` | s | 120 | bias state: its correlation time (a bias that persists far longer is taken as the map's drift) |
/// | `GNSS.adapt_covariance` | – | 0 | 1: scale the receiver's covariance by how much it understates its error, estimated online from each fix's innovation when it first enters a local BA, before the BA fits it (NIS with the anchor filter's uncertainty; never below the reported; `furrow/gnss/covariance_scale.hpp`). Needs `GNSS.anchor_prior: filter` |
/// | `GNSS.anchor_prior` | – | filter | tight: how the keyframes anchoring a local BA are held once GNSS is aligned: `held` (fixed, the paper), `fixed` (a prior of fixed σ on each), `filter` (one correction of all of them under the mean and covariance of a filter of the fixes that left the window, `furrow/gnss/correction_filter.hpp`) |
/// | `GNSS.drift_h_m_per_sqrt_s` / `drift_v_m_per_sqrt_s` | m/√s | 0.01 / 0.003 | `filter`: horizontal / vertical random walk of the map's drift |
/// | `GNSS.drift_yaw_rad_per_sqrt_s` / `drift_tilt_rad_per_sqrt_s` | rad/√s | 1e-3 / 2e-5 | `filter`: yaw / roll-pitch random walk of the map's drift |
/// | `GNSS.drift_scale_per_sqrt_s` | 1/√s | 3e-4 | `filter`: random walk of the map's odometry scale error (initial σ 1 %); 0: no scale in the correction |
/// | `Clock.cam_offset_ns` | ns | 0 | camera stamp minus IMU-clock time (subtracted) |
/// | `Clock.gnss_offset_ns` | ns | 0 | GNSS stamp minus IMU-clock time, e.g. latency (subtracted) |
/// | `LocalBA.window` | keyframes | 10 | keyframes optimised in the local inertial BA |
/// | `LocalBA.iterations` | – | 10 | LM iterations of the local BA |
/// | `LocalBA.gyro_walk_scale` | – | 10; 5 in a map once tight GNSS has aligned it | the gyro bias random walk the estimator assumes, as a multiple of `IMU.GyroWalk` (the sensor's); given, it holds in every map and mode; see RigConfig::gyro_walk_scale |
/// | `Viewer.*`, `File.version`, `System.*` | – | – | accepted and ignored (ORB-SLAM3 files) |

#include <filesystem>
#include <optional>
#include <string>

#include "furrow/imu/imu_sample.hpp"
#include "furrow/lie/se3.hpp"

namespace furrow::slam {

/// Pinhole intrinsics with optional radial-tangential distortion.
struct PinholeCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;   ///< [px]
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;  ///< radial-tangential coefficients
  bool hasDistortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }
};

struct OrbParams {
  int n_features = 1200;
  double scale_factor = 1.2;
  int n_levels = 8;
  int ini_th_fast = 20;
  int min_th_fast = 7;
};

/// Anchors of a tight local BA (the keyframe before the window and the older ones observing its
/// points) once GNSS is aligned.
enum class GnssAnchorPrior {
  kHeld,        ///< `held`: fixed, as in ORB-SLAM3 and the paper (GNSS moves only the window)
  kFixedSigma,  ///< `fixed`: a prior of fixed σ at each anchor's estimate
  kFilter,      ///< `filter`: one rigid correction of all anchors, under the prior of a filter of the fixes that left the window
};

struct RigConfig {
  std::filesystem::path source;          ///< the file this was read from
  // Cameras
  PinholeCamera left, right;
  int width = 0, height = 0;             ///< [px]
  double fps = 0;                        ///< [Hz]
  double baseline_m = 0;                 ///< [m]
  double th_depth_baselines = 40;        ///< close/far threshold [baselines]
  std::optional<SE3d> T_c1_c2;           ///< right → left camera, unrectified rigs [m]
  SE3d T_B_C;                            ///< left camera → body (IMU) [m]
  bool rectified() const { return !left.hasDistortion() && !right.hasDistortion() && !T_c1_c2; }
  // IMU
  imu::ImuNoise<double> imu_noise;
  double imu_rate_hz = 0;                ///< [Hz]
  double gravity_mps2 = 9.81;            ///< [m/s²]
  // Features
  OrbParams orb;
  // GNSS
  Vec3<double> lever_arm_m = Vec3<double>::Zero();  ///< t_BA [m]
  std::optional<Vec3<double>> gnss_origin_lla;      ///< lat [deg], lon [deg], h [m]
  double gnss_rate_hz = 0;
  double gnss_sigma_m = 0;
  double gnss_assoc_max_dt_s = 0.3;        ///< [s]
  bool gnss_align_se3 = false;             ///< SE(3) alignment (the paper) instead of 4-DoF
  double gnss_align_min_spread_m = 8.0;    ///< [m] (20 by default with the bias state: loadRigConfig)
  double gnss_align_max_yaw_std_deg = 0.5; ///< [deg]
  double gnss_realign_growth = 0.0;        ///< 0: held; else refit when the pairs grew by this factor
  bool gnss_bias_state = false;            ///< receiver bias in the anchor filter (`GNSS.bias_state`)
  double gnss_bias_sigma_h_m = 0.5;        ///< its stationary σ, horizontal [m]
  double gnss_bias_sigma_v_m = 1.5;        ///< its stationary σ, vertical [m]
  double gnss_bias_tau_s = 120.0;          ///< its correlation time [s]
  bool gnss_adapt_covariance = false;      ///< scale the receiver's covariance from the innovations (`GNSS.adapt_covariance`)
  /// How the keyframes anchoring a tight local BA are held once GNSS is aligned
  /// (`GNSS.anchor_prior`, runtime/slam/src/gnss_fusion.hpp).
  GnssAnchorPrior gnss_anchor_prior = GnssAnchorPrior::kFilter;
  /// Drift rates of the stereo-inertial map the anchor filter assumes (`GNSS.drift_*`):
  /// horizontal, vertical [m/√s], yaw, tilt [rad/√s].
  double gnss_drift_h_m = 0.01, gnss_drift_v_m = 0.003, gnss_drift_yaw_rad = 1e-3, gnss_drift_tilt_rad = 2e-5;
  double gnss_drift_scale = 3e-4;  ///< odometry scale random walk [1/√s]; 0: no scale state
  // Time offsets of the sensors against the IMU clock (stamp - true time) [ns]
  TimeNs cam_time_offset_ns = 0;
  TimeNs gnss_time_offset_ns = 0;
  // Local mapping
  int local_ba_window = 10;
  int local_ba_iterations = 10;
  /// The gyro bias random walk the local BA and tracking assume is `imu_noise.gyro_random_walk`
  /// times this (`LocalBA.gyro_walk_scale`, in every map and mode when given). Unset, it is
  /// kGyroWalkScaleVi, and kGyroWalkScaleGeo in a map that tight mode's GNSS alignment has
  /// geo-referenced. Each local BA sees a few seconds in which a field's straight rows observe
  /// the gyro's z bias weakly, and ties the window's biases to the fixed anchor's under the
  /// random walk: with the sensor's own walk the estimate lags the true bias by about 1 mrad/s
  /// (measured on gnss_conventional_01: a yaw ramp of 1 mrad/s, issue 7 note, session 10); ×10
  /// lets each window move it. Once the fixes observe the map's position and, through its path,
  /// its yaw, half that freedom is enough: ×5 there, which lowers the tight ATE on 6 of the 10
  /// generated sequences of issue 7's tables and leaves one equal (rosario_like_02 0.064 →
  /// 0.057 m; the largest relative increase, rosario_like_05, 0.0365 → 0.0377 m; issue 8 note,
  /// session 14), while vi mode, and tight mode before the alignment or without fixes, stays
  /// the stereo-inertial run.
  std::optional<double> gyro_walk_scale;
  static constexpr double kGyroWalkScaleVi = 10.0;
  static constexpr double kGyroWalkScaleGeo = 5.0;
};

/// Reads and validates a rig YAML file (see the key table above).
RigConfig loadRigConfig(const std::filesystem::path& file);

}  // namespace furrow::slam
