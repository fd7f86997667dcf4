// furrow-sim motion, IMU, GNSS and scenario handling: analytic derivatives against finite
// differences, smoothness, exact IMU integration (noise off), noise and GNSS error statistics,
// NMEA sentences, scenario keys and the shipped scenarios.
#include <catch2/catch.hpp>

#include <GeographicLib/LocalCartesian.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "furrow/common/error.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/sim/sensors.hpp"
#include "furrow/sim/trajectory.hpp"
#include "furrow/sim/writers.hpp"

using namespace furrow;
using namespace furrow::sim;

namespace {

Scenario shortRows() {
  Scenario s;
  s.duration_s = 120.0;
  s.field.row_length_m = 20.0;
  s.motion.speed_change_every_m = 8.0;
  s.motion.standstill_every_m = 15.0;
  s.motion.standstill_s = 2.0;
  s.motion.accel_time_s = 2.0;
  return s;
}

// Times at which the robot is in a U-turn (curvature non-zero).
std::vector<double> turnTimes(const Trajectory& traj, double t1) {
  std::vector<double> out;
  for (double t = 0; t < t1; t += 0.05) {
    const auto m = traj.sample(t);
    double x, y, h, k;
    traj.pathAt(m.s_m, x, y, h, k);
    if (std::abs(k) > 0.3) out.push_back(t);
  }
  return out;
}

}  // namespace

TEST_CASE("trajectory derivatives match finite differences", "[sim][motion]") {
  const Scenario sc = shortRows();
  const Trajectory traj(sc);
  const auto turns = turnTimes(traj, sc.duration_s);
  REQUIRE(turns.size() > 10);
  std::vector<double> times = {0.5, 3.1, 7.7, 12.3, 25.0, 40.2, 61.7};
  for (std::size_t i = 0; i < turns.size(); i += turns.size() / 6) times.push_back(turns[i]);
  const double h = 1e-4;
  for (const double t : times) {
    const auto m0 = traj.sample(t - h), m = traj.sample(t), m1 = traj.sample(t + h);
    const Vec3<double> v_num = (m1.p_W - m0.p_W) / (2 * h);
    const Vec3<double> a_num = (m1.v_W - m0.v_W) / (2 * h);
    const Vec3<double> w_num = (m0.R_WB.inverse() * m1.R_WB).log() / (2 * h);
    INFO("t = " << t);
    CHECK((v_num - m.v_W).norm() < 1e-6);
    CHECK((a_num - m.a_W).norm() < 1e-5);
    CHECK((w_num - m.w_B).norm() < 1e-6);
    // specific force definition
    CHECK((m.R_WB * m.f_B - (m.a_W + Vec3<double>(0, 0, kGravity))).norm() < 1e-9);
  }
}

TEST_CASE("trajectory is C2: acceleration and body rate are continuous", "[sim][motion]") {
  const Scenario sc = shortRows();
  const Trajectory traj(sc);
  // largest change of a_W and w_B over a step dt: proportional to dt when continuous, a
  // constant when there is a jump (e.g. at a straight/turn joint or a speed change)
  auto maxStep = [&](double dt, double& da, double& dw) {
    da = dw = 0;
    auto prev = traj.sample(0);
    for (double t = dt; t < sc.duration_s; t += dt) {
      const auto m = traj.sample(t);
      da = std::max(da, (m.a_W - prev.a_W).norm());
      dw = std::max(dw, (m.w_B - prev.w_B).norm());
      prev = m;
    }
  };
  double da3, dw3, da4, dw4;
  maxStep(1e-3, da3, dw3);
  maxStep(1e-4, da4, dw4);
  CHECK(da4 < 0.15 * da3);
  CHECK(dw4 < 0.15 * dw3);
  double max_speed = 0, min_speed = 1e9;
  for (double t = 5; t < sc.duration_s; t += 0.01) {
    const auto m = traj.sample(t);
    max_speed = std::max(max_speed, m.speed_mps);
    min_speed = std::min(min_speed, m.speed_mps);
  }
  CHECK(max_speed <= sc.motion.speed_mps + sc.motion.speed_variation_mps + 1e-9);
  CHECK(min_speed < 1e-6);  // the standstills
}

TEST_CASE("U-turns move to the next pass and stay in the headland", "[sim][motion]") {
  Scenario sc = shortRows();
  const Trajectory traj(sc);
  REQUIRE(traj.passFurrows().size() >= 3);
  double xmin = 1e9, xmax = -1e9;
  for (double t = 0; t < sc.duration_s; t += 0.1) {
    const auto m = traj.sample(t);
    const Vec3<double> p_F = traj.R_WF().inverse() * m.p_W;
    xmin = std::min(xmin, p_F.x());
    xmax = std::max(xmax, p_F.x());
  }
  CHECK(xmax > sc.field.row_length_m);
  CHECK(xmax < sc.field.row_length_m + sc.field.headland_m - 0.5);
  CHECK(xmin > -sc.field.headland_m + 0.5);
  // passes are turn_row_skip furrows apart
  CHECK(traj.furrowY(traj.passFurrows()[1]) - traj.furrowY(traj.passFurrows()[0]) ==
        Approx(sc.motion.turn_row_skip * sc.field.row_spacing_m));
  sc.field.headland_m = 3.0;
  sc.motion.turn_row_skip = 8;
  CHECK_THROWS_AS(Trajectory(sc), InvalidInput);
}

TEST_CASE("integrating the exact IMU reproduces the trajectory", "[sim][imu]") {
  Scenario sc = shortRows();
  sc.imu.noise = false;
  const Trajectory traj(sc);
  const auto imu = generateImu(sc, traj);
  const auto turns = turnTimes(traj, sc.duration_s);
  REQUIRE(!turns.empty());
  // windows of 10 s: one through a U-turn, one along a row with speed changes and a standstill
  for (const double t_begin : {turns.front() - 5.0, 5.0, 21.0}) {
    std::size_t k0 = 0;
    while (imu[k0].t_true_s < t_begin) ++k0;
    const auto s0 = traj.sample(imu[k0].t_true_s);
    Eigen::Quaterniond q = s0.R_WB.quaternion();
    Vec3<double> v = s0.v_W, p = s0.p_W;
    const Vec3<double> g(0, 0, -kGravity);
    struct D {
      Eigen::Quaterniond dq;
      Vec3<double> dv, dp;
    };
    auto deriv = [&](const Eigen::Quaterniond& qq, const Vec3<double>& vv, const ImuSample& s) {
      const Eigen::Quaterniond w(0, s.gyro_radps.x(), s.gyro_radps.y(), s.gyro_radps.z());
      Eigen::Quaterniond dq = qq * w;
      dq.coeffs() *= 0.5;
      return D{dq, qq.normalized() * s.accel_mps2 + g, vv};
    };
    auto add = [](const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double h) {
      Eigen::Quaterniond r;
      r.coeffs() = a.coeffs() + h * b.coeffs();
      return r;
    };
    std::size_t k = k0;
    // RK4 with steps of two samples (the middle sample is the midpoint)
    while (k + 2 < imu.size() && imu[k + 2].t_true_s <= t_begin + 10.0 + 1e-9) {
      const double h = imu[k + 2].t_true_s - imu[k].t_true_s;
      const D k1 = deriv(q, v, imu[k]);
      const D k2 = deriv(add(q, k1.dq, h / 2), v + h / 2 * k1.dv, imu[k + 1]);
      const D k3 = deriv(add(q, k2.dq, h / 2), v + h / 2 * k2.dv, imu[k + 1]);
      const D k4 = deriv(add(q, k3.dq, h), v + h * k3.dv, imu[k + 2]);
      Eigen::Quaterniond qn;
      qn.coeffs() = q.coeffs() + h / 6 * (k1.dq.coeffs() + 2 * k2.dq.coeffs() + 2 * k3.dq.coeffs() + k4.dq.coeffs());
      p += h / 6 * (k1.dp + 2 * k2.dp + 2 * k3.dp + k4.dp);
      v += h / 6 * (k1.dv + 2 * k2.dv + 2 * k3.dv + k4.dv);
      q = qn.normalized();
      k += 2;
    }
    const auto s1 = traj.sample(imu[k].t_true_s);
    INFO("window from t = " << t_begin << " to " << imu[k].t_true_s);
    CHECK(imu[k].t_true_s - imu[k0].t_true_s > 9.9);
    CHECK((p - s1.p_W).norm() < 1e-3);
    CHECK((v - s1.v_W).norm() < 1e-3);
    CHECK((SO3<double>(q).inverse() * s1.R_WB).log().norm() < 1e-5);
  }
}

TEST_CASE("IMU noise, bias walk, saturation, jitter and gaps", "[sim][imu]") {
  Scenario sc;
  sc.duration_s = 60.0;
  sc.imu.vibration_accel_mps2 = 0.0;
  sc.imu.vibration_gyro_radps = 0.0;
  const Trajectory traj(sc);
  const auto imu = generateImu(sc, traj);
  REQUIRE(imu.size() == static_cast<std::size_t>(60 * 142 + 1));
  double sg = 0, sa = 0, sbg = 0, sba = 0;
  for (std::size_t k = 0; k + 1 < imu.size(); ++k) {
    const auto m = traj.sample(imu[k].t_true_s);
    sg += (imu[k].gyro_radps - m.w_B - imu[k].bg).squaredNorm();
    sa += (imu[k].accel_mps2 - m.f_B - imu[k].ba).squaredNorm();
    sbg += (imu[k + 1].bg - imu[k].bg).squaredNorm();
    sba += (imu[k + 1].ba - imu[k].ba).squaredNorm();
  }
  const double n = 3.0 * static_cast<double>(imu.size() - 1);
  CHECK(std::sqrt(sg / n) == Approx(sc.imu.gyro_noise * std::sqrt(sc.imu.rate_hz)).epsilon(0.03));
  CHECK(std::sqrt(sa / n) == Approx(sc.imu.accel_noise * std::sqrt(sc.imu.rate_hz)).epsilon(0.03));
  CHECK(std::sqrt(sbg / n) == Approx(sc.imu.gyro_walk / std::sqrt(sc.imu.rate_hz)).epsilon(0.03));
  CHECK(std::sqrt(sba / n) == Approx(sc.imu.accel_walk / std::sqrt(sc.imu.rate_hz)).epsilon(0.03));

  sc.imu.accel_full_scale_g = 0.5;  // gravity alone saturates z
  sc.imu.jitter_ns = 200000;
  sc.imu.gap_every_s = 20.0;
  sc.imu.gap_length_s = 1.0;
  const auto imu2 = generateImu(sc, traj);
  double max_az = 0, jit = 0;
  for (std::size_t k = 0; k < imu2.size(); ++k) {
    max_az = std::max(max_az, std::abs(imu2[k].accel_mps2.z()));
    const double d = static_cast<double>(imu2[k].t_ns - sc.clock.start_ns) - imu2[k].t_true_s * 1e9;
    jit += d * d;
    if (k) REQUIRE(imu2[k].t_ns > imu2[k - 1].t_ns);
    const double tt = imu2[k].t_true_s;
    CHECK_FALSE((tt >= 20.0 && tt < 21.0));
  }
  CHECK(max_az == Approx(0.5 * kGravity));
  CHECK(std::sqrt(jit / imu2.size()) == Approx(200000).epsilon(0.05));
  CHECK(imu2.size() < imu.size() - 2 * 142 + 10);
}

TEST_CASE("GNSS: lever arm, geodetic round trip and the paper's Gaussian error", "[sim][gnss]") {
  Scenario sc;
  sc.duration_s = 600.0;
  const Trajectory traj(sc);
  const auto fixes = generateGnss(sc, traj);
  REQUIRE(fixes.size() == 3001);
  const GeographicLib::LocalCartesian lc(sc.gnss.origin_lat_deg, sc.gnss.origin_lon_deg, sc.gnss.origin_h_m);
  Vec3<double> sum = Vec3<double>::Zero(), sq = Vec3<double>::Zero();
  for (const auto& f : fixes) {
    REQUIRE(f.valid);
    const auto m = traj.sample((f.fix.t_ns - sc.clock.start_ns) * 1e-9);
    const Vec3<double> t_BA(sc.gnss.lever_arm_m[0], sc.gnss.lever_arm_m[1], sc.gnss.lever_arm_m[2]);
    REQUIRE((f.true_enu_m - (m.p_W + m.R_WB * t_BA)).norm() < 1e-12);
    double e, n, u;
    lc.Forward(f.fix.lat_deg, f.fix.lon_deg, f.fix.h_ellipsoid_m, e, n, u);
    REQUIRE((Vec3<double>(e, n, u) - f.reported_enu_m).norm() < 1e-6);
    const Vec3<double> err = f.reported_enu_m - f.true_enu_m;
    sum += err;
    sq += err.cwiseProduct(err);
    CHECK(f.fix.cov_enu_m2(0, 0) == Approx(0.25));
  }
  const double n = static_cast<double>(fixes.size());
  for (int a = 0; a < 3; ++a) {
    CHECK(std::abs(sum[a] / n) < 4 * 0.5 / std::sqrt(n));
    CHECK(std::sqrt(sq[a] / n) == Approx(0.5).epsilon(0.05));
  }
}

TEST_CASE("GNSS faults: bias, outliers, dropouts, degraded phases, understated covariance", "[sim][gnss]") {
  auto errors = [](const Scenario& sc) {
    const Trajectory traj(sc);
    return generateGnss(sc, traj);
  };
  Scenario base;
  base.duration_s = 1200.0;
  base.gnss.sigma_m = 0.3;
  SECTION("slowly varying bias, larger in height, with an understated covariance") {
    Scenario sc = base;
    sc.gnss.bias_sigma_h_m = 1.0;
    sc.gnss.bias_sigma_v_m = 2.5;
    sc.gnss.bias_tau_s = 60.0;
    sc.gnss.reported_sigma_scale = 0.5;
    const auto fixes = errors(sc);
    double eh2 = 0, ev2 = 0, lag_num = 0, lag_den = 0, rep_h2 = 0;
    for (std::size_t i = 0; i < fixes.size(); ++i) {
      const Vec3<double> err = fixes[i].reported_enu_m - fixes[i].true_enu_m;
      eh2 += 0.5 * err.head<2>().squaredNorm();
      ev2 += err.z() * err.z();
      rep_h2 += fixes[i].fix.cov_enu_m2(0, 0);
      if (i) {
        lag_num += err.x() * (fixes[i - 1].reported_enu_m - fixes[i - 1].true_enu_m).x();
        lag_den += err.x() * err.x();
      }
    }
    const double n = static_cast<double>(fixes.size());
    // expected lag-1 correlation σb²φ/(σb²+σw²) ≈ 0.92 for φ = exp(-0.2/60)
    CHECK(lag_num / lag_den > 0.8);
    CHECK(std::sqrt(ev2 / n) > 1.5 * std::sqrt(eh2 / n));
    CHECK(std::sqrt(rep_h2 / n) == Approx(0.5 * std::hypot(0.3, 1.0)).epsilon(1e-6));
    CHECK(std::sqrt(rep_h2 / n) < 0.7 * std::sqrt(eh2 / n));
  }
  SECTION("multipath outliers") {
    Scenario sc = base;
    sc.gnss.outlier_probability = 0.02;
    sc.gnss.outlier_sigma_m = 8.0;
    const auto fixes = errors(sc);
    int big = 0;
    for (const auto& f : fixes) big += (f.reported_enu_m - f.true_enu_m).norm() > 3.0 ? 1 : 0;
    // P(outlier) · P(|outlier| > 3 m) ≈ 0.02 · 0.98; the white error alone never reaches 3 m
    CHECK(big / static_cast<double>(fixes.size()) == Approx(0.0196).margin(0.005));
  }
  SECTION("dropouts and degraded phases") {
    Scenario sc = base;
    sc.gnss.dropout_every_s = 100.0;
    sc.gnss.dropout_length_s = 10.0;
    sc.gnss.degraded_every_s = 200.0;
    sc.gnss.degraded_length_s = 40.0;
    sc.gnss.degraded_sigma_scale = 3.0;
    const auto fixes = errors(sc);
    int invalid = 0, degraded = 0, valid = 0;
    double e2_deg = 0, e2_ok = 0;
    for (const auto& f : fixes) {
      if (!f.valid) {
        ++invalid;
        CHECK(f.fix.quality == gnss::FixQuality::kNone);
        continue;
      }
      ++valid;
      const double e2 = (f.reported_enu_m - f.true_enu_m).squaredNorm() / 3;
      if (f.fix.quality == gnss::FixQuality::kSingle) {
        ++degraded;
        e2_deg += e2;
        CHECK(f.fix.cov_enu_m2(0, 0) == Approx(0.81));
      } else {
        e2_ok += e2;
      }
    }
    const double n = static_cast<double>(fixes.size());
    CHECK(invalid / n == Approx(0.1).margin(0.005));
    // degraded 40 s in every 200 s (none overlaps a dropout here): 240 s of 1080 s of fixes
    CHECK(degraded / static_cast<double>(valid) == Approx(240.0 / 1080.0).margin(0.01));
    CHECK(std::sqrt(e2_deg / degraded) == Approx(0.9).epsilon(0.08));
    CHECK(std::sqrt(e2_ok / (valid - degraded)) == Approx(0.3).epsilon(0.05));
  }
}

TEST_CASE("NMEA sentences carry the fix with valid checksums", "[sim][gnss]") {
  Scenario sc;
  sc.duration_s = 5.0;
  const Trajectory traj(sc);
  const auto fixes = generateGnss(sc, traj);
  const std::string s = nmeaForFix(fixes[3], Vec3<double>(0.3, 0.4, 0));
  std::istringstream is(s);
  std::string line;
  int n = 0;
  while (std::getline(is, line)) {
    REQUIRE(line.back() == '\r');
    line.pop_back();
    REQUIRE(line[0] == '$');
    const auto star = line.find('*');
    std::uint8_t cs = 0;
    for (std::size_t i = 1; i < star; ++i) cs ^= static_cast<std::uint8_t>(line[i]);
    CHECK(std::stoi(line.substr(star + 1), nullptr, 16) == cs);
    if (line.rfind("$GPGGA", 0) == 0) {
      std::vector<std::string> f;
      std::stringstream ss(line.substr(0, star));
      std::string t;
      while (std::getline(ss, t, ',')) f.push_back(t);
      const double lat = (std::stod(f[2].substr(0, 2)) + std::stod(f[2].substr(2)) / 60.0) * (f[3] == "S" ? -1 : 1);
      const double lon = (std::stod(f[4].substr(0, 3)) + std::stod(f[4].substr(3)) / 60.0) * (f[5] == "W" ? -1 : 1);
      CHECK(lat == Approx(fixes[3].fix.lat_deg).margin(1e-8));
      CHECK(lon == Approx(fixes[3].fix.lon_deg).margin(1e-8));
      CHECK(std::stod(f[9]) + std::stod(f[11]) == Approx(fixes[3].fix.h_ellipsoid_m).margin(1e-4));
      CHECK(f[6] == "2");
    }
    ++n;
  }
  CHECK(n == 3);  // GGA, RMC, GST
  // the classic GGA example sentence and its checksum
  CHECK(nmeaSentence("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,") ==
        "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n");
}

TEST_CASE("scenario keys: files, overrides, errors naming the key", "[sim][scenario]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "furrow_sim_scenario_test";
  fs::create_directories(dir);
  {
    std::ofstream(dir / "ok.yaml") << "name: t\nduration_s: 12.5\ngnss:\n  sigma_m: 1.5\n  lever_arm_m: [0, 0, 1]\n";
    const Scenario s = loadScenario((dir / "ok.yaml").string());
    CHECK(s.duration_s == 12.5);
    CHECK(s.gnss.sigma_m == 1.5);
    CHECK(s.gnss.lever_arm_m[2] == 1.0);
    CHECK(s.camera.fx == 347.656);
  }
  auto message = [&](const std::string& text) {
    std::ofstream(dir / "bad.yaml") << text;
    try {
      loadScenario((dir / "bad.yaml").string());
    } catch (const InvalidInput& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK_THAT(message("gnss:\n  sigma_m: 1\n  sigmaa_m: 2\n"),
             Catch::Contains("gnss.sigmaa_m") && Catch::Contains("line 3"));
  CHECK_THAT(message("camera:\n  width: wide\n"), Catch::Contains("camera.width") && Catch::Contains("line 2"));
  CHECK_THAT(message("camera:\n  width: 3.5\n"), Catch::Contains("camera.width"));
  CHECK_THAT(message("gnss:\n  lever_arm_m: [1, 2]\n"), Catch::Contains("gnss.lever_arm_m"));
  CHECK_THAT(message("imu:\n  noise: maybe\n"), Catch::Contains("imu.noise"));
  CHECK_THAT(message("gnss:\n  sigma_m: .nan\n"), Catch::Contains("gnss.sigma_m"));
  CHECK_THAT(message("motion:\n  speed_mps: -1\n"), Catch::Contains("motion.speed_mps"));
  Scenario s;
  applyOverride(s, "gnss.sigma_m=1.0");
  CHECK(s.gnss.sigma_m == 1.0);
  applyOverride(s, "field.edge=fence");
  CHECK(s.field.edge == "fence");
  CHECK_THROWS_WITH(applyOverride(s, "gnss.sigma=1"), Catch::Contains("gnss.sigma"));
  CHECK_THROWS_WITH(applyOverride(s, "imu.rate_hz=fast"), Catch::Contains("imu.rate_hz"));
  CHECK_THROWS_AS(applyOverride(s, "novalue"), InvalidInput);
  CHECK_THROWS_AS(loadScenario((dir / "missing.yaml").string()), InvalidInput);
  // the help lists every key with its unit and default
  const std::string help = scenarioHelp();
  Scenario d;
  for (const auto& k : scenarioKeys(d)) CHECK_THAT(help, Catch::Contains("  " + k.name + " "));
  CHECK_THAT(help, Catch::Contains("[rad/s/sqrt(Hz)]") && Catch::Contains("default: 0.52"));
  // the resolved scenario YAML reads back to the same values
  std::ofstream(dir / "round.yaml") << scenarioToYaml(s);
  const Scenario r = loadScenario((dir / "round.yaml").string());
  CHECK(scenarioToYaml(r) == scenarioToYaml(s));
  fs::remove_all(dir);
}

TEST_CASE("the shipped scenarios load, validate and can be driven", "[sim][scenario]") {
  namespace fs = std::filesystem;
  int n = 0;
  for (const auto& e : fs::directory_iterator(fs::path(FURROW_SOURCE_DIR) / "configs" / "sim")) {
    if (e.path().extension() != ".yaml") continue;
    INFO(e.path());
    const Scenario s = loadScenario(e.path().string());
    CHECK_NOTHROW(s.validate());
    const Trajectory traj(s);
    CHECK(traj.sample(s.duration_s).p_W.allFinite());
    ++n;
  }
  CHECK(n >= 9);
}
