#include "furrow/slam/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <optional>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/slam/yaml_keys.hpp"

namespace furrow::slam {
namespace fs = std::filesystem;

namespace {

using Keys = YamlKeys;  // the shared reader (yaml_keys.hpp)

/// A 4x4 row-major rigid transform (plain list or OpenCV matrix); nullopt when absent.
std::optional<SE3d> transform(Keys& k, const std::string& key) {
  const auto v = k.numbers(key, 16);
  if (!v) return std::nullopt;
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = (*v)[std::size_t(4 * r + c)];
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0)
    k.failKey(key, "the rotation part is not a rotation");
  if (M.row(3).transpose() != Eigen::Vector4d(0, 0, 0, 1)) k.failKey(key, "the last row must be [0 0 0 1]");
  if (M.topRightCorner<3, 1>().norm() > 5.0) k.failKey(key, "translation over 5 m (check the units: metres)");
  return SE3d::fromMatrix(M);
}

/// ORB-SLAM3 keys that mean nothing here (accepted, unused).
bool orbSlam3Key(const std::string& key) {
  return key.rfind("Viewer.", 0) == 0 || key.rfind("System.", 0) == 0 || key == "File.version" ||
         key == "Camera.RGB" || key == "IMU.InsertKFsWhenLost" || key == "Camera.newWidth" ||
         key == "Camera.newHeight";
}

PinholeCamera readCamera(Keys& k, const std::string& prefix, const PinholeCamera* fallback, int width,
                         int height) {
  PinholeCamera c;
  auto opt = [&](double PinholeCamera::*field) -> std::optional<double> {
    return fallback ? std::optional<double>(fallback->*field) : std::nullopt;
  };
  c.fx = k.number(prefix + "fx", opt(&PinholeCamera::fx), 1.0, 1e5, "px");
  c.fy = k.number(prefix + "fy", opt(&PinholeCamera::fy), 1.0, 1e5, "px");
  c.cx = k.number(prefix + "cx", opt(&PinholeCamera::cx), 0.0, double(width), "px");
  c.cy = k.number(prefix + "cy", opt(&PinholeCamera::cy), 0.0, double(height), "px");
  // Distortion of the right camera defaults to 0, not to the left camera's.
  c.k1 = k.number(prefix + "k1", 0.0, -10, 10, "");
  c.k2 = k.number(prefix + "k2", 0.0, -10, 10, "");
  c.p1 = k.number(prefix + "p1", 0.0, -1, 1, "");
  c.p2 = k.number(prefix + "p2", 0.0, -1, 1, "");
  c.k3 = k.number(prefix + "k3", 0.0, -10, 10, "");
  return c;
}

}  // namespace

RigConfig loadRigConfig(const fs::path& file) {
  Keys k(file, loadYamlFile(file));
  RigConfig cfg;
  cfg.source = file;

  const std::string type = k.text("Camera.type", "PinHole");
  if (type != "PinHole") k.failKey("Camera.type", "only PinHole is supported, got '" + type + "'");
  cfg.width = k.integer("Camera.width", 0, 1, 20000);
  cfg.height = k.integer("Camera.height", 0, 1, 20000);
  if (cfg.width == 0 || cfg.height == 0) k.fail("missing required keys 'Camera.width' and 'Camera.height' [px]", 0);
  cfg.fps = k.number("Camera.fps", std::nullopt, 0.1, 1000, "Hz");
  cfg.left = readCamera(k, "Camera1.", nullptr, cfg.width, cfg.height);
  cfg.right = readCamera(k, "Camera2.", &cfg.left, cfg.width, cfg.height);
  if (k.has("Stereo.b")) {
    cfg.baseline_m = k.number("Stereo.b", std::nullopt, 0.005, 5.0, "m");
    k.number("Camera.bf", 0.0, 0.0, 1e6, "px*m");  // consumed; b wins when both are given
  } else if (k.has("Camera.bf")) {
    const double bf = k.number("Camera.bf", std::nullopt, 0.01, 1e6, "px*m");
    cfg.baseline_m = bf / cfg.left.fx;
    if (cfg.baseline_m < 0.005 || cfg.baseline_m > 5.0)
      k.failKey("Camera.bf", "gives a baseline of " + std::to_string(cfg.baseline_m) + " m (check the units)");
  } else {
    k.fail("missing required key 'Stereo.b' [m] (or 'Camera.bf' [px*m])", 0);
  }
  cfg.th_depth_baselines = k.number("Stereo.ThDepth", 40.0, 1.0, 1000.0, "baselines");
  cfg.T_c1_c2 = transform(k, "Stereo.T_c1_c2");
  const auto T_b_c1 = transform(k, "IMU.T_b_c1");
  if (!T_b_c1) k.fail("missing required key 'IMU.T_b_c1' (left camera to body, 4x4 row-major)", 0);
  cfg.T_B_C = *T_b_c1;

  cfg.imu_noise.gyro_noise_density = k.number("IMU.NoiseGyro", std::nullopt, 1e-7, 0.1, "rad/s/sqrt(Hz)");
  cfg.imu_noise.accel_noise_density = k.number("IMU.NoiseAcc", std::nullopt, 1e-6, 1.0, "m/s^2/sqrt(Hz)");
  cfg.imu_noise.gyro_random_walk = k.number("IMU.GyroWalk", std::nullopt, 1e-9, 0.1, "rad/s^2/sqrt(Hz)");
  cfg.imu_noise.accel_random_walk = k.number("IMU.AccWalk", std::nullopt, 1e-8, 1.0, "m/s^3/sqrt(Hz)");
  cfg.imu_rate_hz = k.number("IMU.Frequency", std::nullopt, 10.0, 10000.0, "Hz");
  cfg.gravity_mps2 = k.number("IMU.Gravity", 9.81, 9.7, 9.9, "m/s^2");

  cfg.orb.n_features = k.integer("ORBextractor.nFeatures", 1200, 50, 20000);
  cfg.orb.scale_factor = k.number("ORBextractor.scaleFactor", 1.2, 1.01, 2.0, "");
  cfg.orb.n_levels = k.integer("ORBextractor.nLevels", 8, 1, 16);
  cfg.orb.ini_th_fast = k.integer("ORBextractor.iniThFAST", 20, 1, 255);
  cfg.orb.min_th_fast = k.integer("ORBextractor.minThFAST", 7, 1, 255);
  if (cfg.orb.min_th_fast > cfg.orb.ini_th_fast)
    k.failKey("ORBextractor.minThFAST", "must not exceed ORBextractor.iniThFAST");

  if (const auto l = k.numbers("GNSS.lever_arm_m", 3)) {
    cfg.lever_arm_m = Vec3<double>((*l)[0], (*l)[1], (*l)[2]);
    if (cfg.lever_arm_m.norm() > 10.0) k.failKey("GNSS.lever_arm_m", "over 10 m (check the units: metres)");
  }
  if (k.has("GNSS.origin_lat_deg") || k.has("GNSS.origin_lon_deg") || k.has("GNSS.origin_h_m")) {
    cfg.gnss_origin_lla = Vec3<double>(k.number("GNSS.origin_lat_deg", std::nullopt, -90, 90, "deg"),
                                       k.number("GNSS.origin_lon_deg", std::nullopt, -180, 180, "deg"),
                                       k.number("GNSS.origin_h_m", std::nullopt, -1000, 10000, "m"));
  }
  cfg.gnss_rate_hz = k.number("GNSS.rate_hz", 0.0, 0.0, 100.0, "Hz");
  cfg.gnss_sigma_m = k.number("GNSS.sigma_m", 0.0, 0.0, 100.0, "m");
  cfg.gnss_assoc_max_dt_s = k.number("GNSS.assoc_max_dt_s", 0.3, 0.001, 2.0, "s");
  {
    const std::string a = k.text("GNSS.alignment", "posyaw");
    if (a != "posyaw" && a != "se3") k.failKey("GNSS.alignment", "expected posyaw or se3, got '" + a + "'");
    cfg.gnss_align_se3 = a == "se3";
  }
  cfg.gnss_bias_state = k.integer("GNSS.bias_state", 0, 0, 1) == 1;
  // A receiver whose error drifts (what the bias state is for) tilts a fit over a short path:
  // its yaw error is about the bias's change over the fit divided by the path's length
  // (σ_Δb / (√12 · spread) for a straight path), which the fit's white-noise σ does not see.
  // Measured on gnss_conventional_04 (σ_h 0.8 m, τ 120 s): aligned at 8 m (38 s of fixes), the
  // geo-referenced track turned 1.7° from the RTK track (2.7 m across the row 94 m along it;
  // the formula's σ: 1.2°) and tight's ATE was 0.256 m; at 20 m, 0.175 m (the geo-referenced
  // track within 0.5 m of the RTK track horizontally).
  cfg.gnss_align_min_spread_m = k.number("GNSS.align_min_spread_m", cfg.gnss_bias_state ? 20.0 : 8.0, 0.0, 1000.0, "m");
  cfg.gnss_align_max_yaw_std_deg = k.number("GNSS.align_max_yaw_std_deg", 0.5, 0.01, 45.0, "deg");
  cfg.gnss_realign_growth = k.number("GNSS.realign_growth", 0.0, 0.0, 10.0, "");
  if (cfg.gnss_realign_growth > 0 && cfg.gnss_realign_growth < 1.05)
    k.failKey("GNSS.realign_growth", "expected 0 (held) or a growth factor of at least 1.05");
  // A refit moves A0's origin, which is the constant part of a bias state's estimate.
  if (cfg.gnss_bias_state && cfg.gnss_realign_growth > 0)
    k.failKey("GNSS.realign_growth", "cannot be combined with GNSS.bias_state: 1 (a refit moves the origin the bias state estimates against)");

  {
    const std::string a = k.text("GNSS.anchor_prior", "filter");
    if (a == "held") cfg.gnss_anchor_prior = GnssAnchorPrior::kHeld;
    else if (a == "fixed") cfg.gnss_anchor_prior = GnssAnchorPrior::kFixedSigma;
    else if (a == "filter") cfg.gnss_anchor_prior = GnssAnchorPrior::kFilter;
    else k.failKey("GNSS.anchor_prior", "expected held, fixed or filter, got '" + a + "'");
  }
  cfg.gnss_bias_sigma_h_m = k.number("GNSS.bias_sigma_h_m", cfg.gnss_bias_sigma_h_m, 0.0, 100.0, "m");
  cfg.gnss_bias_sigma_v_m = k.number("GNSS.bias_sigma_v_m", cfg.gnss_bias_sigma_v_m, 1e-3, 100.0, "m");
  cfg.gnss_bias_tau_s = k.number("GNSS.bias_tau_s", cfg.gnss_bias_tau_s, 1.0, 1e5, "s");
  // The bias lives in the anchor filter (it is told from the map's drift by its dynamics).
  if (cfg.gnss_bias_state && cfg.gnss_anchor_prior != GnssAnchorPrior::kFilter)
    k.failKey("GNSS.bias_state", "needs GNSS.anchor_prior: filter (the bias is estimated in the anchor filter)");
  cfg.gnss_adapt_covariance = k.integer("GNSS.adapt_covariance", cfg.gnss_adapt_covariance ? 1 : 0, 0, 1) == 1;
  // The fixes' innovations are scored with the anchor filter's uncertainty.
  if (cfg.gnss_adapt_covariance && cfg.gnss_anchor_prior != GnssAnchorPrior::kFilter)
    k.failKey("GNSS.adapt_covariance", "needs GNSS.anchor_prior: filter (the fixes' innovations are scored with the anchor filter's uncertainty)");
  cfg.gnss_drift_h_m = k.number("GNSS.drift_h_m_per_sqrt_s", cfg.gnss_drift_h_m, 1e-6, 10.0, "m/sqrt(s)");
  cfg.gnss_drift_v_m = k.number("GNSS.drift_v_m_per_sqrt_s", cfg.gnss_drift_v_m, 1e-6, 10.0, "m/sqrt(s)");
  cfg.gnss_drift_yaw_rad = k.number("GNSS.drift_yaw_rad_per_sqrt_s", cfg.gnss_drift_yaw_rad, 1e-8, 1.0, "rad/sqrt(s)");
  cfg.gnss_drift_tilt_rad = k.number("GNSS.drift_tilt_rad_per_sqrt_s", cfg.gnss_drift_tilt_rad, 1e-8, 1.0, "rad/sqrt(s)");
  cfg.gnss_drift_scale = k.number("GNSS.drift_scale_per_sqrt_s", cfg.gnss_drift_scale, 0.0, 0.1, "1/sqrt(s)");

  cfg.cam_time_offset_ns = static_cast<TimeNs>(k.number("Clock.cam_offset_ns", 0.0, -1e9, 1e9, "ns"));
  cfg.gnss_time_offset_ns = static_cast<TimeNs>(k.number("Clock.gnss_offset_ns", 0.0, -1e10, 1e10, "ns"));

  cfg.local_ba_window = k.integer("LocalBA.window", 10, 2, 25);
  cfg.local_ba_iterations = k.integer("LocalBA.iterations", 10, 1, 100);
  if (k.has("LocalBA.gyro_walk_scale"))
    cfg.gyro_walk_scale = k.number("LocalBA.gyro_walk_scale", std::nullopt, 1.0, 100.0, "");

  k.rejectUnknown(orbSlam3Key);
  return cfg;
}

}  // namespace furrow::slam
