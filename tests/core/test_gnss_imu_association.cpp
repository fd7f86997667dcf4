// Propagated fix association through IMU preintegration: a fix between keyframes gets the body
// pose at its own stamp (checked against the closed-form motion), none is lost to the threshold.
#include <catch2/catch.hpp>

#include "furrow/gnss/imu_pose_at_time.hpp"

using namespace furrow;
using namespace furrow::gnss;

namespace {
constexpr TimeNs kMs = 1'000'000;
// Constant yaw rate ω about z and constant world velocity v: R(t) = R0 Exp(ω t ẑ), p = p0 + v t.
// The accelerometer then reads R(t)ᵀ(0 - g) = (0, 0, 9.81) (rotation about the gravity axis).
constexpr double kYawRate = 0.3;
const Vec3<double> kVel(1.0, 0.5, 0.0);
const Vec3<double> kP0(10.0, -3.0, 1.2);

SE3<double> truth(TimeNs t) {
  const double ts = nsToSeconds(t);
  return SE3<double>(SO3<double>::exp(Vec3<double>(0, 0, 0.4 + kYawRate * ts)), kP0 + kVel * ts);
}

NavState<double> stateAt(TimeNs t) {
  NavState<double> s;
  s.t_ns = t;
  s.T_W_B = truth(t);
  s.v_W = kVel;
  return s;
}
}  // namespace

TEST_CASE("IMU pose-at-time carries keyframe states to fix stamps", "[gnss][association][imu]") {
  std::vector<imu::ImuSample<double>> samples;
  for (TimeNs t = 0; t <= 3000 * kMs; t += 5 * kMs)
    samples.push_back({t, Vec3<double>(0, 0, kYawRate), Vec3<double>(0, 0, 9.81)});
  const std::vector<NavState<double>> kfs{stateAt(0), stateAt(1000 * kMs), stateAt(2000 * kMs)};
  const std::vector<TimeNs> kf_t{0, 1000 * kMs, 2000 * kMs};
  const PoseAtTime pose_at = makeImuPoseAtTime(kfs, samples, imu::ImuNoise<double>::euroc());

  // 5 Hz fixes with a 37 ms offset to the keyframes: the nearest rule (50 ms) would keep 3 of 15.
  std::vector<TimeNs> fixes;
  for (int i = 0; i < 15; ++i) fixes.push_back(37 * kMs + i * 200 * kMs);
  AssociationConfig near;
  near.max_dt_ns = 50 * kMs;
  CHECK(associateNearest(fixes, kf_t, near).report.n_used == 3);

  AssociationConfig cfg;
  cfg.max_dt_ns = 1000 * kMs;
  const Association a = associatePropagated(fixes, kf_t, pose_at, cfg);
  CHECK(a.report.n_used == 15);
  CHECK(a.report.n_discarded == 0);
  for (const auto& l : a.links) {
    REQUIRE(l.T_W_B.has_value());
    CHECK(l.dt_ns >= 0);
    CHECK(l.dt_ns < 1000 * kMs);
    const SE3<double> T = truth(fixes[l.fix]);
    CHECK((l.T_W_B->translation() - T.translation()).norm() < 1e-6);
    CHECK((l.T_W_B->so3().inverse() * T.so3()).log().norm() < 1e-9);
  }
  // Outside the IMU data, before the keyframe or an unknown keyframe: nullopt, not a throw.
  CHECK_FALSE(pose_at(2, 3500 * kMs).has_value());
  CHECK_FALSE(pose_at(1, 900 * kMs).has_value());
  CHECK_FALSE(pose_at(7, 100 * kMs).has_value());
  CHECK(pose_at(1, 1000 * kMs)->translation().isApprox(truth(1000 * kMs).translation()));
  // Fixes beyond the IMU data are counted as "no prediction".
  const std::vector<TimeNs> late{2900 * kMs, 3100 * kMs};
  cfg.max_dt_ns = 1500 * kMs;  // within the horizon, beyond the IMU data
  const Association b = associatePropagated(late, kf_t, pose_at, cfg);
  CHECK(b.report.n_used == 1);
  CHECK(b.report.discarded(DiscardReason::kNoPrediction) == 1);
}
