// The stereo-inertial (and GNSS) SLAM end to end on a generated field sequence: accuracy
// against the generator's ground truth, the IMU initialisation, GNSS anchoring and alignment in
// tight mode, determinism, and the defined behaviour on bad input (frames out of order, NaN IMU
// samples, blank frames, IMU gaps).
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include "furrow/eval/metrics.hpp"
#include "furrow/eval/trajectory.hpp"
#include "furrow/sim/generator.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/slam/asl_source.hpp"
#include "furrow/slam/system.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {

// One generated 20 s smoke sequence shared by the test cases (generated once per process).
const fs::path& sequence() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / "furrow_slam_system_test";
    if (!fs::exists(d / "furrow.yaml")) {
      fs::remove_all(d);
      sim::Scenario sc = sim::loadScenario(std::string(FURROW_SOURCE_DIR) + "/configs/sim/smoke.yaml");
      sim::generateSequence(sc, d.string());
    }
    return d;
  }();
  return dir;
}

struct Run {
  std::vector<slam::FramePose> traj;
  slam::System::Stats stats;
  std::optional<slam::System::GeoReference> geo;
};

Run run(slam::FusionMode mode, const std::function<void(slam::System&, const slam::SensorEvent&)>& feed = {}) {
  slam::RigConfig rig = slam::loadRigConfig(sequence() / "furrow.yaml");
  // The smoke field is a few metres wide: let the GNSS alignment accept its weaker yaw.
  rig.gnss_align_min_spread_m = 1.5;
  rig.gnss_align_max_yaw_std_deg = 5.0;
  slam::SystemOptions o;
  o.mode = mode;
  slam::System sys(rig, o);
  slam::AslSource src(sequence());
  while (auto e = src.next()) {
    if (feed) feed(sys, *e);
    else sys.add(*e);
  }
  sys.finish();
  return {sys.trajectory(), sys.stats(), sys.geoReference()};
}

eval::Trajectory toEval(const std::vector<slam::FramePose>& traj) {
  eval::Trajectory t;
  for (const auto& p : traj) {
    t.t_s.push_back(static_cast<double>(p.t_ns) * 1e-9);
    t.poses.push_back(p.state.T_W_B.matrix());
  }
  return t;
}

double ate(const std::vector<slam::FramePose>& traj) {
  const eval::Trajectory ref = eval::readTrajectory((sequence() / "groundtruth.tum").string(), eval::Format::kTum);
  eval::ApeOptions opt;
  return eval::computeApe(ref, toEval(traj), opt).stats.rmse;
}

bool allFinite(const std::vector<slam::FramePose>& traj) {
  for (const auto& p : traj)
    if (!p.state.T_W_B.translation().allFinite() || !p.state.T_W_B.so3().quaternion().coeffs().allFinite() ||
        !p.state.v_W.allFinite())
      return false;
  return true;
}

double pathLength(const std::vector<slam::FramePose>& traj) {
  double d = 0;
  for (std::size_t i = 1; i < traj.size(); ++i)
    d += (traj[i].state.T_W_B.translation() - traj[i - 1].state.T_W_B.translation()).norm();
  return d;
}

}  // namespace

TEST_CASE("stereo-inertial SLAM tracks a generated field sequence to within 1 % of the distance", "[slam]") {
  const Run r = run(slam::FusionMode::kVi);
  REQUIRE(r.traj.size() >= 290);  // 300 pairs; the first ones may wait for IMU data
  CHECK(allFinite(r.traj));
  CHECK(r.stats.resets == 0);
  CHECK(r.stats.imu_initialised);
  CHECK(r.stats.keyframes >= 10);
  for (const auto& p : r.traj) CHECK(p.tracking == slam::TrackingState::kOk);
  const double dist = pathLength(r.traj);
  const double e = ate(r.traj);
  INFO("ATE " << e << " m over " << dist << " m");
  CHECK(dist > 5.0);
  CHECK(e < 0.01 * dist);
  CHECK_FALSE(r.geo.has_value());  // vi ignores GNSS
}

TEST_CASE("deterministic mode gives identical trajectories for the same input", "[slam]") {
  const Run a = run(slam::FusionMode::kVi), b = run(slam::FusionMode::kVi);
  REQUIRE(a.traj.size() == b.traj.size());
  bool same = true;
  for (std::size_t i = 0; i < a.traj.size(); ++i)
    same = same && a.traj[i].t_ns == b.traj[i].t_ns &&
           a.traj[i].state.T_W_B.translation() == b.traj[i].state.T_W_B.translation();
  CHECK(same);
}

TEST_CASE("tight mode anchors A0, aligns and uses the fixes in the local BA", "[slam][gnss]") {
  const Run r = run(slam::FusionMode::kTight);
  CHECK(allFinite(r.traj));
  CHECK(r.stats.gnss_fixes > 90);
  CHECK(r.stats.gnss_attached > 20);
  CHECK(r.stats.gnss_factor_uses > 0);
  REQUIRE(r.geo.has_value());
  // The generator's world frame is ENU at its origin: R_A0_W must be close to the yaw the SLAM
  // chose for W (tilt near zero), i.e. mapping W's up to ENU up.
  const Vec3<double> up = r.geo->T_E_W.so3() * Vec3<double>::UnitZ();
  CHECK(up.z() > std::cos(3.0 * M_PI / 180.0));
  const double dist = pathLength(r.traj);
  CHECK(ate(r.traj) < 0.01 * dist);
}

TEST_CASE("bad input: out-of-order frames, NaN IMU samples, blank frames and an IMU gap", "[slam][bad-input]") {
  int n = 0;
  TimeNs last_frame = 0;
  const Run r = run(slam::FusionMode::kVi, [&](slam::System& sys, const slam::SensorEvent& e) {
    if (const auto* im = std::get_if<imu::ImuSampled>(&e)) {
      imu::ImuSampled s = *im;
      const double t_s = static_cast<double>(s.t_ns - 1'600'000'000'000'000'000LL) * 1e-9;
      if (t_s > 8.0 && t_s < 8.3) return;  // a 0.3 s IMU gap, as in Rosario sequence 01
      if (++n % 97 == 0) s.gyro.x() = std::numeric_limits<double>::quiet_NaN();
      sys.addImu(s);
    } else if (const auto* st = std::get_if<slam::StereoImages>(&e)) {
      slam::StereoImages im = *st;
      const double t_s = static_cast<double>(im.t_ns - 1'600'000'000'000'000'000LL) * 1e-9;
      if (t_s > 12.0 && t_s < 12.5) {  // lens covered
        im.left = cv::Mat(im.left.size(), CV_8UC1, cv::Scalar(0));
        im.right = cv::Mat(im.right.size(), CV_8UC1, cv::Scalar(0));
      }
      sys.addStereo(im);
      if (last_frame != 0 && t_s > 15.0 && t_s < 15.2) {
        slam::StereoImages old = *st;
        old.t_ns = last_frame;  // a repeated, older frame: refused
        sys.addStereo(old);
      }
      last_frame = im.t_ns;
    } else {
      sys.add(e);
    }
  });
  CHECK(allFinite(r.traj));
  for (std::size_t i = 1; i < r.traj.size(); ++i) CHECK(r.traj[i].t_ns > r.traj[i - 1].t_ns);
  bool imu_only = false;
  for (const auto& p : r.traj) imu_only |= p.tracking == slam::TrackingState::kImuOnly;
  CHECK(imu_only);  // the blank frames were bridged by the IMU
  CHECK(r.traj.back().tracking == slam::TrackingState::kOk);  // and tracking came back
  const double dist = pathLength(r.traj);
  INFO("resets " << r.stats.resets);
  CHECK(ate(r.traj) < 0.03 * dist);
}
