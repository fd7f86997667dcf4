#pragma once
/// @file
/// Shared by the SLAM end-to-end tests (tests/runtime/test_slam_system.cpp,
/// test_slam_gnss_faults.cpp): the generated 20 s smoke sequence, one run of
/// `furrow::slam::System` over it with an optional per-event hook, and trajectory metrics
/// against the generator's ground truth.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "furrow/eval/metrics.hpp"
#include "furrow/eval/trajectory.hpp"
#include "furrow/sim/generator.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/slam/asl_source.hpp"
#include "furrow/slam/system.hpp"

namespace furrow::slamtest {

/// The 20 s smoke sequence (configs/sim/smoke.yaml), generated once into the temporary folder
/// and reused by later test processes. It is generated into a folder of its own and renamed into
/// place, so that test processes running at the same time never see a half-written sequence.
inline const std::filesystem::path& sequence() {
  namespace fs = std::filesystem;
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / "furrow_slam_system_test";
    if (fs::exists(d / "furrow.yaml")) return d;
    const fs::path tmp = fs::temp_directory_path() / ("furrow_slam_system_test.part" + std::to_string(::getpid()));
    fs::remove_all(tmp);
    sim::Scenario sc = sim::loadScenario(std::string(FURROW_SOURCE_DIR "/configs/sim/smoke.yaml"));
    sim::generateSequence(sc, tmp.string());
    std::error_code ec;
    if (!fs::exists(d / "furrow.yaml")) fs::remove_all(d, ec);  // an incomplete folder of an old run
    fs::rename(tmp, d, ec);
    if (ec) fs::remove_all(tmp, ec);  // another process put its copy in place first
    return d;
  }();
  return dir;
}

/// The stamp of the sequence's first event [ns] (furrow-sim starts at 1.6e18 ns).
inline constexpr TimeNs kSequenceStartNs = 1'600'000'000'000'000'000LL;

/// Seconds since the sequence start.
inline double secondsIn(TimeNs t_ns) { return static_cast<double>(t_ns - kSequenceStartNs) * 1e-9; }

/// What a run produced.
struct Run {
  std::vector<slam::FramePose> traj;
  slam::System::Stats stats;
  std::optional<slam::System::GeoReference> geo;
};

/// Receives every event of the sequence instead of `System::add` (to drop, alter or add events).
using Feed = std::function<void(slam::System&, const slam::SensorEvent&)>;

/// The rig of the sequence as the SLAM tests use it: the smoke field is a few metres wide, so the
/// GNSS alignment accepts its weaker yaw (spread ≥ 1.5 m, yaw σ ≤ 5°).
inline slam::RigConfig rig() {
  slam::RigConfig r = slam::loadRigConfig(sequence() / "furrow.yaml");
  r.gnss_align_min_spread_m = 1.5;
  r.gnss_align_max_yaw_std_deg = 5.0;
  return r;
}

/// Changes the rig of `rig()` before a run.
using RigTweak = std::function<void(slam::RigConfig&)>;

/// Runs the SLAM over the whole sequence (deterministic unless `deterministic` is false: then
/// the events come as fast as they are read and the mapper skips the BAs of keyframes that a
/// newer one follows), through `feed` when given, with the rig of `rig()` changed by `tweak`.
inline Run run(slam::FusionMode mode, const Feed& feed = {}, const RigTweak& tweak = {}, bool deterministic = true) {
  slam::SystemOptions o;
  o.mode = mode;
  o.deterministic = deterministic;
  slam::RigConfig r = rig();
  if (tweak) tweak(r);
  slam::System sys(r, o);
  slam::AslSource src(sequence());
  while (auto e = src.next()) {
    if (feed)
      feed(sys, *e);
    else
      sys.add(*e);
  }
  sys.finish();
  return {sys.trajectory(), sys.stats(), sys.geoReference()};
}

inline eval::Trajectory toEval(const std::vector<slam::FramePose>& traj) {
  eval::Trajectory t;
  for (const auto& p : traj) {
    t.t_s.push_back(static_cast<double>(p.t_ns) * 1e-9);
    t.poses.push_back(p.state.T_W_B.matrix());
  }
  return t;
}

/// The generator's ground truth (body poses in its ENU world frame).
inline const eval::Trajectory& groundTruth() {
  static const eval::Trajectory ref =
      eval::readTrajectory((sequence() / "groundtruth.tum").string(), eval::Format::kTum);
  return ref;
}

/// ATE RMSE [m] after SE(3) alignment with the ground truth.
inline double ate(const std::vector<slam::FramePose>& traj) {
  eval::ApeOptions opt;
  return eval::computeApe(groundTruth(), toEval(traj), opt).stats.rmse;
}

/// Every pose, rotation and velocity finite.
inline bool allFinite(const std::vector<slam::FramePose>& traj) {
  for (const auto& p : traj)
    if (!p.state.T_W_B.translation().allFinite() || !p.state.T_W_B.so3().quaternion().coeffs().allFinite() ||
        !p.state.v_W.allFinite())
      return false;
  return true;
}

/// Length of the estimated path [m].
inline double pathLength(const std::vector<slam::FramePose>& traj) {
  double d = 0;
  for (std::size_t i = 1; i < traj.size(); ++i)
    d += (traj[i].state.T_W_B.translation() - traj[i - 1].state.T_W_B.translation()).norm();
  return d;
}

/// Same stamps and bit-identical positions.
inline bool sameTrajectory(const std::vector<slam::FramePose>& a, const std::vector<slam::FramePose>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].t_ns != b[i].t_ns || a[i].state.T_W_B.translation() != b[i].state.T_W_B.translation()) return false;
  return true;
}

}  // namespace furrow::slamtest
