#include "furrow/slam/asl_dataset.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::slam {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const fs::path& file, std::size_t line, const std::string& what) {
  std::ostringstream os;
  os << file.string();
  if (line > 0) os << ":" << line;
  os << ": " << what;
  throw InvalidInput(os.str());
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> splitComma(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream is(line);
  while (std::getline(is, cell, ',')) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

TimeNs parseTime(const std::string& s, const fs::path& file, std::size_t line) {
  if (s.empty()) fail(file, line, "empty time stamp");
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size()) fail(file, line, "bad time stamp '" + s + "' (integer ns expected)");
  return static_cast<TimeNs>(v);
}

double parseDouble(const std::string& s, const fs::path& file, std::size_t line) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || errno != 0 || end != s.c_str() + s.size()) fail(file, line, "bad number '" + s + "'");
  if (!std::isfinite(v)) fail(file, line, "non-finite number '" + s + "'");
  return v;
}

/// Calls fn(cells, line_number) for every non-empty, non-comment line of a CSV file.
template <typename Fn>
void forEachCsvRow(const fs::path& file, Fn&& fn) {
  std::ifstream in(file);
  if (!in) fail(file, 0, "cannot open file");
  std::string line;
  std::size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    fn(splitComma(t), n);
  }
}

/// yaml-cpp does not accept OpenCV's "%YAML:1.0" directive; drop it.
YAML::Node loadYaml(const fs::path& file) {
  std::ifstream in(file);
  if (!in) fail(file, 0, "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  if (text.rfind("%YAML:", 0) == 0) text.replace(0, text.find('\n'), "");
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(file, std::size_t(e.mark.line + 1), std::string("YAML: ") + e.msg);
  }
}

template <typename T>
T yamlGet(const YAML::Node& node, const std::string& key, const fs::path& file) {
  const YAML::Node v = node[key];
  if (!v) fail(file, 0, "missing key '" + key + "'");
  try {
    return v.as<T>();
  } catch (const YAML::Exception&) {
    fail(file, std::size_t(v.Mark().line + 1), "key '" + key + "' has the wrong type");
  }
}

SE3d readT_BS(const YAML::Node& root, const fs::path& file) {
  const YAML::Node T = root["T_BS"];
  if (!T) fail(file, 0, "missing key 'T_BS'");
  std::vector<double> d;
  if (T.IsMap()) {
    d = yamlGet<std::vector<double>>(T, "data", file);
  } else {
    d = yamlGet<std::vector<double>>(root, "T_BS", file);
  }
  if (d.size() != 16) fail(file, 0, "T_BS must have 16 numbers, has " + std::to_string(d.size()));
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = d[std::size_t(4 * r + c)];
  if (!M.allFinite()) fail(file, 0, "T_BS has non-finite entries");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0.0)
    fail(file, 0, "T_BS rotation is not orthonormal");
  return SE3d::fromMatrix(M);
}

std::vector<std::pair<TimeNs, fs::path>> readImageList(const fs::path& cam_dir) {
  const fs::path csv = cam_dir / "data.csv";
  std::vector<std::pair<TimeNs, fs::path>> out;
  forEachCsvRow(csv, [&](const std::vector<std::string>& c, std::size_t line) {
    if (c.size() != 2) fail(csv, line, "expected 2 columns (timestamp, filename), got " + std::to_string(c.size()));
    const TimeNs t = parseTime(c[0], csv, line);
    if (!out.empty() && t <= out.back().first) fail(csv, line, "time stamps must increase");
    out.emplace_back(t, cam_dir / "data" / c[1]);
  });
  return out;
}

}  // namespace

AslCamera loadAslCamera(const fs::path& sensor_yaml, const std::string& name) {
  const YAML::Node y = loadYaml(sensor_yaml);
  AslCamera cam;
  cam.name = name;
  cam.T_B_C = readT_BS(y, sensor_yaml);
  const auto res = yamlGet<std::vector<int>>(y, "resolution", sensor_yaml);
  if (res.size() != 2 || res[0] <= 0 || res[1] <= 0) fail(sensor_yaml, 0, "resolution must be [width, height] > 0");
  cam.width = res[0];
  cam.height = res[1];
  const auto k = yamlGet<std::vector<double>>(y, "intrinsics", sensor_yaml);
  if (k.size() != 4) fail(sensor_yaml, 0, "intrinsics must be [fu, fv, cu, cv]");
  cam.fx = k[0], cam.fy = k[1], cam.cx = k[2], cam.cy = k[3];
  for (double v : k)
    if (!std::isfinite(v)) fail(sensor_yaml, 0, "intrinsics must be finite");
  if (cam.fx <= 0 || cam.fy <= 0) fail(sensor_yaml, 0, "focal lengths must be > 0");
  cam.distortion_model = y["distortion_model"] ? yamlGet<std::string>(y, "distortion_model", sensor_yaml) : "none";
  if (y["distortion_coefficients"]) cam.distortion = yamlGet<std::vector<double>>(y, "distortion_coefficients", sensor_yaml);
  if (cam.distortion_model == "radial-tangential" && cam.distortion.size() != 4 && cam.distortion.size() != 5)
    fail(sensor_yaml, 0, "radial-tangential distortion needs 4 or 5 coefficients");
  if (cam.distortion_model != "radial-tangential" && cam.distortion_model != "equidistant" &&
      cam.distortion_model != "none")
    fail(sensor_yaml, 0, "unknown distortion_model '" + cam.distortion_model + "'");
  cam.rate_hz = y["rate_hz"] ? yamlGet<double>(y, "rate_hz", sensor_yaml) : 0.0;
  return cam;
}

AslDataset loadAslDataset(const fs::path& root, const AslOptions& options) {
  const fs::path mav = root / "mav0";
  if (!fs::is_directory(mav)) fail(root, 0, "not an ASL dataset folder (no mav0/)");
  AslDataset ds;
  ds.root = root;
  ds.cam0 = loadAslCamera(mav / "cam0" / "sensor.yaml", "cam0");
  ds.cam1 = loadAslCamera(mav / "cam1" / "sensor.yaml", "cam1");

  // Stereo pairs: merge the two time-ordered lists.
  const auto left = readImageList(mav / "cam0");
  const auto right = readImageList(mav / "cam1");
  std::size_t i = 0, j = 0;
  while (i < left.size() && j < right.size()) {
    const TimeNs dt = left[i].first - right[j].first;
    if (std::llabs(dt) <= options.max_pair_dt_ns) {
      ds.frames.push_back({left[i].first, left[i].second, right[j].second});
      ++i, ++j;
    } else if (dt < 0) {
      ++i, ++ds.unpaired_frames;
    } else {
      ++j, ++ds.unpaired_frames;
    }
  }
  ds.unpaired_frames += (left.size() - i) + (right.size() - j);

  // IMU.
  const fs::path imu_csv = mav / "imu0" / "data.csv";
  forEachCsvRow(imu_csv, [&](const std::vector<std::string>& c, std::size_t line) {
    if (c.size() != 7) fail(imu_csv, line, "expected 7 columns, got " + std::to_string(c.size()));
    imu::ImuSampled s;
    s.t_ns = parseTime(c[0], imu_csv, line);
    for (int k = 0; k < 3; ++k) s.gyro[k] = parseDouble(c[std::size_t(1 + k)], imu_csv, line);
    for (int k = 0; k < 3; ++k) s.accel[k] = parseDouble(c[std::size_t(4 + k)], imu_csv, line);
    if (!ds.imu.empty() && s.t_ns <= ds.imu.back().t_ns) fail(imu_csv, line, "IMU time stamps must increase");
    ds.imu.push_back(s);
  });
  const fs::path imu_yaml = mav / "imu0" / "sensor.yaml";
  if (fs::exists(imu_yaml)) {
    const YAML::Node y = loadYaml(imu_yaml);
    if (y["gyroscope_noise_density"] && y["accelerometer_noise_density"] && y["gyroscope_random_walk"] &&
        y["accelerometer_random_walk"]) {
      imu::ImuNoise<double> n;
      n.gyro_noise_density = yamlGet<double>(y, "gyroscope_noise_density", imu_yaml);
      n.accel_noise_density = yamlGet<double>(y, "accelerometer_noise_density", imu_yaml);
      n.gyro_random_walk = yamlGet<double>(y, "gyroscope_random_walk", imu_yaml);
      n.accel_random_walk = yamlGet<double>(y, "accelerometer_random_walk", imu_yaml);
      try {
        n.validate();
      } catch (const InvalidInput& e) {
        fail(imu_yaml, 0, e.what());
      }
      ds.imu_noise = n;
    }
    if (y["rate_hz"]) ds.imu_rate_hz = yamlGet<double>(y, "rate_hz", imu_yaml);
  }
  if (ds.imu_rate_hz <= 0.0 && ds.imu.size() > 1)
    ds.imu_rate_hz = double(ds.imu.size() - 1) / nsToSeconds(ds.imu.back().t_ns - ds.imu.front().t_ns);

  // Ground truth (optional).
  if (options.load_ground_truth) {
    const fs::path gt_dir = mav / "state_groundtruth_estimate0";
    fs::path gt_csv;
    for (const char* name : {"data.csv", "groundtruth_at_camera_rate.csv"})
      if (fs::exists(gt_dir / name)) {
        gt_csv = gt_dir / name;
        break;
      }
    if (!gt_csv.empty()) {
      forEachCsvRow(gt_csv, [&](const std::vector<std::string>& c, std::size_t line) {
        if (c.size() < 8) fail(gt_csv, line, "expected at least 8 columns (t, p, q), got " + std::to_string(c.size()));
        if (c.size() != 8 && c.size() != 11 && c.size() != 17)
          fail(gt_csv, line, "expected 8, 11 or 17 columns, got " + std::to_string(c.size()));
        double v[17] = {};
        for (std::size_t k = 1; k < c.size(); ++k) v[k] = parseDouble(c[k], gt_csv, line);
        GroundTruthState g;
        g.state.t_ns = parseTime(c[0], gt_csv, line);
        const Eigen::Quaterniond q(v[4], v[5], v[6], v[7]);
        if (std::abs(q.norm() - 1.0) > 1e-2) fail(gt_csv, line, "quaternion is not unit length");
        g.state.T_W_B = SE3d(q, Eigen::Vector3d(v[1], v[2], v[3]));
        if (c.size() >= 11) g.state.v_W = Eigen::Vector3d(v[8], v[9], v[10]);
        if (c.size() == 17) {
          g.state.b_g = Eigen::Vector3d(v[11], v[12], v[13]);
          g.state.b_a = Eigen::Vector3d(v[14], v[15], v[16]);
        }
        if (!ds.ground_truth.empty() && g.state.t_ns <= ds.ground_truth.back().state.t_ns)
          fail(gt_csv, line, "ground-truth time stamps must increase");
        ds.ground_truth.push_back(g);
      });
    }
  }
  return ds;
}

}  // namespace furrow::slam
