// Fix ↔ keyframe association by time (nearest with threshold; propagated through a pose-at-time
// callable) and the A0 → W alignment (SE3 and 4-DoF) with its observability checks.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/gnss/alignment.hpp"
#include "furrow/gnss/association.hpp"
#include "numdiff.hpp"

using namespace furrow;
using namespace furrow::gnss;

namespace {
constexpr TimeNs kMs = 1'000'000;
}

TEST_CASE("nearest association: threshold, counts and dt statistics", "[gnss][association]") {
  const std::vector<TimeNs> kf{0, 100 * kMs, 200 * kMs, 300 * kMs};
  const std::vector<TimeNs> fx{10 * kMs, 140 * kMs, 195 * kMs, 260 * kMs, 330 * kMs, 900 * kMs};
  AssociationConfig cfg;
  cfg.max_dt_ns = 35 * kMs;
  const Association a = associateNearest(fx, kf, cfg);
  // 10 → kf0 (+10), 140 → outside (40 from kf1), 195 → kf2 (-5), 260 → outside (40),
  // 330 → kf3 (+30), 900 → outside.
  REQUIRE(a.links.size() == 3);
  CHECK(a.links[0].fix == 0);
  CHECK(a.links[0].keyframe == 0);
  CHECK(a.links[0].dt_ns == 10 * kMs);
  CHECK(a.links[1].keyframe == 2);
  CHECK(a.links[1].dt_ns == -5 * kMs);
  CHECK(a.links[2].keyframe == 3);
  CHECK(a.report.n_fixes == 6);
  CHECK(a.report.n_used == 3);
  CHECK(a.report.n_discarded == 3);
  CHECK(a.report.discarded(DiscardReason::kOutsideThreshold) == 3);
  CHECK(a.report.dt.min_s == Approx(-0.005));
  CHECK(a.report.dt.max_s == Approx(0.030));
  CHECK(a.report.dt.median_s == Approx(0.010));
  CHECK(a.report.dt.max_abs_s == Approx(0.030));
  CHECK(a.report.dt_s.size() == 3);
  CHECK(a.report.summary().find("used 3/6") != std::string::npos);
  // A tie is resolved towards the earlier keyframe.
  const std::vector<TimeNs> tie{50 * kMs};
  cfg.max_dt_ns = 50 * kMs;
  CHECK(associateNearest(tie, kf, cfg).links.at(0).keyframe == 0);
}

TEST_CASE("nearest association edge cases", "[gnss][association]") {
  const std::vector<TimeNs> kf{0, 100 * kMs, 200 * kMs};
  AssociationConfig cfg;
  cfg.max_dt_ns = 20 * kMs;
  SECTION("empty inputs") {
    const Association none = associateNearest(std::vector<TimeNs>{}, kf, cfg);
    CHECK(none.links.empty());
    CHECK(none.report.n_fixes == 0);
    CHECK(none.report.dt.max_abs_s == 0.0);
    const Association no_kf = associateNearest(std::vector<TimeNs>{1, 2}, std::vector<TimeNs>{}, cfg);
    CHECK(no_kf.links.empty());
    CHECK(no_kf.report.discarded(DiscardReason::kNoKeyframes) == 2);
  }
  SECTION("all outside the threshold") {
    const Association a = associateNearest(std::vector<TimeNs>{50 * kMs, 150 * kMs, 500 * kMs}, kf, cfg);
    CHECK(a.links.empty());
    CHECK(a.report.n_discarded == 3);
    CHECK(a.report.discarded(DiscardReason::kOutsideThreshold) == 3);
  }
  SECTION("duplicate stamps: the first is kept") {
    const Association a = associateNearest(std::vector<TimeNs>{5 * kMs, 5 * kMs, 105 * kMs}, kf, cfg);
    REQUIRE(a.links.size() == 2);
    CHECK(a.links[0].fix == 0);
    CHECK(a.report.discarded(DiscardReason::kDuplicateStamp) == 1);
    CHECK(a.discarded.at(0).first == 1);
  }
  SECTION("one fix per keyframe keeps the nearest") {
    const Association a = associateNearest(std::vector<TimeNs>{90 * kMs, 98 * kMs, 110 * kMs}, kf, cfg);
    REQUIRE(a.links.size() == 1);
    CHECK(a.links[0].fix == 1);
    CHECK(a.report.discarded(DiscardReason::kSuperseded) == 2);
    AssociationConfig all = cfg;
    all.one_fix_per_keyframe = false;
    CHECK(associateNearest(std::vector<TimeNs>{90 * kMs, 98 * kMs, 110 * kMs}, kf, all).links.size() == 3);
  }
  SECTION("unsorted input: rejected, or sorted with a warning") {
    const std::vector<TimeNs> unsorted{105 * kMs, 5 * kMs, 195 * kMs};
    CHECK_THROWS_AS(associateNearest(unsorted, kf, cfg), TimeOrderError);
    AssociationConfig sort = cfg;
    sort.unsorted = UnsortedPolicy::kSortWithWarning;
    const Association a = associateNearest(unsorted, kf, sort);
    REQUIRE(a.links.size() == 3);
    CHECK(a.links[0].fix == 0);  // links refer to the caller's indices
    CHECK(a.links[0].keyframe == 1);
    CHECK(a.links[1].fix == 1);
    CHECK(a.links[1].keyframe == 0);
    REQUIRE(a.report.warnings.size() == 1);
    CHECK(a.report.warnings[0].find("sorted") != std::string::npos);
  }
  SECTION("bad keyframe stamps and thresholds are rejected") {
    CHECK_THROWS_AS(associateNearest(std::vector<TimeNs>{1}, std::vector<TimeNs>{0, 10, 10}, cfg), TimeOrderError);
    AssociationConfig neg = cfg;
    neg.max_dt_ns = -1;
    CHECK_THROWS_AS(associateNearest(std::vector<TimeNs>{1}, kf, neg), InvalidInput);
  }
  SECTION("fix overload drops non-finite positions") {
    std::vector<Fix> fixes(3);
    fixes[0].t_ns = 2 * kMs;
    fixes[1].t_ns = 99 * kMs;
    fixes[1].lat_deg = std::numeric_limits<double>::quiet_NaN();
    fixes[2].t_ns = 201 * kMs;
    const Association a = associateNearest(fixes, kf, cfg);
    CHECK(a.links.size() == 2);
    CHECK(a.links[1].fix == 2);
    CHECK(a.report.discarded(DiscardReason::kNonFinite) == 1);
    CHECK(a.report.n_fixes == 3);
    CHECK(a.report.n_discarded == 1);
  }
}

TEST_CASE("propagated association uses every fix within the horizon", "[gnss][association]") {
  const std::vector<TimeNs> kf{0, 1000 * kMs, 2000 * kMs};
  const std::vector<TimeNs> fx{-100 * kMs, 0, 450 * kMs, 1500 * kMs, 2999 * kMs, 3500 * kMs};
  // Constant velocity 2 m/s along x, stands in for the IMU prediction.
  std::vector<std::pair<std::size_t, TimeNs>> calls;
  const PoseAtTime pose_at = [&](std::size_t k, TimeNs t) -> std::optional<SE3<double>> {
    calls.emplace_back(k, t);
    if (t > 3000 * kMs) return std::nullopt;
    return SE3<double>(SO3<double>(), Vec3<double>(2.0 * nsToSeconds(t), 0, 0));
  };
  AssociationConfig cfg;
  cfg.max_dt_ns = 1000 * kMs;
  const Association a = associatePropagated(fx, kf, pose_at, cfg);
  // -100 ms is before the first keyframe (no backward propagation) → discarded; 3500 is beyond
  // the horizon from kf 2 (1.5 s) → discarded; the other four are used.
  REQUIRE(a.links.size() == 4);
  CHECK(a.links[0].fix == 1);
  CHECK(a.links[0].keyframe == 0);
  CHECK(a.links[1].keyframe == 0);
  CHECK(a.links[1].dt_ns == 450 * kMs);
  CHECK(a.links[2].keyframe == 1);
  CHECK(a.links[3].keyframe == 2);
  REQUIRE(a.links[1].T_W_B.has_value());
  CHECK(a.links[1].T_W_B->translation().x() == Approx(0.9));
  CHECK(a.report.discarded(DiscardReason::kOutsideThreshold) == 2);
  CHECK(calls.size() == 4);
  // The nearest rule with a 50 ms threshold keeps only the fix at 0 ms.
  AssociationConfig near;
  near.max_dt_ns = 50 * kMs;
  CHECK(associateNearest(fx, kf, near).links.size() == 1);
  // Backward propagation picks the nearest keyframe; a failing prediction is counted.
  cfg.propagate_backward = true;
  cfg.max_dt_ns = 2000 * kMs;
  const Association b = associatePropagated(fx, kf, pose_at, cfg);
  CHECK(b.links.front().fix == 0);
  CHECK(b.links.front().dt_ns == -100 * kMs);
  CHECK(b.report.discarded(DiscardReason::kNoPrediction) == 1);
  CHECK_THROWS_AS(associatePropagated(fx, kf, PoseAtTime{}, cfg), InvalidInput);
}

namespace {
// A z-up trajectory in A0 (ENU) and the same in W, related by yaw + translation (and optionally
// a small roll/pitch), with the antenna lever arm applied.
struct Pairs {
  std::vector<Vec3<double>> a0, w;
};
Pairs makePairs(const SE3<double>& T_W_A0, int n, bool straight, double noise_m) {
  Pairs p;
  for (int i = 0; i < n; ++i) {
    const double s = 1.2 * i;
    const Vec3<double> q = straight ? Vec3<double>(s * 0.8, s * 0.6, 0.01 * std::sin(0.3 * i))
                                    : Vec3<double>(15 * std::sin(0.15 * i), 10 * (1 - std::cos(0.15 * i)), 0.3 * std::sin(0.5 * i));
    p.a0.push_back(q);
    p.w.push_back(T_W_A0 * q + furrow::test::randomVec<double, 3>(noise_m));
  }
  return p;
}
}  // namespace

TEST_CASE("A0 to W alignment: known yaw, degeneracy on a straight row", "[gnss][alignment]") {
  const double yaw = 1.1;
  const SE3<double> T_true(SO3<double>::exp(Vec3<double>(0, 0, yaw)), Vec3<double>(3, -7, 0.4));
  SECTION("curved path: both models recover the yaw") {
    const Pairs p = makePairs(T_true, 30, false, 0.0);
    for (const auto model : {AlignmentModel::kSe3, AlignmentModel::kPositionYaw}) {
      AlignmentConfig cfg;
      cfg.model = model;
      cfg.sigma_m = 0.02;
      const GnssAlignment a = alignGnssToWorld(p.a0, p.w, cfg);
      REQUIRE(a.ok);
      CHECK(a.n_used == 20);
      CHECK(a.T_W_A0.so3().log().z() == Approx(yaw).margin(1e-9));
      CHECK((a.T_W_A0.translation() - T_true.translation()).norm() < 1e-9);
      CHECK(a.rms_m < 1e-9);
      CHECK(a.horizontal_spread_m > 2.0);
      CHECK(a.yaw_std_deg > 0.0);
      CHECK(a.yaw_std_deg < 1.0);
    }
  }
  SECTION("straight crop row with noise: SE3 refused with a reason, 4-DoF fine") {
    const Pairs p = makePairs(T_true, 20, true, 0.02);
    AlignmentConfig cfg;
    cfg.model = AlignmentModel::kSe3;
    const GnssAlignment full = alignGnssToWorld(p.a0, p.w, cfg);
    CHECK_FALSE(full.ok);
    CHECK(full.reason.find("collinear") != std::string::npos);
    cfg.model = AlignmentModel::kPositionYaw;
    const GnssAlignment yaw4 = alignGnssToWorld(p.a0, p.w, cfg);
    REQUIRE(yaw4.ok);
    CHECK(yaw4.T_W_A0.so3().log().z() == Approx(yaw).margin(0.01));
    CHECK(yaw4.rms_m == Approx(0.02 * std::sqrt(3.0)).epsilon(0.4));
    CHECK(yaw4.yaw_std_deg < 0.2);
  }
  SECTION("too little motion, too few pairs, high residual") {
    Pairs p = makePairs(T_true, 20, false, 0.0);
    for (auto& q : p.a0) q *= 0.01;
    for (std::size_t i = 0; i < p.w.size(); ++i) p.w[i] = T_true * p.a0[i];
    AlignmentConfig cfg;
    cfg.model = AlignmentModel::kPositionYaw;
    const GnssAlignment small = alignGnssToWorld(p.a0, p.w, cfg);
    CHECK_FALSE(small.ok);
    CHECK(small.reason.find("horizontal spread") != std::string::npos);
    const std::vector<Vec3<double>> one{Vec3<double>::Zero()};
    CHECK_FALSE(alignGnssToWorld(one, one, cfg).ok);
    const Pairs noisy = makePairs(T_true, 20, false, 1.0);
    cfg.max_rms_m = 0.1;
    const GnssAlignment bad = alignGnssToWorld(noisy.a0, noisy.w, cfg);
    CHECK_FALSE(bad.ok);
    CHECK(bad.reason.find("RMS") != std::string::npos);
    CHECK(alignGnssToWorld(one, p.w, cfg).reason.find("different numbers") != std::string::npos);
  }
  SECTION("antenna position uses the lever arm") {
    const SE3<double> T_W_B(SO3<double>::exp(Vec3<double>(0, 0, M_PI / 2)), Vec3<double>(1, 2, 3));
    const Vec3<double> p = antennaPosition(T_W_B, Vec3<double>(0.5, 0, 1.0));
    CHECK((p - Vec3<double>(1, 2.5, 4)).norm() < 1e-12);
  }
}

TEST_CASE("end to end: fixes from a known T_W_A0, anchored, associated, aligned", "[gnss][alignment]") {
  // Ground truth: body moving along a curve in W; antenna 0.3 m ahead and 1.1 m above the IMU;
  // W is yawed 40 deg and shifted from the ENU frame at the first fix.
  const Vec3<double> t_B_A(0.3, 0.0, 1.1);
  const Geodetic origin{-33.0352, -60.8843, 25.0};
  std::vector<SE3<double>> T_W_B;
  std::vector<TimeNs> kf_t;
  for (int k = 0; k < 40; ++k) {
    const double s = 0.25 * k;
    T_W_B.emplace_back(SO3<double>::exp(Vec3<double>(0.02 * std::sin(s), 0.01, 0.3 * s)),
                       Vec3<double>(8 * std::sin(0.3 * s), 8 * (1 - std::cos(0.3 * s)), 0.05 * s));
    kf_t.push_back(TimeNs(k) * 250 * kMs);
  }
  const SE3<double> T_W_A0_true(SO3<double>::exp(Vec3<double>(0, 0, 40 * M_PI / 180)), Vec3<double>(0, 0, 0));
  // T_W_A0 maps the ENU frame at the first antenna position: choose its translation so the
  // first antenna position is A0's origin.
  const SE3<double> T_fix(T_W_A0_true.so3(), antennaPosition(T_W_B[0], t_B_A));
  const LocalEnu truth_frame(origin);
  std::vector<Fix> fixes;
  for (int k = 0; k < 40; ++k) {
    Fix f;
    f.t_ns = kf_t[k] + 7 * kMs;  // 7 ms after each keyframe
    const Geodetic g = truth_frame.toGeodetic(T_fix.inverse() * antennaPosition(T_W_B[k], t_B_A));
    f.lat_deg = g.lat_deg;
    f.lon_deg = g.lon_deg;
    f.h_ellipsoid_m = g.h_m;
    fixes.push_back(f);
  }
  const Association assoc = associateNearest(fixes, kf_t);
  REQUIRE(assoc.report.n_used == 40);
  const LocalEnu A0 = anchorAtFirstLink(fixes, assoc);
  CHECK(A0.anchor().lat_deg == Approx(origin.lat_deg).margin(1e-12));
  const AlignmentPairs pairs = makeAlignmentPairs(fixes, assoc, T_W_B, t_B_A, A0);
  REQUIRE(pairs.p_A0.size() == 40);
  CHECK(pairs.p_A0.front().norm() < 1e-6);
  for (const auto model : {AlignmentModel::kSe3, AlignmentModel::kPositionYaw}) {
    AlignmentConfig cfg;
    cfg.model = model;
    const GnssAlignment a = alignGnssToWorld(pairs.p_A0, pairs.p_W, cfg);
    REQUIRE(a.ok);
    CHECK(a.n_used == 20);
    CHECK(a.rms_m < 1e-6);
    CHECK((a.T_W_A0.so3().inverse() * T_fix.so3()).log().norm() < 1e-8);
    CHECK((a.T_W_A0.translation() - T_fix.translation()).norm() < 1e-6);
  }
  Association empty;
  CHECK_THROWS_AS(anchorAtFirstLink(fixes, empty), InvalidInput);
  CHECK_THROWS_AS(makeAlignmentPairs(fixes, assoc, std::span<const SE3<double>>(T_W_B.data(), 3), t_B_A, A0),
                  InvalidInput);
}
