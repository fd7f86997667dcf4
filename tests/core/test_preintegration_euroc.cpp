// IMU preintegration on real data: EuRoC MAV V1_01_easy, the whole flight's ADIS16448 IMU at
// 200 Hz against the ground-truth states at camera rate (20 Hz). With the ground-truth biases,
// every 0.5 s window's preintegrated deltas carry the ground-truth state i to state j; the errors
// are compared with what the sensor's noise densities predict.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "furrow/imu/preintegration.hpp"

using namespace furrow;
using furrow::imu::ImuNoise;
using furrow::imu::ImuPreintegration;
using furrow::imu::ImuSample;

namespace {

const std::string kDir = std::string(FURROW_SHARED_DATA_DIR "/euroc_v101_micro/mav0");

// Rows of a numeric EuRoC csv (comment lines starting with '#' skipped); the first column is an
// integer time stamp [ns], the rest doubles. Throws with the path on a missing or malformed file.
struct CsvRow {
  TimeNs t_ns;
  std::vector<double> v;
};
std::vector<CsvRow> readCsv(const std::string& path, std::size_t columns) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error("EuRoC data missing: cannot open " + path +
                             " (expected in FURROW_SHARED_DATA_DIR, see /work/shared/data/README.md)");
  }
  std::vector<CsvRow> rows;
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    CsvRow r;
    if (!(ss >> r.t_ns)) throw std::runtime_error(path + ":" + std::to_string(line_no) + ": bad time stamp");
    double x;
    while (ss >> x) r.v.push_back(x);
    if (r.v.size() != columns - 1) {
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": expected " +
                               std::to_string(columns) + " columns");
    }
    rows.push_back(std::move(r));
  }
  return rows;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const std::size_t lo = std::size_t(std::floor(pos)), hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - double(lo)) * (v[hi] - v[lo]);
}

}  // namespace

TEST_CASE("EuRoC V1_01: preintegration over 0.5 s windows matches the ground truth", "[imu][euroc][real-data]") {
  // IMU: t, w_x, w_y, w_z [rad/s], a_x, a_y, a_z [m/s²] (frame S = body).
  const auto imu_rows = readCsv(kDir + "/imu0/data.csv", 7);
  // Ground truth: t, p [m], q_W_B (w x y z), v_W [m/s], b_g [rad/s], b_a [m/s²].
  const auto gt_rows = readCsv(kDir + "/state_groundtruth_estimate0/groundtruth_at_camera_rate.csv", 17);
  REQUIRE(imu_rows.size() > 29000);
  REQUIRE(gt_rows.size() > 2800);

  std::vector<ImuSample<double>> imu;
  imu.reserve(imu_rows.size());
  for (const auto& r : imu_rows) {
    imu.push_back(ImuSample<double>{r.t_ns, Vec3<double>(r.v[0], r.v[1], r.v[2]), Vec3<double>(r.v[3], r.v[4], r.v[5])});
  }
  auto gtState = [](const CsvRow& r) {
    NavStated s;
    s.t_ns = r.t_ns;
    const Eigen::Quaterniond q(r.v[3], r.v[4], r.v[5], r.v[6]);
    s.T_W_B = SE3d(q, Vec3<double>(r.v[0], r.v[1], r.v[2]));
    s.v_W = Vec3<double>(r.v[7], r.v[8], r.v[9]);
    s.b_g = Vec3<double>(r.v[10], r.v[11], r.v[12]);
    s.b_a = Vec3<double>(r.v[13], r.v[14], r.v[15]);
    return s;
  };

  const ImuNoise<double> noise = ImuNoise<double>::euroc();  // imu0/sensor.yaml
  const Vec3<double> gravity(0, 0, -9.81);
  // The yaml densities are static (Allan-variance) values; in flight unmodelled effects
  // (vibration, scale/misalignment, and here mostly the ground truth's own bias and attitude
  // errors: its accel bias moves by ~0.05 m/s² within seconds, ~10x what the random walk
  // allows) add errors that grow like Δt rather than √Δt. The customary remedy is to inflate
  // the densities (VINS-Mono's EuRoC configuration uses ~24x gyro, ~40x accel); the bounds
  // below use 10x, i.e. per-window 1-σ values sqrt(trace) of the 3x3 blocks of the covariance
  // computed with 10x the densities (covariance scales with the square: 100x).
  constexpr double kInflation = 10.0;

  struct Stats {
    std::vector<double> rot_deg, vel, pos;       // 3-D error norms
    std::vector<double> n_rot, n_vel, n_pos;     // the same / inflated 1-σ
    std::vector<double> s_rot_deg, s_vel, s_pos; // 1-σ from the yaml densities
  };
  auto run = [&](int stride, bool use_gt_bias) {
    Stats st;
    for (std::size_t i = 0; i + stride < gt_rows.size(); i += stride) {
      const NavStated si = gtState(gt_rows[i]);
      const NavStated sj = gtState(gt_rows[i + stride]);
      if (si.t_ns < imu.front().t_ns || sj.t_ns > imu.back().t_ns) continue;
      NavStated start = si;
      if (!use_gt_bias) start.b_g.setZero(), start.b_a.setZero();
      const auto pre =
          ImuPreintegration<double>::fromSamples(imu, si.t_ns, sj.t_ns, noise, start.b_g, start.b_a);
      const NavStated pj = pre.predict(start, gravity);
      const double er = pj.T_W_B.so3().minus(sj.T_W_B.so3()).norm() * 180.0 / M_PI;
      const double ev = (pj.v_W - sj.v_W).norm();
      const double ep = (pj.T_W_B.translation() - sj.T_W_B.translation()).norm();
      const Mat9<double>& P = pre.covariance();
      const double sr = std::sqrt(P.block<3, 3>(0, 0).trace()) * 180.0 / M_PI;
      const double sv = std::sqrt(P.block<3, 3>(3, 3).trace());
      const double sp = std::sqrt(P.block<3, 3>(6, 6).trace());
      st.rot_deg.push_back(er), st.vel.push_back(ev), st.pos.push_back(ep);
      st.s_rot_deg.push_back(sr), st.s_vel.push_back(sv), st.s_pos.push_back(sp);
      st.n_rot.push_back(er / (kInflation * sr));
      st.n_vel.push_back(ev / (kInflation * sv));
      st.n_pos.push_back(ep / (kInflation * sp));
    }
    return st;
  };

  const Stats st = run(10, true);  // 10 camera frames = 0.5 s, non-overlapping windows
  const std::size_t n = st.rot_deg.size();
  REQUIRE(n > 280);
  std::printf("EuRoC V1_01 preintegration with ground-truth biases, %zu windows of 0.5 s:\n", n);
  std::printf("  rotation [deg]: median %.4f  p95 %.4f  max %.4f   (yaml-density 1-sigma %.4f)\n",
              percentile(st.rot_deg, 0.5), percentile(st.rot_deg, 0.95), percentile(st.rot_deg, 1.0),
              percentile(st.s_rot_deg, 0.5));
  std::printf("  velocity [m/s]: median %.4f  p95 %.4f  max %.4f   (yaml-density 1-sigma %.4f)\n",
              percentile(st.vel, 0.5), percentile(st.vel, 0.95), percentile(st.vel, 1.0),
              percentile(st.s_vel, 0.5));
  std::printf("  position [m]  : median %.4f  p95 %.4f  max %.4f   (yaml-density 1-sigma %.4f)\n",
              percentile(st.pos, 0.5), percentile(st.pos, 0.95), percentile(st.pos, 1.0),
              percentile(st.s_pos, 0.5));
  std::printf("  errors / (%.0fx-density 1-sigma): p95 rot %.2f vel %.2f pos %.2f, max rot %.2f vel %.2f pos %.2f\n",
              kInflation, percentile(st.n_rot, 0.95), percentile(st.n_vel, 0.95), percentile(st.n_pos, 0.95),
              percentile(st.n_rot, 1.0), percentile(st.n_vel, 1.0), percentile(st.n_pos, 1.0));
  for (int stride : {5, 20}) {
    const Stats o = run(stride, true);
    std::printf("  window %.2f s: median rot %.4f deg, vel %.4f m/s, pos %.4f m\n", stride * 0.05,
                percentile(o.rot_deg, 0.5), percentile(o.vel, 0.5), percentile(o.pos, 0.5));
  }

  // For a 3-D Gaussian error the norm / sqrt(trace) has p95 ≈ 1.6 and, over ~290 windows, a
  // maximum ≈ 2.5; the bounds 2.0 and 3.0 add a 25 % margin.
  CHECK(percentile(st.n_rot, 0.95) < 2.0);
  CHECK(percentile(st.n_vel, 0.95) < 2.0);
  CHECK(percentile(st.n_pos, 0.95) < 2.0);
  CHECK(percentile(st.n_rot, 1.0) < 3.0);
  CHECK(percentile(st.n_vel, 1.0) < 3.0);
  CHECK(percentile(st.n_pos, 1.0) < 3.0);

  // The comparison discriminates: ignoring the biases (gyro bias ≈ 0.08 rad/s) breaks it.
  const Stats nb = run(10, false);
  std::printf("  without biases: median rot %.3f deg, vel %.3f m/s, pos %.3f m\n", percentile(nb.rot_deg, 0.5),
              percentile(nb.vel, 0.5), percentile(nb.pos, 0.5));
  CHECK(percentile(nb.n_rot, 0.5) > 3.0);
  CHECK(percentile(nb.n_vel, 0.5) > 1.0);
}
