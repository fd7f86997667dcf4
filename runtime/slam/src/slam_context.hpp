#pragma once
// What tracking and local mapping share (internal to furrow_slam): the rig, the options, the
// run log and the atlas of maps behind one mutex.
#include <atomic>
#include <memory>
#include <mutex>
#include <vector>
#include "furrow/camera/stereo_pinhole.hpp"
#include "furrow/slam/system.hpp"
#include "slam_map.hpp"

namespace furrow::slam::detail {

/// Thresholds of the pipeline (ORB-SLAM3's values where it has them).
struct Tuning {
  // Reprojection: χ² thresholds at 95 % (2 and 3 dof) and the Huber kernel on √χ².
  double chi2_mono = 5.991, chi2_stereo = 7.815;
  // Matching by projection.
  int max_hamming = 64;           // descriptor distance accepted
  double ratio = 0.85;            // best / second best (different levels)
  double radius_first_px = 12.0;  // after the IMU prediction
  double radius_second_px = 4.0;  // after the first pose optimisation
  double radius_lost_px = 25.0;   // relocalising with the IMU-predicted pose, or after a gap
  double frame_gap_s = 0.3;       // a frame this long after the last one (the camera dropped some):
                                  // the IMU predicted over the gap, so the wide radius
  int gap_refine_inliers = 6;     // after a gap: inliers enough to search again, narrow
  double imu_bridge_max_s = 3.0;  // a camera gap up to this long is bridged by the IMU (a keyframe at the prediction)
  int local_map_keyframes = 12;   // keyframes whose points form the local map
  // Tracking health.
  int min_inliers = 15;           // fewer: visual tracking lost
  int recover_inliers = 30;       // needed to leave IMU-only prediction
  double imu_only_max_s = 5.0;    // then a new map
  // Keyframes (ORB-SLAM3 stereo-inertial).
  double kf_interval_before_init_s = 0.25, kf_interval_s = 0.5;
  double kf_inlier_ratio = 0.75;
  double kf_min_interval_s = 0.1;  // never closer (the window must span seconds, not frames)
  int kf_weak_inliers = 60;
  double kf_close_min_interval_s = 0.4;  // the ratio and close-point rules wait this long        // below: insert as soon as kf_min_interval_s allows
  int kf_close_tracked = 100, kf_close_creatable = 70;
  int new_points_min = 100;       // create at least this many stereo points per keyframe
  // IMU initialisation (map age [s], keyframes).
  double imu_init_s = 1.0, viba1_s = 5.0, viba2_s = 15.0;
  int imu_init_keyframes = 10;
  // The initialisation's BAs estimate one bias for the whole map (ORB-SLAM3's InitializeIMU)
  // under a zero-mean prior per stage 1, 2, 3 [rad/s], [m/s²]; 0: none. ORB-SLAM3 stereo:
  // information 1e2, 1, 0 (gyro) and 1e5, 1e5, 0 (accel). On a ground robot driving straight
  // the horizontal accelerometer bias trades off against tilt, so the accel prior stays on.
  // (The vertical bias is observed by every inertial factor and still follows the truth:
  // −0.017 against −0.018 m/s² on rosario_like_03.)
  double init_gyro_prior_sigma[3] = {0.1, 1.0, 0.0};
  double init_accel_prior_sigma[3] = {0.00316, 0.00316, 0.00316};
  // Standstill: median image motion of the tracked points [px] and IMU spread.
  double still_flow_px = 0.35, still_gyro_radps = 0.02, still_accel_mps2 = 0.08;
  double zero_velocity_sigma_mps = 0.01;
  double ref_velocity_sigma_mps = 0.05;  // prior on the reference frame's velocity in tracking
  // Anchor keyframes of a local BA (the one before the window, covisible older ones) when an
  // absolute reference observes the drift: a prior at their estimate instead of fixed [m, rad].
  double anchor_sigma_m = 0.05, anchor_sigma_rad = 0.003;
  // Keyframes kept with their features behind the newest (older ones are slimmed).
  int keep_features_keyframes = 40;
};

struct Context {
  RigConfig rig;
  SystemOptions options;
  RunLog* log = nullptr;
  Tuning tuning;
  camera::StereoPinhole<double> cam;
  SE3d T_B_C, T_C_B;
  Vec3<double> gravity_W;
  double th_depth_m = 0;  // close / far points

  std::mutex mutex;  // guards maps
  std::vector<std::unique_ptr<Map>> maps;

  // The IMU noise the estimator assumes: the sensor's with the gyro bias walk scaled
  // (LocalBA.gyro_walk_scale, config.hpp): rig.imu_noise by default, imu_noise_geo in the map
  // that tight mode's GNSS alignment geo-referenced (geo_map_id, set by GnssFusion; the map
  // keeps it through a GNSS outage, and the new map of a reset starts at the default). Read
  // them through imuNoise.
  imu::ImuNoise<double> imu_noise_geo;
  std::atomic<int> geo_map_id{-1};

  Context(const RigConfig& r, const SystemOptions& o, RunLog* l)
      : rig(r), options(o), log(l),
        cam(r.left.fx, r.left.fy, r.left.cx, r.left.cy, r.baseline_m, r.width, r.height, 0.1),
        T_B_C(r.T_B_C), T_C_B(r.T_B_C.inverse()), gravity_W(0, 0, -r.gravity_mps2),
        th_depth_m(r.th_depth_baselines * r.baseline_m), imu_noise_geo(r.imu_noise) {
    rig.imu_noise.gyro_random_walk *= r.gyro_walk_scale.value_or(RigConfig::kGyroWalkScaleVi);
    imu_noise_geo.gyro_random_walk *= r.gyro_walk_scale.value_or(RigConfig::kGyroWalkScaleGeo);
  }

  /// The IMU noise the estimator assumes in map `map_id` (see imu_noise_geo).
  const imu::ImuNoise<double>& imuNoise(int map_id) const {
    return map_id == geo_map_id.load() ? imu_noise_geo : rig.imu_noise;
  }

  void log_line(const JsonLine& l) {
    if (log) log->write(l);
  }
};

}  // namespace furrow::slam::detail
