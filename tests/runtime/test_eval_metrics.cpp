// APE/RPE against evo's stored statistics on real data (KITTI 00, ORB-SLAM2), plus synthetic
// checks of association, every alignment mode, the RPE pair selection and the statistics, and of
// the recovery after an outage.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <regex>
#include <sstream>

#include "furrow/common/error.hpp"
#include "furrow/eval/metrics.hpp"

using namespace furrow;
using namespace furrow::eval;

namespace {

const std::string kEvo = std::string(FURROW_SHARED_DATA_DIR "/evo/");

/// The "key": number pairs of a flat JSON object.
std::map<std::string, double> readFlatJson(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  std::map<std::string, double> out;
  const std::regex kv("\"([a-z_]+)\"\\s*:\\s*([-+0-9.eE]+)");
  for (auto it = std::sregex_iterator(s.begin(), s.end(), kv); it != std::sregex_iterator(); ++it)
    out[(*it)[1].str()] = std::stod((*it)[2].str());
  return out;
}

void checkAgainstEvo(const ErrorStats& s, const std::string& json) {
  const auto ref = readFlatJson(json);
  const std::map<std::string, double> got{{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.std},
                                          {"min", s.min},   {"max", s.max},   {"sse", s.sse}};
  REQUIRE(ref.size() == 7);
  for (const auto& [k, v] : got) {
    INFO(k << ": furrow " << v << " evo " << ref.at(k));
    CHECK(std::abs(v - ref.at(k)) <= 1e-6 * std::abs(ref.at(k)));
  }
}

Trajectory line(int n, double step_m, double dt_s, double t0 = 0.0) {
  Trajectory t;
  t.source = "line";
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.block<3, 3>(0, 0) = Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.block<3, 1>(0, 3) = Eigen::Vector3d(step_m * i, 0.3 * std::sin(0.2 * i), 0.1 * std::cos(0.3 * i));
    t.poses.push_back(T);
    t.t_s.push_back(t0 + dt_s * i);
  }
  return t;
}

Trajectory transformed(const Trajectory& in, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double s) {
  Trajectory out = in;
  for (auto& T : out.poses) {
    T.block<3, 1>(0, 3) = s * (R * T.block<3, 1>(0, 3)) + t;
    T.block<3, 3>(0, 0) = R * T.block<3, 3>(0, 0);
  }
  return out;
}

}  // namespace

TEST_CASE("APE SE(3) and RPE 10 m match evo on KITTI 00 (ORB-SLAM2)", "[eval][evo]") {
  const Trajectory gt = readTrajectory(kEvo + "KITTI_00_gt.txt", Format::kKitti);
  const Trajectory orb = readTrajectory(kEvo + "KITTI_00_ORB.txt", Format::kKitti);
  REQUIRE(gt.size() == 4541);
  ApeOptions ape;
  ape.align = AlignMode::kSe3;
  const ApeResult a = computeApe(gt, orb, ape);
  CHECK(a.stats.n == 4541);
  CHECK(a.align.scale == 1.0);
  CHECK(std::abs(a.align.R.determinant() - 1.0) < 1e-12);
  checkAgainstEvo(a.stats, kEvo + "KITTI_00_ORB.ape_se3.stats.json");

  RpeOptions rpe;
  rpe.delta = 10.0;
  rpe.unit = DeltaUnit::kMeters;
  const RpeResult r = computeRpe(gt, orb, rpe);
  CHECK(r.align.mode == AlignMode::kNone);
  checkAgainstEvo(r.stats, kEvo + "KITTI_00_ORB.rpe_10m.stats.json");
  // Pairs are consecutive and each spans at least 10 m of the estimate's path.
  for (std::size_t k = 1; k < r.pairs.size(); ++k) CHECK(r.pairs[k].first == r.pairs[k - 1].second);
  const auto& [i, j] = r.pairs.front();
  double path = 0;
  for (std::size_t m = i + 1; m <= j; ++m)
    path += (orb.position(m) - orb.position(m - 1)).norm();
  CHECK(path >= 10.0);

  // Sim(3) on the same data: scale near one, and never worse than SE(3) (a superset model).
  ape.align = AlignMode::kSim3;
  const ApeResult s = computeApe(gt, orb, ape);
  CHECK(s.align.scale == Approx(1.0).margin(0.05));
  CHECK(s.stats.rmse <= a.stats.rmse + 1e-12);
}

TEST_CASE("alignment modes recover known transforms", "[eval][align]") {
  const Trajectory ref = line(60, 0.5, 0.1);
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d R3 = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(-1.2, Eigen::Vector3d::UnitZ())).toRotationMatrix();
  const Eigen::Vector3d t(4, -2, 1);
  ApeOptions opt;
  // The estimate lives in a frame rotated by R⁻¹: est = R⁻¹ (ref - t) etc.
  auto estFor = [&](const Eigen::Matrix3d& R, double s) {
    return transformed(ref, R.transpose(), -R.transpose() * t / s, 1.0 / s);
  };
  for (const auto mode : {AlignMode::kSe3, AlignMode::kSim3, AlignMode::kPosYaw, AlignMode::kOrigin}) {
    opt.align = mode;
    const Eigen::Matrix3d& R = mode == AlignMode::kPosYaw ? Rz : R3;
    const double s = mode == AlignMode::kSim3 ? 2.5 : 1.0;
    const ApeResult r = computeApe(ref, estFor(R, s), opt);
    INFO(toString(mode));
    CHECK(r.stats.max < 1e-9);
    CHECK((r.align.R - R).norm() < 1e-9);
    CHECK(r.align.scale == Approx(s));
    opt.relation = Relation::kRotationDeg;
    CHECK(computeApe(ref, estFor(R, s), opt).stats.max < 1e-6);
    opt.relation = Relation::kTranslation;
  }
  // No alignment: the error is the offset itself.
  opt.align = AlignMode::kNone;
  Trajectory shifted = transformed(ref, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0.5, 0), 1.0);
  const ApeResult n = computeApe(ref, shifted, opt);
  CHECK(n.stats.min == Approx(0.5));
  CHECK(n.stats.max == Approx(0.5));
  CHECK(n.stats.std == Approx(0.0).margin(1e-12));
  // Rotation APE: a constant body rotation of 5 degrees is reported as 5 degrees.
  Trajectory rotated = ref;
  for (auto& T : rotated.poses)
    T.block<3, 3>(0, 0) = T.block<3, 3>(0, 0) * Eigen::AngleAxisd(5.0 * M_PI / 180, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  opt.relation = Relation::kRotationDeg;
  const ApeResult rot = computeApe(ref, rotated, opt);
  CHECK(rot.stats.mean == Approx(5.0));
  // posyaw refuses degenerate input and position-only data cannot give rotation APE.
  Trajectory pos_only = ref;
  pos_only.has_orientation = false;
  CHECK_THROWS_AS(computeApe(ref, pos_only, opt), InvalidInput);
  opt.relation = Relation::kTranslation;
  opt.align = AlignMode::kSe3;
  Trajectory collinear = ref;
  for (std::size_t i = 0; i < collinear.size(); ++i) collinear.poses[i].block<3, 1>(0, 3) = Eigen::Vector3d(double(i), 0, 0);
  CHECK_THROWS_WITH(computeApe(ref, collinear, opt), Catch::Contains("collinear"));
  // Alignment on the first N poses only.
  opt.n_align = 10;
  const ApeResult first = computeApe(ref, estFor(R3, 1.0), opt);
  CHECK(first.align.n_used == 10);
  CHECK(first.stats.max < 1e-9);
}

TEST_CASE("association by time stamp with offset and max difference", "[eval][assoc]") {
  const Trajectory ref = line(100, 0.5, 0.1, 1000.0);
  // Estimate at 30 Hz-ish stamps shifted by 0.25 s, subset of the time span.
  Trajectory est = line(40, 0.5, 0.1, 1000.25 + 0.002);
  Matches m = associate(ref, est, 0.01, -0.25);
  CHECK(m.size() == 40);
  CHECK(m.ref.front() == 0);
  CHECK(m.est.front() == 0);
  CHECK(m.ref.back() == 39);
  // Without the offset nothing is within 10 ms (the nearest reference stamps are 48 ms away).
  CHECK_THROWS_WITH(associate(ref, est, 0.01, 0.0), Catch::Contains("within"));
  // A larger tolerance accepts the nearest neighbours, each reference pose used once.
  m = associate(ref, est, 0.06, 0.0);
  CHECK(m.size() == 40);
  for (std::size_t k = 1; k < m.size(); ++k) CHECK(m.ref[k] > m.ref[k - 1]);
  // Index matching without stamps needs equal sizes.
  Trajectory a = ref, b = est;
  a.has_stamps = false;
  CHECK_THROWS_WITH(associate(a, b, 0.01), Catch::Contains("matched by index"));
  b = ref;
  b.has_stamps = false;
  CHECK(associate(a, b, 0.01).size() == 100);
}

TEST_CASE("RPE pair selection and statistics", "[eval][rpe]") {
  std::vector<Eigen::Matrix4d> poses;
  for (int i = 0; i < 11; ++i) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T(0, 3) = i;
    poses.push_back(T);
  }
  // Path: 1 m per pose. First pick where the path reaches 3 m (pose 3), then every 3 m.
  auto p = selectPairs(poses, 3.0, DeltaUnit::kMeters, false);
  REQUIRE(p.size() == 2);
  CHECK(p[0] == std::make_pair<std::size_t, std::size_t>(3, 6));
  CHECK(p[1] == std::make_pair<std::size_t, std::size_t>(6, 9));
  p = selectPairs(poses, 4.0, DeltaUnit::kFrames, false);
  REQUIRE(p.size() == 2);
  CHECK(p[1] == std::make_pair<std::size_t, std::size_t>(4, 8));
  CHECK(selectPairs(poses, 4.0, DeltaUnit::kFrames, true).size() == 7);
  CHECK_THROWS_AS(selectPairs(poses, 50.0, DeltaUnit::kMeters, false), InvalidInput);
  CHECK_THROWS_AS(selectPairs(poses, 1.5, DeltaUnit::kFrames, false), InvalidInput);
  CHECK_THROWS_AS(selectPairs(poses, -1.0, DeltaUnit::kMeters, false), InvalidInput);

  // RPE of an estimate with a constant scale error of 10 %: every 1-frame relative translation
  // of 1 m is off by 0.1 m.
  Trajectory ref, est;
  ref.poses = poses;
  est.poses = poses;
  for (auto& T : est.poses) T(0, 3) *= 1.1;
  ref.has_stamps = est.has_stamps = false;
  ref.t_s.resize(11);
  est.t_s.resize(11);
  RpeOptions opt;
  opt.delta = 1;
  const RpeResult r = computeRpe(ref, est, opt);
  CHECK(r.stats.n == 10);
  CHECK(r.stats.mean == Approx(0.1));
  CHECK(r.stats.std == Approx(0.0).margin(1e-12));

  const ErrorStats s = computeStats({3.0, 1.0, 4.0, 2.0});
  CHECK(s.median == 2.5);
  CHECK(s.mean == 2.5);
  CHECK(s.min == 1.0);
  CHECK(s.max == 4.0);
  CHECK(s.sse == 30.0);
  CHECK(s.rmse == Approx(std::sqrt(7.5)));
  CHECK(s.std == Approx(std::sqrt(1.25)));  // population std, as numpy/evo
  CHECK(computeStats({2.0, 9.0, 1.0}).median == 2.0);
  CHECK_THROWS_AS(computeStats({}), InvalidInput);
}

TEST_CASE("recovery after an outage: level, bound, hold, peak", "[eval][recovery]") {
  // 10 Hz poses over 100 s; error 0.05 m before the outage [40, 60), rising to 0.25 m at its end,
  // then 0.05 + 0.2 exp(-(t - 60) / 2): within the bound 1.25 * 0.05 + 0.02 = 0.0825 from
  // t - 60 = 2 ln(0.2 / 0.0325) = 3.634 s, i.e. from the pose at 63.7 s.
  std::vector<double> t, e;
  for (int i = 0; i <= 1000; ++i) {
    const double ti = 0.1 * i;
    t.push_back(ti);
    e.push_back(ti < 40 ? 0.05 : ti < 60 ? 0.05 + 0.2 * (ti - 40) / 20 : 0.05 + 0.2 * std::exp(-(ti - 60) / 2));
  }
  auto rec = computeRecovery(t, e, {{40.0, 60.0}});
  REQUIRE(rec.size() == 1);
  CHECK(rec[0].level_m == Approx(0.05));
  CHECK(rec[0].bound_m == Approx(0.0825));
  CHECK(rec[0].end_error_m == Approx(0.25));
  CHECK(rec[0].peak_m == Approx(0.25));
  REQUIRE(rec[0].recovery_s);
  CHECK(*rec[0].recovery_s == Approx(3.7).margin(1e-9));

  // One pose above the bound inside the hold span restarts it after that pose.
  e[660] = 1.0;  // t = 66.0
  rec = computeRecovery(t, e, {{40.0, 60.0}});
  REQUIRE(rec[0].recovery_s);
  CHECK(*rec[0].recovery_s == Approx(6.1).margin(1e-9));
  CHECK(rec[0].peak_m == Approx(1.0));
  // A NaN error counts as above the bound, and is left out of the peak.
  e[660] = std::numeric_limits<double>::quiet_NaN();
  rec = computeRecovery(t, e, {{40.0, 60.0}});
  REQUIRE(rec[0].recovery_s);
  CHECK(*rec[0].recovery_s == Approx(6.1).margin(1e-9));
  CHECK(rec[0].peak_m == Approx(0.25));
  e[660] = 0.05;

  // The run ends before the error has held within the bound for 5 s: none, peak to the end.
  const std::vector<double> t_short(t.begin(), t.begin() + 680), e_short(e.begin(), e.begin() + 680);
  rec = computeRecovery(t_short, e_short, {{40.0, 60.0}});
  CHECK_FALSE(rec[0].recovery_s);
  CHECK(rec[0].peak_m == Approx(0.25));
  // A wider margin: within the bound at the first pose after the outage.
  RecoveryOptions wide;
  wide.abs_m = 0.3;
  rec = computeRecovery(t, e, {{40.0, 60.0}}, wide);
  REQUIRE(rec[0].recovery_s);
  CHECK(*rec[0].recovery_s == 0.0);
  // Two outages, each with its own level.
  rec = computeRecovery(t, e, {{20.0, 30.0}, {40.0, 60.0}});
  REQUIRE(rec.size() == 2);
  REQUIRE(rec[0].recovery_s);
  REQUIRE(rec[1].recovery_s);
  CHECK(*rec[0].recovery_s == 0.0);
  CHECK(rec[0].peak_m == Approx(0.05));
  CHECK(*rec[1].recovery_s == Approx(3.7).margin(1e-9));
  // Asked to, outages that cannot be measured are reported as such and the others measured.
  RecoveryOptions skip;
  skip.skip_unmeasurable = true;
  rec = computeRecovery(t, e, {{-5.0, 10.0}, {40.0, 60.0}, {90.0, 120.0}}, skip);
  REQUIRE(rec.size() == 3);
  CHECK(rec[0].skipped == "no pose in the span before it");
  CHECK_FALSE(rec[0].recovery_s);
  CHECK(std::isnan(rec[0].peak_m));
  CHECK(rec[1].skipped.empty());
  REQUIRE(rec[1].recovery_s);
  CHECK(*rec[1].recovery_s == Approx(3.7).margin(1e-9));
  CHECK(rec[2].skipped == "no pose after it");

  // Bad outages and options are errors naming the problem.
  CHECK_THROWS_WITH(computeRecovery(t, e, {{60.0, 40.0}}), Catch::Contains("empty or reversed"));
  CHECK_THROWS_WITH(computeRecovery(t, e, {{-5.0, 10.0}}), Catch::Contains("no pose in the span before"));
  CHECK_THROWS_WITH(computeRecovery(t, e, {{90.0, 120.0}}), Catch::Contains("no pose after"));
  CHECK_THROWS_AS(computeRecovery(t, e, {{40.0, std::numeric_limits<double>::quiet_NaN()}}), InvalidInput);
  RecoveryOptions bad;
  bad.hold_s = 0;
  CHECK_THROWS_AS(computeRecovery(t, e, {{40.0, 60.0}}, bad), InvalidInput);
  bad = {};
  bad.rel = -1;
  CHECK_THROWS_AS(computeRecovery(t, e, {{40.0, 60.0}}, bad), InvalidInput);
  CHECK_THROWS_AS(computeRecovery(t, std::vector<double>(3, 0.0), {{40.0, 60.0}}), InvalidInput);
}

TEST_CASE("sensor gaps from stamps", "[eval][recovery]") {
  const auto g = findGaps({0.0, 0.2, 0.4, 10.4, 10.6, 30.6, 30.8}, 5.0);
  REQUIRE(g.size() == 2);
  CHECK(g[0] == std::pair<double, double>{0.4, 10.4});
  CHECK(g[1] == std::pair<double, double>{10.6, 30.6});
  CHECK(findGaps({0.0, 1.0, 2.0}, 5.0).empty());
  CHECK(findGaps({}, 5.0).empty());
  CHECK_THROWS_AS(findGaps({0.0, 2.0, 1.0}, 5.0), TimeOrderError);
  CHECK_THROWS_AS(findGaps({0.0, 1.0}, 0.0), InvalidInput);
}
