#include "furrow/sim/writers.hpp"

#include <cinttypes>
#include <cstdarg>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::sim {

namespace {

struct File {
  explicit File(const std::string& path) : f(std::fopen(path.c_str(), "wb")) {
    if (!f) throw Error("cannot write '" + path + "'");
  }
  ~File() {
    if (f) std::fclose(f);
  }
  std::FILE* f;
};

std::string fmt(const char* f, ...) __attribute__((format(printf, 1, 2)));
std::string fmt(const char* f, ...) {
  char buf[1024];
  va_list ap;
  va_start(ap, f);
  std::vsnprintf(buf, sizeof buf, f, ap);
  va_end(ap);
  return buf;
}

void writeMatrix44(std::FILE* f, const SE3<double>& T, const char* indent) {
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r) {
    std::fprintf(f, "%s", r == 0 ? "" : indent);
    for (int c = 0; c < 4; ++c)
      std::fprintf(f, "%.12g%s", M(r, c), (r == 3 && c == 3) ? "]" : ", ");
    std::fprintf(f, "\n");
  }
}

std::string nmeaTime(TimeNs utc_ns) {
  const std::int64_t sec = utc_ns / 1000000000;
  const std::int64_t cs = (utc_ns % 1000000000) / 10000000;  // hundredths
  std::time_t tt = static_cast<std::time_t>(sec);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  return fmt("%02d%02d%02d.%02d", tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(cs));
}

std::string nmeaDate(TimeNs utc_ns) {
  std::time_t tt = static_cast<std::time_t>(utc_ns / 1000000000);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  return fmt("%02d%02d%02d", tm.tm_mday, tm.tm_mon + 1, tm.tm_year % 100);
}

std::string nmeaAngle(double deg, bool lat) {
  const double a = std::abs(deg);
  int d = static_cast<int>(std::floor(a));
  double m = (a - d) * 60.0;
  // round to the printed precision without producing 60.0000000 minutes
  m = std::round(m * 1e7) / 1e7;
  if (m >= 60.0) {
    m -= 60.0;
    ++d;
  }
  const char hemi = lat ? (deg < 0 ? 'S' : 'N') : (deg < 0 ? 'W' : 'E');
  return lat ? fmt("%02d%010.7f,%c", d, m, hemi) : fmt("%03d%010.7f,%c", d, m, hemi);
}

}  // namespace

StereoRig stereoRig(const Scenario& sc) {
  const auto& c = sc.camera;
  // body: x forward, y left, z up; camera: x right, y down, z forward
  Mat3<double> R0;
  R0.col(0) = Vec3<double>(0, -1, 0);
  R0.col(1) = Vec3<double>(0, 0, -1);
  R0.col(2) = Vec3<double>(1, 0, 0);
  const SO3<double> R_B_C = SO3<double>::fromMatrix(R0) *
                            SO3<double>::exp(Vec3<double>(-c.pitch_deg * M_PI / 180, 0, 0));
  const Vec3<double> t_B_C0(c.forward_m, 0.5 * c.baseline_m, c.height_m - sc.motion.imu_height_m);
  StereoRig rig;
  rig.T_B_C0 = SE3<double>(R_B_C, t_B_C0);
  rig.T_B_C1 = rig.T_B_C0 * SE3<double>(SO3<double>(), Vec3<double>(c.baseline_m, 0, 0));
  return rig;
}

std::string nmeaSentence(const std::string& body) {
  std::uint8_t cs = 0;
  for (const char ch : body) cs ^= static_cast<std::uint8_t>(ch);
  return "$" + body + fmt("*%02X\r\n", cs);
}

std::string nmeaForFix(const GnssSample& g, const Vec3<double>& vel) {
  const auto& f = g.fix;
  const TimeNs utc = f.t_utc_ns.value_or(f.t_ns);
  const std::string t = nmeaTime(utc);
  std::string out;
  if (!g.valid || f.quality == gnss::FixQuality::kNone) {
    out += nmeaSentence("GPGGA," + t + ",,,,,0," + fmt("%02d", f.satellites) + ",,,M,,M,,");
    out += nmeaSentence("GPRMC," + t + ",V,,,,,,," + nmeaDate(utc) + ",,,N");
    return out;
  }
  const std::string lat = nmeaAngle(f.lat_deg, true), lon = nmeaAngle(f.lon_deg, false);
  const double msl = f.h_msl_m.value_or(f.h_ellipsoid_m);
  const double sep = f.h_ellipsoid_m - msl;
  const int q = static_cast<int>(f.quality);
  out += nmeaSentence("GPGGA," + t + "," + lat + "," + lon + fmt(",%d,%02d,%.2f,%.4f,M,%.4f,M,,", q,
                                                                 f.satellites, f.hdop, msl, sep));
  const double speed_kn = std::hypot(vel.x(), vel.y()) * 3600.0 / 1852.0;
  double course = std::atan2(vel.x(), vel.y()) * 180.0 / M_PI;
  if (course < 0) course += 360.0;
  const char mode = f.quality == gnss::FixQuality::kDgps ? 'D' : (q >= 4 ? 'R' : 'A');
  out += nmeaSentence("GPRMC," + t + ",A," + lat + "," + lon + fmt(",%.3f,%.2f,", speed_kn, course) +
                      nmeaDate(utc) + fmt(",,,%c", mode));
  const double se = std::sqrt(f.cov_enu_m2(0, 0)), sn = std::sqrt(f.cov_enu_m2(1, 1));
  const double su = std::sqrt(f.cov_enu_m2(2, 2));
  const double rms = std::sqrt(se * se + sn * sn + su * su);
  out += nmeaSentence("GPGST," + t + fmt(",%.3f,%.3f,%.3f,%.1f,%.3f,%.3f,%.3f", rms, std::max(se, sn),
                                         std::min(se, sn), 0.0, sn, se, su));
  return out;
}

void writeCameraSensorYaml(const std::string& path, const Scenario& sc, const SE3<double>& T_B_C,
                           const std::string& comment) {
  File o(path);
  const auto& c = sc.camera;
  std::fprintf(o.f,
               "%%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: %s\n\n"
               "# Sensor extrinsics wrt. the body-frame (the IMU).\nT_BS:\n  cols: 4\n  rows: 4\n  data: [",
               comment.c_str());
  writeMatrix44(o.f, T_B_C, "         ");
  std::fprintf(o.f,
               "\n# Camera specific definitions (rectified stereo: no distortion).\nrate_hz: %.9g\n"
               "resolution: [%d, %d]\ncamera_model: pinhole\nintrinsics: [%.9g, %.9g, %.9g, %.9g] #fu, fv, cu, cv\n"
               "distortion_model: radial-tangential\ndistortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n",
               c.rate_hz, c.width, c.height, c.fx, c.fy, c.cx, c.cy);
}

void writeImuSensorYaml(const std::string& path, const Scenario& sc) {
  File o(path);
  const auto& i = sc.imu;
  std::fprintf(o.f,
               "%%YAML:1.0\nsensor_type: imu\ncomment: furrow-sim IMU (body frame x forward, y left, z up)\n\n"
               "T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0,\n         0.0, 1.0, 0.0, 0.0,\n"
               "         0.0, 0.0, 1.0, 0.0,\n         0.0, 0.0, 0.0, 1.0]\nrate_hz: %.9g\n\n"
               "gyroscope_noise_density: %.6e     # [ rad / s / sqrt(Hz) ]\n"
               "gyroscope_random_walk: %.6e       # [ rad / s^2 / sqrt(Hz) ]\n"
               "accelerometer_noise_density: %.6e # [ m / s^2 / sqrt(Hz) ]\n"
               "accelerometer_random_walk: %.6e   # [ m / s^3 / sqrt(Hz) ]\n",
               i.rate_hz, i.gyro_noise, i.gyro_walk, i.accel_noise, i.accel_walk);
}

void writeImuCsv(const std::string& path, const std::vector<ImuSample>& imu) {
  File o(path);
  std::fprintf(o.f,
               "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
               "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n");
  for (const auto& s : imu)
    std::fprintf(o.f, "%" PRId64 ",%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", s.t_ns, s.gyro_radps.x(),
                 s.gyro_radps.y(), s.gyro_radps.z(), s.accel_mps2.x(), s.accel_mps2.y(), s.accel_mps2.z());
}

void writeTruthCsv(const std::string& path, const std::vector<TruthRow>& rows) {
  File o(path);
  std::fprintf(o.f,
               "#timestamp,p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z [],"
               "v_RS_R_x [m s^-1],v_RS_R_y [m s^-1],v_RS_R_z [m s^-1],b_w_RS_S_x [rad s^-1],"
               "b_w_RS_S_y [rad s^-1],b_w_RS_S_z [rad s^-1],b_a_RS_S_x [m s^-2],b_a_RS_S_y [m s^-2],"
               "b_a_RS_S_z [m s^-2]\n");
  for (const auto& r : rows) {
    const auto q = r.m.R_WB.quaternion();
    std::fprintf(o.f,
                 "%" PRId64 ",%.12f,%.12f,%.12f,%.15f,%.15f,%.15f,%.15f,%.12f,%.12f,%.12f,%.12g,%.12g,%.12g,"
                 "%.12g,%.12g,%.12g\n",
                 r.t_ns, r.m.p_W.x(), r.m.p_W.y(), r.m.p_W.z(), q.w(), q.x(), q.y(), q.z(), r.m.v_W.x(),
                 r.m.v_W.y(), r.m.v_W.z(), r.bg.x(), r.bg.y(), r.bg.z(), r.ba.x(), r.ba.y(), r.ba.z());
  }
}

void writeTum(const std::string& path, const std::vector<TruthRow>& rows) {
  File o(path);
  std::fprintf(o.f, "# timestamp[s] tx ty tz qx qy qz qw  (body = IMU frame in the local ENU frame)\n");
  for (const auto& r : rows) {
    const auto q = r.m.R_WB.quaternion();
    std::fprintf(o.f, "%" PRId64 ".%09" PRId64 " %.9f %.9f %.9f %.12f %.12f %.12f %.12f\n", r.t_ns / 1000000000,
                 r.t_ns % 1000000000, r.m.p_W.x(), r.m.p_W.y(), r.m.p_W.z(), q.x(), q.y(), q.z(), q.w());
  }
}

void writeGnssCsv(const std::string& path, const std::vector<GnssSample>& fixes) {
  File o(path);
  std::fprintf(o.f,
               "#t_ns,lat_deg,lon_deg,h_ellipsoid_m,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_ne_m2,cov_nn_m2,"
               "cov_nu_m2,cov_ue_m2,cov_un_m2,cov_uu_m2,quality,satellites,hdop\n");
  for (const auto& g : fixes) {
    if (!g.valid) continue;
    const auto& f = g.fix;
    std::fprintf(o.f, "%" PRId64 ",%.10f,%.10f,%.4f", f.t_ns, f.lat_deg, f.lon_deg, f.h_ellipsoid_m);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) std::fprintf(o.f, ",%.6g", f.cov_enu_m2(r, c));
    std::fprintf(o.f, ",%d,%d,%.2f\n", static_cast<int>(f.quality), f.satellites, f.hdop);
  }
}

std::vector<gnss::Fix> readGnssCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InvalidInput("cannot open '" + path + "'");
  std::vector<gnss::Fix> out;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> tok;
    std::stringstream ss(line);
    std::string t;
    while (std::getline(ss, t, ',')) tok.push_back(t);
    if (tok.size() != 16) throw InvalidInput(path + ":" + std::to_string(no) + ": expected 16 fields");
    try {
      gnss::Fix f;
      f.t_ns = std::stoll(tok[0]);
      f.lat_deg = std::stod(tok[1]);
      f.lon_deg = std::stod(tok[2]);
      f.h_ellipsoid_m = std::stod(tok[3]);
      for (int k = 0; k < 9; ++k) f.cov_enu_m2(k / 3, k % 3) = std::stod(tok[4 + k]);
      f.quality = static_cast<gnss::FixQuality>(std::stoi(tok[13]));
      f.satellites = std::stoi(tok[14]);
      f.hdop = std::stod(tok[15]);
      f.cov_source = gnss::CovarianceSource::kReceiver;
      out.push_back(f);
    } catch (const std::exception&) {
      throw InvalidInput(path + ":" + std::to_string(no) + ": malformed number");
    }
  }
  return out;
}

void writeRosarioXyz(const std::string& path, const std::vector<GnssSample>& rtk) {
  File o(path);
  for (const auto& g : rtk)
    std::fprintf(o.f, "%" PRId64 ".%09" PRId64 " %.6f %.6f %.6f\n", g.fix.t_ns / 1000000000, g.fix.t_ns % 1000000000,
                 g.reported_enu_m.x(), g.reported_enu_m.y(), g.reported_enu_m.z());
}

void writeSlamConfig(const std::string& path, const Scenario& sc, const StereoRig& rig) {
  File o(path);
  const auto& c = sc.camera;
  const auto& i = sc.imu;
  const auto& g = sc.gnss;
  std::fprintf(o.f,
               "# furrow SLAM configuration for a furrow-sim sequence (scenario \"%s\", seed %" PRIu64 ").\n"
               "# Keys (ORB-SLAM3 names where they exist):\n"
               "#   Camera.type            PinHole, rectified stereo (no distortion)\n"
               "#   Camera1.fx/fy/cx/cy    left (= right) intrinsics [px]\n"
               "#   Camera.width/height    image size [px]; Camera.fps frame rate [Hz]\n"
               "#   Stereo.b               baseline [m]; the right camera is at +b along the left x axis\n"
               "#   IMU.T_b_c1             left camera to body (IMU) transform, 4x4 row-major [m]\n"
               "#                          (body: x forward, y left, z up; camera: x right, y down, z forward)\n"
               "#   IMU.NoiseGyro          gyro white noise density [rad/s/sqrt(Hz)]\n"
               "#   IMU.NoiseAcc           accel white noise density [m/s^2/sqrt(Hz)]\n"
               "#   IMU.GyroWalk           gyro bias random walk [rad/s^2/sqrt(Hz)]\n"
               "#   IMU.AccWalk            accel bias random walk [m/s^3/sqrt(Hz)]\n"
               "#   IMU.Frequency          IMU rate [Hz]\n"
               "#   IMU.Gravity            gravity magnitude used by the generator [m/s^2]\n"
               "#   GNSS.lever_arm_m       antenna position in the body frame t_BA [m]\n"
               "#   GNSS.origin_lat_deg/lon_deg/h_m   origin of the local ENU world frame (WGS84)\n"
               "#   GNSS.rate_hz           fix rate [Hz]; GNSS.sigma_m configured error sigma per axis [m]\n"
               "#   Clock.cam_offset_ns / Clock.gnss_offset_ns   sensor stamp minus true time [ns]\n",
               sc.name.c_str(), sc.seed);
  std::fprintf(o.f, "Camera.type: \"PinHole\"\nCamera1.fx: %.9g\nCamera1.fy: %.9g\nCamera1.cx: %.9g\nCamera1.cy: %.9g\n",
               c.fx, c.fy, c.cx, c.cy);
  std::fprintf(o.f, "Camera1.k1: 0.0\nCamera1.k2: 0.0\nCamera1.p1: 0.0\nCamera1.p2: 0.0\n");
  std::fprintf(o.f, "Camera.width: %d\nCamera.height: %d\nCamera.fps: %.9g\nCamera.RGB: 0\nStereo.b: %.9g\n",
               c.width, c.height, c.rate_hz, c.baseline_m);
  std::fprintf(o.f, "IMU.T_b_c1: [");
  writeMatrix44(o.f, rig.T_B_C0, "             ");
  std::fprintf(o.f,
               "IMU.NoiseGyro: %.9g\nIMU.NoiseAcc: %.9g\nIMU.GyroWalk: %.9g\nIMU.AccWalk: %.9g\n"
               "IMU.Frequency: %.9g\nIMU.Gravity: %.9g\n",
               i.gyro_noise, i.accel_noise, i.gyro_walk, i.accel_walk, i.rate_hz, kGravity);
  std::fprintf(o.f, "GNSS.lever_arm_m: [%.9g, %.9g, %.9g]\nGNSS.origin_lat_deg: %.10f\nGNSS.origin_lon_deg: %.10f\n"
               "GNSS.origin_h_m: %.4f\nGNSS.rate_hz: %.9g\nGNSS.sigma_m: %.9g\n",
               g.lever_arm_m[0], g.lever_arm_m[1], g.lever_arm_m[2], g.origin_lat_deg, g.origin_lon_deg,
               g.origin_h_m, g.rate_hz, g.sigma_m);
  std::fprintf(o.f, "Clock.cam_offset_ns: %" PRId64 "\nClock.gnss_offset_ns: %" PRId64 "\n", sc.clock.cam_offset_ns,
               sc.clock.gnss_offset_ns);
}

}  // namespace furrow::sim
