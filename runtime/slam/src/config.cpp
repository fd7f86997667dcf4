#include "furrow/slam/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::slam {
namespace fs = std::filesystem;

namespace {

/// The flat key → node map of a rig file, with the line of each key, and the keys used.
class Keys {
 public:
  Keys(const fs::path& file, const YAML::Node& root) : file_(file) {
    if (!root.IsMap()) fail("the file must be a YAML mapping of keys", 0);
    for (auto it = root.begin(); it != root.end(); ++it) {
      const std::string key = it->first.as<std::string>();
      const int line = it->first.Mark().line + 1;
      if (nodes_.count(key)) fail("key '" + key + "' appears twice", line);
      nodes_[key] = it->second;
      lines_[key] = line;
    }
  }

  [[noreturn]] void fail(const std::string& what, int line) const {
    std::ostringstream os;
    os << file_.string();
    if (line > 0) os << ":" << line;
    os << ": " << what;
    throw InvalidInput(os.str());
  }
  [[noreturn]] void failKey(const std::string& key, const std::string& what) const {
    fail("key '" + key + "': " + what, lines_.count(key) ? lines_.at(key) : 0);
  }

  bool has(const std::string& key) const { return nodes_.count(key) != 0; }

  double number(const std::string& key, std::optional<double> def, double lo, double hi, const char* unit) {
    used_.insert(key);
    if (!has(key)) {
      if (!def) fail("missing required key '" + key + "' [" + unit + "]", 0);
      return *def;
    }
    double v;
    try {
      v = nodes_.at(key).as<double>();
    } catch (const YAML::Exception&) {
      failKey(key, "a number is expected");
    }
    if (!std::isfinite(v)) failKey(key, "must be finite");
    if (v < lo || v > hi) {
      std::ostringstream os;
      os << "value " << v << " is outside the plausible range [" << lo << ", " << hi << "] " << unit
         << " (check the units)";
      failKey(key, os.str());
    }
    return v;
  }
  int integer(const std::string& key, int def, int lo, int hi) {
    used_.insert(key);
    if (!has(key)) return def;
    int v;
    try {
      v = nodes_.at(key).as<int>();
    } catch (const YAML::Exception&) {
      failKey(key, "an integer is expected");
    }
    if (v < lo || v > hi)
      failKey(key, "value " + std::to_string(v) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return v;
  }
  std::string text(const std::string& key, const std::string& def) {
    used_.insert(key);
    if (!has(key)) return def;
    try {
      return nodes_.at(key).as<std::string>();
    } catch (const YAML::Exception&) {
      failKey(key, "a string is expected");
    }
  }
  /// A list of n numbers, either a plain sequence or an OpenCV matrix {rows, cols, data}.
  std::optional<std::vector<double>> numbers(const std::string& key, std::size_t n) {
    used_.insert(key);
    if (!has(key)) return std::nullopt;
    const YAML::Node node = nodes_.at(key);
    YAML::Node data = node;
    if (node.IsMap()) {
      if (!node["data"]) failKey(key, "matrix without 'data'");
      data = node["data"];
    }
    std::vector<double> v;
    try {
      v = data.as<std::vector<double>>();
    } catch (const YAML::Exception&) {
      failKey(key, "a list of numbers is expected");
    }
    if (v.size() != n) failKey(key, std::to_string(n) + " numbers expected, got " + std::to_string(v.size()));
    for (double x : v)
      if (!std::isfinite(x)) failKey(key, "must be finite");
    return v;
  }
  std::optional<SE3d> transform(const std::string& key) {
    const auto v = numbers(key, 16);
    if (!v) return std::nullopt;
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = (*v)[std::size_t(4 * r + c)];
    const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0)
      failKey(key, "the rotation part is not a rotation");
    if (M.row(3).transpose() != Eigen::Vector4d(0, 0, 0, 1)) failKey(key, "the last row must be [0 0 0 1]");
    if (M.topRightCorner<3, 1>().norm() > 5.0) failKey(key, "translation over 5 m (check the units: metres)");
    return SE3d::fromMatrix(M);
  }
  void rejectUnknown() const {
    for (const auto& [key, node] : nodes_) {
      if (used_.count(key)) continue;
      if (key.rfind("Viewer.", 0) == 0 || key.rfind("System.", 0) == 0 || key == "File.version" ||
          key == "Camera.RGB" || key == "IMU.InsertKFsWhenLost" || key == "Camera.newWidth" ||
          key == "Camera.newHeight")
        continue;  // ORB-SLAM3 keys that mean nothing here
      failKey(key, "unknown key");
    }
  }

 private:
  fs::path file_;
  std::map<std::string, YAML::Node> nodes_;
  std::map<std::string, int> lines_;
  std::set<std::string> used_;
};

YAML::Node loadYamlFile(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InvalidInput(file.string() + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  if (text.rfind("%YAML:", 0) == 0) text.replace(0, text.find('\n'), "");  // OpenCV's header
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InvalidInput(file.string() + ":" + std::to_string(e.mark.line + 1) + ": YAML: " + e.msg);
  }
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
  cfg.T_c1_c2 = k.transform("Stereo.T_c1_c2");
  const auto T_b_c1 = k.transform("IMU.T_b_c1");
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
  cfg.gnss_align_min_spread_m = k.number("GNSS.align_min_spread_m", 8.0, 0.0, 1000.0, "m");
  cfg.gnss_align_max_yaw_std_deg = k.number("GNSS.align_max_yaw_std_deg", 0.5, 0.01, 45.0, "deg");
  cfg.gnss_realign_growth = k.number("GNSS.realign_growth", 0.0, 0.0, 10.0, "");
  if (cfg.gnss_realign_growth > 0 && cfg.gnss_realign_growth < 1.05)
    k.failKey("GNSS.realign_growth", "expected 0 (held) or a growth factor of at least 1.05");
  cfg.gnss_bias_state = k.integer("GNSS.bias_state", 0, 0, 1) == 1;
  // A refit moves A0's origin, which is the constant part of a bias state's estimate.
  if (cfg.gnss_bias_state && cfg.gnss_realign_growth > 0)
    k.failKey("GNSS.realign_growth", "cannot be combined with GNSS.bias_state: 1 (a refit moves the origin the bias state estimates against)");

  cfg.cam_time_offset_ns = static_cast<TimeNs>(k.number("Clock.cam_offset_ns", 0.0, -1e9, 1e9, "ns"));
  cfg.gnss_time_offset_ns = static_cast<TimeNs>(k.number("Clock.gnss_offset_ns", 0.0, -1e10, 1e10, "ns"));

  cfg.local_ba_window = k.integer("LocalBA.window", 10, 2, 25);
  cfg.local_ba_iterations = k.integer("LocalBA.iterations", 10, 1, 100);

  k.rejectUnknown();
  return cfg;
}

}  // namespace furrow::slam
