// The stereo-inertial (and GNSS) SLAM end to end on a generated field sequence: accuracy
// against the generator's ground truth, the IMU initialisation, GNSS anchoring and alignment in
// tight mode, determinism, and the defined behaviour on bad input (frames out of order, NaN IMU
// samples, blank frames, IMU gaps).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include "json_number.hpp"
#include "slam_sequence.hpp"

using namespace furrow;
using namespace furrow::slamtest;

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
  // Bounded memory: only the last 40 keyframes keep their features; once the IMU initialisation
  // is over (15 s) the others also drop their preintegration; retired points' slots are reused.
  INFO(r.stats.keyframes << " keyframes, " << r.stats.keyframes_with_features << " with features, "
       << r.stats.keyframes_with_preintegration << " with a preintegration; " << r.stats.points_created
       << " points created, " << r.stats.point_slots << " stored, " << r.stats.map_points << " live");
  REQUIRE(r.stats.keyframes > 41);  // else the bound is not exercised
  CHECK(r.stats.keyframes_with_features == 40);
  CHECK(r.stats.keyframes_with_preintegration == 40);
  CHECK(r.stats.point_slots < r.stats.points_created);
}

TEST_CASE("real-time mode: keyframes whose BA the mapper skipped are slimmed as well", "[slam][memory]") {
  // Fed as fast as the sequence is read, the mapper skips the BA of every keyframe that a newer
  // one already follows; those keyframes must still release their features.
  const Run r = run(slam::FusionMode::kVi, {}, {}, /*deterministic=*/false);
  INFO(r.stats.keyframes << " keyframes, " << r.stats.keyframes_with_features << " with features, "
       << r.stats.point_slots << " point slots of " << r.stats.points_created << " created");
  REQUIRE(r.stats.keyframes > 41);
  CHECK(r.stats.keyframes_with_features <= 40);  // a map left by a reset (none expected) has none
  CHECK(r.stats.point_slots < r.stats.points_created);
}

TEST_CASE("deterministic mode gives identical trajectories for the same input", "[slam]") {
  const Run a = run(slam::FusionMode::kVi), b = run(slam::FusionMode::kVi);
  REQUIRE(a.traj.size() == b.traj.size());
  CHECK(sameTrajectory(a.traj, b.traj));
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
      const double t_s = secondsIn(s.t_ns);
      if (t_s > 8.0 && t_s < 8.3) return;  // a 0.3 s IMU gap, as in Rosario sequence 01
      if (++n % 97 == 0) s.gyro.x() = std::numeric_limits<double>::quiet_NaN();
      sys.addImu(s);
    } else if (const auto* st = std::get_if<slam::StereoImages>(&e)) {
      slam::StereoImages im = *st;
      const double t_s = secondsIn(im.t_ns);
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

TEST_CASE("after a loss longer than the IMU-only bridge a new map starts and tracks", "[slam][reset]") {
  // Lens covered for 5.5 s while the accelerometer is off by 0.4 m/s² (as after a wrong bias
  // estimate): tracking is lost, the IMU bridges for imu_only_max_s, then a new map starts at the
  // first textured pair from the IMU-predicted state, whose velocity is off by about 2 m/s.
  constexpr double kCoverFrom_s = 6.0, kCoverTo_s = 11.5, kAccelOffset_mps2 = 0.4;
  const Run r = run(slam::FusionMode::kVi, [&](slam::System& sys, const slam::SensorEvent& e) {
    if (const auto* im = std::get_if<imu::ImuSampled>(&e)) {
      imu::ImuSampled s = *im;
      const double t_s = secondsIn(s.t_ns);
      if (t_s > kCoverFrom_s && t_s < kCoverTo_s) s.accel.x() += kAccelOffset_mps2;
      sys.addImu(s);
    } else if (const auto* st = std::get_if<slam::StereoImages>(&e)) {
      slam::StereoImages im = *st;
      const double t_s = secondsIn(im.t_ns);
      if (t_s > kCoverFrom_s && t_s < kCoverTo_s) {
        im.left = cv::Mat(im.left.size(), CV_8UC1, cv::Scalar(0));
        im.right = cv::Mat(im.right.size(), CV_8UC1, cv::Scalar(0));
      }
      sys.addStereo(im);
    } else {
      sys.add(e);
    }
  });
  CHECK(allFinite(r.traj));
  REQUIRE(r.stats.resets == 1);  // one new map, and no reset of the new map
  REQUIRE_FALSE(r.traj.empty());
  const int last_map = r.traj.back().map_id;
  std::vector<slam::FramePose> seg;
  int keyframes = 0;
  for (const auto& p : r.traj)
    if (p.map_id == last_map) {
      seg.push_back(p);
      keyframes += p.keyframe;
    }
  REQUIRE(seg.size() > 100);  // about 8.5 s at 15 Hz
  CHECK(secondsIn(seg.front().t_ns) < kCoverTo_s + 0.5);
  int ok = 0;
  for (const auto& p : seg) ok += p.tracking == slam::TrackingState::kOk;
  INFO("new map: " << seg.size() << " poses, " << ok << " tracked, " << keyframes << " keyframes");
  CHECK(ok == static_cast<int>(seg.size()));
  CHECK(keyframes >= 10);
  // The map left behind released its features and points (its keyframe poses stay).
  INFO(r.stats.keyframes << " keyframes in all, " << r.stats.keyframes_with_features << " with features");
  CHECK(r.stats.keyframes > keyframes);
  CHECK(r.stats.keyframes_with_features <= keyframes);
  // The new map's own trajectory, aligned on its own, is as good as a first map's.
  const double dist = pathLength(seg);
  const double e = ate(seg);
  INFO("new map ATE " << e << " m over " << dist << " m");
  CHECK(dist > 2.0);
  CHECK(e < 0.02 * dist);
}

namespace {
/// The generator's biases [rad/s], [m/s²] (the EuRoC ground truth columns b_w_RS_S, b_a_RS_S of
/// mav0/state_groundtruth_estimate0/data.csv) and body attitude, by the sample nearest a stamp.
struct TrueBias {
  std::vector<TimeNs> t_ns;
  std::vector<Vec3<double>> b_g, b_a;
  std::vector<Eigen::Quaterniond> q_W_B;  ///< body to the generator's ENU world
  explicit TrueBias(const std::filesystem::path& csv) {
    std::ifstream in(csv);
    REQUIRE(in.good());
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::vector<double> v;
      std::stringstream ss(line);
      std::string cell;
      TimeNs t = 0;
      for (int c = 0; std::getline(ss, cell, ','); ++c) {
        if (c == 0) t = std::stoll(cell);
        else v.push_back(std::stod(cell));
      }
      REQUIRE(v.size() == 16);
      t_ns.push_back(t);
      q_W_B.emplace_back(v[3], v[4], v[5], v[6]);  // w, x, y, z
      b_g.emplace_back(v[10], v[11], v[12]);
      b_a.emplace_back(v[13], v[14], v[15]);
    }
    REQUIRE(t_ns.size() > 100);
  }
  std::size_t at(TimeNs t) const {
    const auto it = std::lower_bound(t_ns.begin(), t_ns.end(), t);
    std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(it - t_ns.begin()), t_ns.size() - 1);
    if (i > 0 && t - t_ns[i - 1] < t_ns[i] - t) --i;
    return i;
  }
};
}  // namespace

TEST_CASE("the IMU initialisation estimates the gyro bias and the tilt; the horizontal accelerometer bias stays at its prior", "[slam][imu]") {
  // One bias for the map under ORB-SLAM3's priors at each initialisation stage: the gyro bias
  // and the vertical accelerometer bias are observed. The horizontal accelerometer bias is not
  // while the robot drives straight: it trades off against roll and pitch (g·δθ). It stays at
  // its zero prior, so the tilt error is bounded by the true bias / g (3 mrad here), instead of
  // bias and tilt drifting together (0.46 m/s², i.e. 47 mrad, on rosario_like_03 before).
  const Run r = run(slam::FusionMode::kVi);
  const TrueBias truth(sequence() / "mav0" / "state_groundtruth_estimate0" / "data.csv");
  double worst_g = 0, worst_az = 0, worst_axy = 0, worst_tilt = 0;
  int n = 0;
  for (const auto& p : r.traj) {
    if (secondsIn(p.t_ns) < 8.0 || p.tracking != slam::TrackingState::kOk) continue;
    const std::size_t i = truth.at(p.t_ns);
    worst_g = std::max(worst_g, (p.state.b_g - truth.b_g[i]).cwiseAbs().maxCoeff());
    worst_az = std::max(worst_az, std::abs(p.state.b_a.z() - truth.b_a[i].z()));
    worst_axy = std::max(worst_axy, p.state.b_a.head<2>().norm());
    // Tilt: world up seen in the body frame (both worlds are gravity-aligned; yaw drops out).
    const Vec3<double> up_est = p.state.T_W_B.so3().inverse() * Vec3<double>::UnitZ();
    const Vec3<double> up_true = truth.q_W_B[i].conjugate() * Vec3<double>::UnitZ();
    worst_tilt = std::max(worst_tilt, std::acos(std::clamp(up_est.dot(up_true), -1.0, 1.0)));
    ++n;
  }
  INFO("frames " << n << ": |b_g error| ≤ " << worst_g << " rad/s, |b_a,z error| ≤ " << worst_az
                 << " m/s², |b_a,xy| ≤ " << worst_axy << " m/s², tilt error ≤ " << worst_tilt << " rad");
  REQUIRE(n > 150);
  CHECK(worst_tilt < 0.01);  // measured 4.5e-3 rad
  CHECK(worst_g < 1.5e-3);  // measured 5e-4; the generator's bias is up to 6e-3
  CHECK(worst_az < 5e-3);   // measured 1.2e-3
  CHECK(worst_axy < 0.01);  // measured 3e-4 (the generator's: 0.03)
}

TEST_CASE("tight mode: a local BA carries its anchors rigidly with the reference anchor; the run log counts the GNSS residuals",
          "[slam][gnss]") {
  // Once aligned, the keyframes before a tight window that its BA holds (the anchors: the
  // keyframe before the window, which is the reference, and older ones that see the window's
  // points) move as one rigid correction: each anchor's pose relative to the reference is the
  // same after the BA as before (measured: to 1e-15 m). That fails if an anchor is ever held on
  // its own (the fallback when the anchor prior is refused) or anything else moves old
  // keyframes. Checked around every local BA (the run log says which BA a keyframe had: the IMU
  // initialisation's BAs from keyframe 0 move every keyframe freely).
  const slam::RigConfig rg = rig();
  const int window = rg.local_ba_window;
  slam::SystemOptions o;
  o.mode = slam::FusionMode::kTight;
  o.deterministic = true;  // each keyframe's BA is over, and logged, when add() returns
  const std::filesystem::path log_path =
      std::filesystem::temp_directory_path() / ("furrow_test_rigid_anchors_" + std::to_string(::getpid()) + ".jsonl");
  int bas_checked = 0, bas_moving_anchors = 0, anchors_moved = 0, ba_lines = 0, with_gnss = 0, prior_refused = 0;
  double worst_rad = 0, worst_m = 0, largest_move_m = 0;
  std::int64_t gnss_total = 0;
  bool aligned = false, gnss_before_alignment = false;
  std::string line;
  auto number = [&](const std::string& key) { return test::jsonNumber(line, key); };  // NaN when missing or null
  auto is = [&](const char* event) { return line.find(std::string("\"event\":\"") + event + "\"") != std::string::npos; };
  slam::System::Stats stats;
  {
    slam::RunLog log(log_path);
    slam::System sys(rg, o, &log);
    std::ifstream tail(log_path);  // the log's lines as they are written (each is flushed)
    REQUIRE(tail.good());
    slam::AslSource src(sequence());
    std::vector<slam::FramePose> before = sys.keyframes();
    while (auto e = src.next()) {
      sys.add(*e);
      if (!std::holds_alternative<slam::StereoImages>(*e)) continue;
      int local_ba_kf = -1;
      bool init_ba = false;
      while (std::getline(tail, line)) {
        aligned |= is("gnss_aligned");
        prior_refused += is("anchor_prior_refused");
        const bool local = is("local_ba");
        if (!local && !is("imu_init_viba") && !is("imu_init_inertial")) continue;
        ++ba_lines;
        const double n = number("gnss_residuals");
        REQUIRE(n >= 0);
        gnss_total += static_cast<std::int64_t>(n);
        // the solver's own figures: an accepted step never raises the cost
        CHECK(number("cost_final") <= number("cost_initial"));
        CHECK(number("accepted") <= number("iterations"));
        with_gnss += n > 0;
        gnss_before_alignment |= !aligned && n > 0;
        if (local) local_ba_kf = static_cast<int>(number("kf"));
        else init_ba = true;
      }
      tail.clear();  // at the end for now: read on after the next frame
      std::vector<slam::FramePose> after = sys.keyframes();
      const int ref = local_ba_kf - window;  // the keyframe before the window
      if (local_ba_kf >= 0 && !init_ba && aligned && ref > 0 && local_ba_kf == static_cast<int>(after.size()) - 1 &&
          after.size() == before.size() + 1) {
        ++bas_checked;
        const int moved_before = anchors_moved;
        const SE3d& ref0 = before[ref].state.T_W_B;
        const SE3d& ref1 = after[ref].state.T_W_B;
        for (int k = 0; k < ref; ++k) {
          const SE3d& a = before[k].state.T_W_B;
          const SE3d& b = after[k].state.T_W_B;
          if (a.translation() == b.translation() && a.so3().quaternion().coeffs() == b.so3().quaternion().coeffs())
            continue;  // not held by this BA
          ++anchors_moved;
          largest_move_m = std::max(largest_move_m, (a.translation() - b.translation()).norm());
          const SE3d d = (ref0.inverse() * a).inverse() * (ref1.inverse() * b);  // identity if rigid
          worst_rad = std::max(worst_rad, d.so3().log().norm());
          worst_m = std::max(worst_m, d.translation().norm());
        }
        bas_moving_anchors += anchors_moved > moved_before;
      }
      before = std::move(after);
    }
    sys.finish();
    stats = sys.stats();
  }
  std::filesystem::remove(log_path);
  INFO(bas_checked << " local BAs checked, " << bas_moving_anchors << " moved anchors: " << anchors_moved
                   << " anchor moves (largest " << largest_move_m << " m); worst change of a pose relative to the reference " << worst_rad << " rad, " << worst_m
                   << " m. " << ba_lines << " BA lines, " << with_gnss << " with GNSS residuals, " << gnss_total
                   << " in all; the fusion counted " << stats.gnss_factor_uses);
  REQUIRE(stats.resets == 0);  // one map: the keyframe indices are the map's
  REQUIRE(aligned);
  REQUIRE(bas_moving_anchors > 10);  // not a check of one BA
  CHECK(prior_refused == 0);
  CHECK(largest_move_m > 1e-5);  // the correction is not vanishingly small
  CHECK(worst_rad < 1e-9);
  CHECK(worst_m < 1e-9);
  // The run log's plumbing: every BA line counts the GNSS residuals it had (none before the
  // alignment, the fusion collects none then), and over all BAs they add up to the fusion's count.
  CHECK_FALSE(gnss_before_alignment);
  CHECK(with_gnss > 10);
  CHECK(gnss_total == stats.gnss_factor_uses);
}
