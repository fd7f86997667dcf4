// The loosely-coupled GNSS baseline (slam::LooseFusion) on a synthetic field run: straight rows
// joined by U-turns, a VIO whose yaw and position drift grow with the distance travelled (no
// scale drift, roll/pitch exact), GNSS at the antenna with σ = 0.5 m. Checks: the fused error is
// far below the VIO's (even after the VIO's best rigid alignment to the truth) and below the
// raw GNSS error; outliers and a dropout; a VIO reset (two segments, two world frames); the
// association modes measured against each other; bad fixes refused without touching the result.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "furrow/gnss/alignment.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/slam/loose_fusion.hpp"

using namespace furrow;
using slam::FixStatus;
using slam::FusedPose;
using slam::LooseFusion;
using slam::LooseFusionOptions;

namespace {

constexpr double kSpeed = 1.5;       // m/s
constexpr double kRow = 40.0;        // m
constexpr double kRadius = 1.5;      // U-turn radius [m] (rows 3 m apart)
constexpr int kRows = 6;
const Vec3<double> kLever(0.2, 0.0, 1.0);  // antenna in the body [m]
const gnss::Geodetic kOrigin{-33.0, -60.9, 20.0};

// Truth body pose in our ENU frame (anchored at kOrigin) at path length s [m].
SE3d truthAt(double s) {
  const double turn = M_PI * kRadius;
  const double period = kRow + turn;
  const int k = std::min(kRows - 1, static_cast<int>(s / period));
  double u = s - k * period;
  const double y0 = 2 * kRadius * k;
  const bool east = k % 2 == 0;
  double x, y, yaw;
  if (u <= kRow || k == kRows - 1) {
    u = std::min(u, kRow + turn);
    x = east ? u : kRow - u;
    y = y0;
    yaw = east ? 0.0 : M_PI;
  } else {
    const double a = (u - kRow) / kRadius;  // turn angle
    const double cx = east ? kRow : 0.0, cy = y0 + kRadius;
    if (east) {  // left turn around (kRow, y0 + r)
      x = cx + kRadius * std::sin(a), y = cy - kRadius * std::cos(a), yaw = a;
    } else {  // right turn around (0, y0 + r)
      x = cx - kRadius * std::sin(a), y = cy - kRadius * std::cos(a), yaw = M_PI - a;
    }
  }
  const double z = 0.3 * std::sin(0.05 * s);
  return SE3d(SO3<double>::exp(Vec3<double>(0, 0, yaw)), Vec3<double>(x, y, z));
}
double totalLength() { return kRows * kRow + (kRows - 1) * M_PI * kRadius; }

struct Scenario {
  double vio_rate_hz = 10, gnss_rate_hz = 2;
  double gnss_offset_s = 0.05;  // fix stamps between VIO frames
  double sigma_m = 0.5;
  double yaw_bias_rad_per_m = 1.5e-3, yaw_walk_rad_per_sqrt_m = 1e-3, pos_walk_m_per_sqrt_m = 0.02;
  double outlier_rate = 0;
  double jump_m = 0;  // one fix (the first after 50 s) this far off, east
  double dropout_begin_s = -1, dropout_end_s = -1;
  double reset_at_s = -1;  // VIO reset: a new map id and a new world frame from here
  unsigned seed = 7;
};

struct Run {
  std::vector<TimeNs> t;
  std::vector<SE3d> truth, vio;
  std::vector<int> map;
  std::vector<gnss::Fix> fixes;
  std::vector<bool> outlier;
  double gnss_rms_m = 0;  // raw error of the antenna fixes against the truth
};

Run simulate(const Scenario& sc) {
  std::mt19937 rng(sc.seed);
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Run run;
  const double duration = totalLength() / kSpeed;
  const gnss::LocalEnu enu(kOrigin);
  SE3d T_W_E(SO3<double>::exp(Vec3<double>(0, 0, 0.7)), Vec3<double>(10, -5, 2));
  SE3d vio;
  const int n = static_cast<int>(duration * sc.vio_rate_hz);
  for (int k = 0; k < n; ++k) {
    const double t = k / sc.vio_rate_hz;
    const SE3d truth = truthAt(kSpeed * t);
    int map = 0;
    if (sc.reset_at_s >= 0 && t >= sc.reset_at_s) map = 1;
    if (k == 0 || (map != run.map.back())) {
      if (map == 1) T_W_E = SE3d(SO3<double>::exp(Vec3<double>(0, 0, -2.0)), Vec3<double>(-30, 4, -1));
      vio = T_W_E * truth;
    } else {
      const SE3d dT = run.truth.back().inverse() * truth;
      const double d = dT.translation().norm();
      const double dyaw = sc.yaw_bias_rad_per_m * d + sc.yaw_walk_rad_per_sqrt_m * std::sqrt(d) * N(rng);
      const Vec3<double> dp = sc.pos_walk_m_per_sqrt_m * std::sqrt(d) * Vec3<double>(N(rng), N(rng), 0.3 * N(rng));
      vio = vio * dT * SE3d(SO3<double>::exp(Vec3<double>(0, 0, dyaw)), dp);
    }
    run.t.push_back(static_cast<TimeNs>(std::llround(t * 1e9)));
    run.truth.push_back(truth);
    run.vio.push_back(vio);
    run.map.push_back(map);
  }
  double se = 0;
  int ne = 0;
  for (double t = sc.gnss_offset_s; t < duration; t += 1.0 / sc.gnss_rate_hz) {
    if (t >= sc.dropout_begin_s && t < sc.dropout_end_s) continue;
    const Vec3<double> p = truthAt(kSpeed * t) * kLever;
    Vec3<double> noise(sc.sigma_m * N(rng), sc.sigma_m * N(rng), sc.sigma_m * N(rng));
    bool out = U(rng) < sc.outlier_rate;
    if (sc.jump_m > 0 && t >= 50.0 && t < 50.0 + 1.0 / sc.gnss_rate_hz) noise.x() += sc.jump_m, out = true;
    if (out) {
      const double mag = 5.0 + 25.0 * U(rng), ang = 2 * M_PI * U(rng);
      noise += Vec3<double>(mag * std::cos(ang), mag * std::sin(ang), 0.3 * mag * (U(rng) - 0.5));
    }
    const gnss::Geodetic g = enu.toGeodetic(p + noise);
    gnss::Fix f;
    f.t_ns = static_cast<TimeNs>(std::llround(t * 1e9));
    f.lat_deg = g.lat_deg, f.lon_deg = g.lon_deg, f.h_ellipsoid_m = g.h_m;
    f.cov_enu_m2 = Mat3<double>::Identity() * sc.sigma_m * sc.sigma_m;
    f.quality = gnss::FixQuality::kSingle;
    f.satellites = 9;
    f.hdop = 0.9;
    run.fixes.push_back(f);
    run.outlier.push_back(out);
    se += noise.squaredNorm(), ++ne;
  }
  run.gnss_rms_m = std::sqrt(se / std::max(1, ne));
  return run;
}

struct Result {
  std::vector<FusedPose> traj;
  std::vector<std::optional<SE3d>> online;
  slam::LooseFusionStats stats;
  std::vector<double> err;  // body position error per VIO pose [m] (NaN when not in ENU)
  double rms_m = 0, online_rms_m = 0;
};

// Feeds VIO poses and fixes interleaved by time (each fix after the first VIO pose past its
// stamp, i.e. with the latency of a real receiver), then optimize().
Result fuse(const Run& run, const LooseFusionOptions& opt) {
  LooseFusion lf(opt);
  Result res;
  std::size_t j = 0;
  for (std::size_t k = 0; k < run.t.size(); ++k) {
    res.online.push_back(lf.addOdometry(run.t[k], run.vio[k], run.map[k]));
    while (j < run.fixes.size() && run.fixes[j].t_ns <= run.t[k]) REQUIRE(lf.addFix(run.fixes[j++]) == FixStatus::kAccepted);
  }
  lf.optimize();
  res.traj = lf.trajectory();
  res.stats = lf.stats();
  REQUIRE(res.traj.size() == run.t.size());
  const gnss::LocalEnu ours(kOrigin);
  double se = 0, so = 0;
  int n = 0, no = 0;
  for (std::size_t k = 0; k < run.t.size(); ++k) {
    CHECK(res.traj[k].t_ns == run.t[k]);
    if (!res.traj[k].in_enu) {
      res.err.push_back(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    const Vec3<double> p = ours.fromOther(lf.enu(), res.traj[k].T_E_B.translation());
    const double e = (p - run.truth[k].translation()).norm();
    res.err.push_back(e);
    se += e * e, ++n;
    if (res.online[k]) {
      const Vec3<double> q = ours.fromOther(lf.enu(), res.online[k]->translation());
      so += (q - run.truth[k].translation()).squaredNorm(), ++no;
    }
  }
  res.rms_m = std::sqrt(se / std::max(1, n));
  res.online_rms_m = std::sqrt(so / std::max(1, no));
  return res;
}

// RMS of the VIO positions after their best rigid (SE3) alignment with the truth, per map.
double vioRmsAligned(const Run& run) {
  double se = 0;
  int n = 0;
  for (int map = 0; map <= run.map.back(); ++map) {
    std::vector<Vec3<double>> p_truth, p_vio;
    for (std::size_t k = 0; k < run.t.size(); ++k)
      if (run.map[k] == map) p_truth.push_back(run.truth[k].translation()), p_vio.push_back(run.vio[k].translation());
    gnss::AlignmentConfig cfg;
    cfg.n_pairs = 0;
    const auto a = gnss::alignGnssToWorld(p_truth, p_vio, cfg);
    REQUIRE(a.ok);
    for (std::size_t i = 0; i < p_truth.size(); ++i) se += (a.T_W_A0 * p_truth[i] - p_vio[i]).squaredNorm(), ++n;
  }
  return std::sqrt(se / n);
}

LooseFusionOptions defaultOptions() {
  LooseFusionOptions o;
  o.t_B_A_m = kLever;
  return o;
}

}  // namespace

TEST_CASE("Loose fusion: rows and U-turns, drifting VIO, sigma 0.5 m GNSS", "[loose_fusion]") {
  const Scenario sc;
  const Run run = simulate(sc);
  const double vio_rms = vioRmsAligned(run);
  const Result r = fuse(run, defaultOptions());
  std::printf("[loose] clean: VIO (SE3-aligned) RMS %.3f m, raw GNSS RMS %.3f m, fused RMS %.3f m, online RMS %.3f m, "
              "nodes %d, solves %d, solve time total %.3f s max %.4f s, outliers flagged %lld of %lld\n",
              vio_rms, run.gnss_rms_m, r.rms_m, r.online_rms_m, r.stats.nodes, r.stats.solves, r.stats.solve_time_total_s,
              r.stats.solve_time_max_s, (long long)r.stats.fixes_outlier, (long long)r.stats.fixes_associated);
  // The VIO really drifts, the fused result is far below it and below the fixes themselves.
  CHECK(vio_rms > 1.0);
  CHECK(r.rms_m < 0.15 * vio_rms);
  CHECK(r.rms_m < 0.6 * run.gnss_rms_m);
  // Smoothing beats the online output; every fix was associated; the gate flags few clean fixes.
  CHECK(r.rms_m < r.online_rms_m);
  CHECK(r.stats.fixes_associated == static_cast<std::int64_t>(run.fixes.size()));
  CHECK(r.stats.fixes_outlier <= r.stats.fixes_associated / 50);
  CHECK(r.stats.aligned_segments == 1);
  // Online output exists once aligned (a few seconds in) and for every pose after.
  std::size_t first = 0;
  while (first < r.online.size() && !r.online[first]) ++first;
  CHECK(run.t[first] < 10'000'000'000LL);
  for (std::size_t k = first; k < r.online.size(); ++k) REQUIRE(r.online[k].has_value());
  // Bounded cost: every LM pass within the 0.5 s budget (plus one iteration's slack).
  CHECK(r.stats.solve_time_max_s < defaultOptions().max_time_s + 0.1);
}

TEST_CASE("Loose fusion: 5 % multipath outliers of 5-30 m, a 300 m jump and a 30 s dropout", "[loose_fusion]") {
  Scenario sc;
  sc.outlier_rate = 0.05;
  sc.jump_m = 300;
  sc.dropout_begin_s = 80, sc.dropout_end_s = 110;
  sc.seed = 11;
  const Run run = simulate(sc);
  const double vio_rms = vioRmsAligned(run);
  const Result r = fuse(run, defaultOptions());
  int injected = 0;
  for (bool o : run.outlier) injected += o;
  double max_drop = 0, max_after = 0;
  for (std::size_t k = 0; k < run.t.size(); ++k) {
    const double t = nsToSeconds(run.t[k]);
    if (t >= sc.dropout_begin_s && t < sc.dropout_end_s) max_drop = std::max(max_drop, r.err[k]);
    if (t >= sc.dropout_end_s + 10) max_after = std::max(max_after, r.err[k]);
  }
  std::printf("[loose] faults: VIO RMS %.3f m, raw GNSS RMS %.3f m (%d outliers injected), fused RMS %.3f m, "
              "flagged %lld, max error in the dropout %.3f m, max error from 10 s after it %.3f m\n",
              vio_rms, run.gnss_rms_m, injected, r.rms_m, (long long)r.stats.fixes_outlier, max_drop, max_after);
  CHECK(injected > 5);
  CHECK(r.rms_m < 0.5);
  CHECK(r.rms_m < 0.2 * run.gnss_rms_m);
  CHECK(r.rms_m < 0.15 * vio_rms);
  // The χ² gate finds the outliers (and not many more).
  CHECK(r.stats.fixes_outlier >= injected * 8 / 10);
  CHECK(r.stats.fixes_outlier <= injected + static_cast<int>(run.fixes.size()) / 50);
  // The chain carries the 30 s gap, and the error is back to normal after it.
  CHECK(max_drop < 2.0);
  CHECK(max_after < 1.2);
}

TEST_CASE("Loose fusion: the final windowed sweeps match one solve of the whole graph", "[loose_fusion]") {
  const Run run = simulate(Scenario{});
  LooseFusionOptions o = defaultOptions();
  o.optimize_every_n_fixes = 0;  // final optimisation only: the sweeps start from the alignment
  const Result windowed = fuse(run, o);
  o.final_window_nodes = 1000;  // one window over all (353) nodes
  o.max_iterations = 20;
  o.max_time_s = 60;
  const Result full = fuse(run, o);
  double se = 0, worst = 0;
  for (std::size_t k = 0; k < run.t.size(); ++k) {
    const double d = (windowed.traj[k].T_E_B.translation() - full.traj[k].T_E_B.translation()).norm();
    se += d * d, worst = std::max(worst, d);
  }
  const double rms_diff = std::sqrt(se / run.t.size());
  std::printf("[loose] final: windowed sweeps RMS %.4f m (%d passes), one full solve RMS %.4f m (%d passes), "
              "difference RMS %.4f m max %.4f m\n",
              windowed.rms_m, windowed.stats.solves, full.rms_m, full.stats.solves, rms_diff, worst);
  CHECK(windowed.rms_m < 0.6 * run.gnss_rms_m);
  CHECK(rms_diff < 0.02);
  CHECK(windowed.rms_m < full.rms_m + 0.01);
}

TEST_CASE("Loose fusion: a VIO reset starts a new segment with its own alignment", "[loose_fusion]") {
  Scenario sc;
  sc.reset_at_s = 90;
  const Run run = simulate(sc);
  const Result r = fuse(run, defaultOptions());
  CHECK(r.stats.segments == 2);
  CHECK(r.stats.aligned_segments == 2);
  double se[2] = {0, 0};
  int n[2] = {0, 0};
  std::size_t reset = 0;
  for (std::size_t k = 0; k < run.t.size(); ++k) {
    se[run.map[k]] += r.err[k] * r.err[k], ++n[run.map[k]];
    if (run.map[k] == 1 && reset == 0) reset = k;
    CHECK(r.traj[k].map_id == run.map[k]);
  }
  const double rms0 = std::sqrt(se[0] / n[0]), rms1 = std::sqrt(se[1] / n[1]);
  std::printf("[loose] reset: fused RMS before %.3f m, after %.3f m (raw GNSS %.3f m)\n", rms0, rms1, run.gnss_rms_m);
  CHECK(rms0 < 0.6 * run.gnss_rms_m);
  CHECK(rms1 < 0.6 * run.gnss_rms_m);
  // The new segment has no online output until it is aligned again (its W is a new frame).
  CHECK_FALSE(r.online[reset].has_value());
  CHECK(r.online.back().has_value());
}

TEST_CASE("Loose fusion: fix association, interpolated vs nearest VIO pose (measured)", "[loose_fusion]") {
  // Accurate fixes (σ 5 cm) stamped half-way between 10 Hz VIO frames: the nearest-pose
  // association carries 50 ms × 1.5 m/s = 7.5 cm of along-track error, interpolation none.
  Scenario sc;
  sc.sigma_m = 0.05;
  sc.gnss_rate_hz = 5;
  const Run run = simulate(sc);
  LooseFusionOptions o = defaultOptions();
  o.floor_sigma_h_m = 0.02, o.floor_sigma_v_m = 0.02;
  o.association = slam::FixAssociation::kInterpolate;
  const Result ri = fuse(run, o);
  o.association = slam::FixAssociation::kNearest;
  o.max_association_dt_s = 0.06;
  const Result rn = fuse(run, o);
  std::printf("[loose] association (sigma 5 cm, 5 Hz, stamps 50 ms off the frames): interpolate RMS %.4f m, nearest "
              "RMS %.4f m\n",
              ri.rms_m, rn.rms_m);
  CHECK(ri.rms_m < rn.rms_m);
  CHECK(ri.rms_m < 0.05);
  // With a 40 ms threshold no fix is within reach of a frame: all are discarded, nothing aligns.
  o.max_association_dt_s = 0.04;
  LooseFusion lf(o);
  for (std::size_t k = 0; k < 200; ++k) lf.addOdometry(run.t[k], run.vio[k]);
  for (const auto& f : run.fixes)
    if (f.t_ns < run.t[199]) CHECK(lf.addFix(f) == FixStatus::kAccepted);
  lf.optimize();
  CHECK(lf.stats().fixes_associated == 0);
  CHECK(lf.stats().rejected_no_pose > 0);
  CHECK_FALSE(lf.trajectory().front().in_enu);
}

TEST_CASE("Loose fusion: bad fixes are refused and leave the result untouched", "[loose_fusion]") {
  Scenario sc;
  const Run run = simulate(sc);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto runWith = [&](bool bad, std::vector<FixStatus>* statuses) {
    LooseFusionOptions o = defaultOptions();
    o.max_time_s = 1e3;  // no time budget: bit-identical results need iteration-bounded solves
    LooseFusion lf(o);
    std::size_t j = 0;
    for (std::size_t k = 0; k < 800; ++k) {
      lf.addOdometry(run.t[k], run.vio[k]);
      while (j < run.fixes.size() && run.fixes[j].t_ns <= run.t[k]) {
        const gnss::Fix& good = run.fixes[j++];
        if (bad && j % 10 == 3) {
          std::vector<gnss::Fix> b(9, good);
          b[0].lat_deg = nan;
          b[1].h_ellipsoid_m = std::numeric_limits<double>::infinity();
          b[2].cov_enu_m2.setZero();
          b[3].cov_enu_m2 = -Mat3<double>::Identity();
          b[4].cov_enu_m2(0, 1) = nan;
          b[5].quality = gnss::FixQuality::kNone;
          b[6].satellites = 2;
          b[7].hdop = 12;
          b[8].cov_enu_m2(0, 1) = 0.5;  // not symmetric
          for (auto& f : b) statuses->push_back(lf.addFix(f));
        }
        REQUIRE(lf.addFix(good) == FixStatus::kAccepted);
        if (bad && j % 10 == 3) {
          statuses->push_back(lf.addFix(good));  // the same stamp again
          gnss::Fix older = good;
          older.t_ns -= 100'000'000;
          statuses->push_back(lf.addFix(older));
        }
      }
    }
    lf.optimize();
    return lf.trajectory();
  };
  std::vector<FixStatus> st;
  const auto clean = runWith(false, nullptr);
  const auto dirty = runWith(true, &st);
  REQUIRE(st.size() % 11 == 0);
  REQUIRE(!st.empty());
  for (std::size_t i = 0; i < st.size(); i += 11) {
    CHECK(st[i + 0] == FixStatus::kRejectedInvalid);
    CHECK(st[i + 1] == FixStatus::kRejectedInvalid);
    CHECK(st[i + 2] == FixStatus::kRejectedCovariance);
    CHECK(st[i + 3] == FixStatus::kRejectedCovariance);
    CHECK(st[i + 4] == FixStatus::kRejectedCovariance);
    CHECK(st[i + 5] == FixStatus::kRejectedQuality);
    CHECK(st[i + 6] == FixStatus::kRejectedQuality);
    CHECK(st[i + 7] == FixStatus::kRejectedQuality);
    CHECK(st[i + 8] == FixStatus::kRejectedCovariance);
    CHECK(st[i + 9] == FixStatus::kRejectedTimeOrder);
    CHECK(st[i + 10] == FixStatus::kRejectedTimeOrder);
  }
  // Bit-identical output with and without the refused fixes.
  REQUIRE(clean.size() == dirty.size());
  for (std::size_t k = 0; k < clean.size(); ++k) {
    REQUIRE(clean[k].in_enu == dirty[k].in_enu);
    REQUIRE(clean[k].T_E_B.translation() == dirty[k].T_E_B.translation());
  }
  CHECK(clean.back().in_enu);
}

TEST_CASE("Loose fusion: bad VIO input and options throw", "[loose_fusion]") {
  LooseFusion lf;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(lf.addOdometry(0, SE3d(SO3<double>(), Vec3<double>(nan, 0, 0))), InvalidInput);
  CHECK_FALSE(lf.addOdometry(10, SE3d()).has_value());
  CHECK_THROWS_AS(lf.addOdometry(10, SE3d()), TimeOrderError);
  CHECK_THROWS_AS(lf.addOdometry(5, SE3d()), TimeOrderError);
  CHECK_THROWS_AS(lf.addOdometry(6, SE3d(), 3), TimeOrderError);  // also across a reset
  CHECK_THROWS_AS(lf.addOdometry(std::numeric_limits<TimeNs>::max(), SE3d()), InvalidInput);
  gnss::Fix far;
  far.quality = gnss::FixQuality::kSingle;
  far.t_ns = std::numeric_limits<TimeNs>::min();
  CHECK(lf.addFix(far) == FixStatus::kRejectedInvalid);
  LooseFusionOptions o;
  o.t_B_A_m.x() = nan;
  CHECK_THROWS_AS(LooseFusion(o), InvalidInput);
  o = {};
  o.rel_sigma_t0_m = 0;
  CHECK_THROWS_AS(LooseFusion(o), InvalidInput);
  o = {};
  o.window_nodes = 1;
  CHECK_THROWS_AS(LooseFusion(o), InvalidInput);
  o = {};
  o.node_spacing_s = -1;
  CHECK_THROWS_AS(LooseFusion(o), InvalidInput);
  o = {};
  o.max_association_dt_s = 1e30;
  CHECK_THROWS_AS(LooseFusion(o), InvalidInput);
  // No GNSS at all: the VIO comes out unchanged, flagged as not in ENU.
  LooseFusion none;
  none.addOdometry(0, SE3d(SO3<double>(), Vec3<double>(1, 2, 3)));
  none.addOdometry(100, SE3d(SO3<double>(), Vec3<double>(1.1, 2, 3)));
  none.optimize();
  const auto tr = none.trajectory();
  REQUIRE(tr.size() == 2);
  CHECK_FALSE(tr[1].in_enu);
  CHECK(tr[1].T_E_B.translation() == Vec3<double>(1.1, 2, 3));
  CHECK_FALSE(none.T_E_W(0).has_value());
  CHECK(std::string(slam::toString(FixStatus::kRejectedQuality)) == "receiver quality");
}
