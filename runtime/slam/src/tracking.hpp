#pragma once
// Tracking (internal to furrow_slam): ORB features and stereo matching of each pair, the IMU
// prediction, matching the local map by projection, the motion-only visual-inertial
// optimisation of the frame, keyframe decisions, loss handling and new maps.
#include <deque>
#include <functional>
#include <optional>
#include <unordered_map>
#include "furrow/slam/orb_extractor.hpp"
#include "slam_context.hpp"

namespace furrow::slam::detail {

class Tracker {
 public:
  /// `insert_keyframe(map, kf)` is called after a keyframe was added to the map (under no lock).
  Tracker(Context& ctx, std::function<void(int map_id, int kf)> keyframe_inserted,
          std::function<void()> new_map_started);

  /// Tracks one pair. `imu` holds the samples covering [previous frame, this frame] (possibly
  /// with held end samples); `t_imu_first` is the first IMU time ever seen (or nullopt).
  FramePose track(const StereoImages& images, const std::vector<imu::ImuSampled>& imu,
                  const std::vector<imu::ImuSampled>& recent_imu);

  TimeNs lastFrameTime() const { return last_.t_ns; }
  bool hasFrame() const { return have_last_; }

 private:
  struct Candidate {
    int id;
    Vec3<double> p_W;
    Descriptor desc;
  };
  struct FrameState {
    TimeNs t_ns = 0;
    NavStated state;
    FrameFeatures feats;
    std::vector<int> mp;
    std::unordered_map<int, std::pair<float, float>> seen_uv;  // map point → pixel in this frame
  };

  FrameFeatures extract(const StereoImages& images);
  void startMap(FrameState& f, const std::vector<imu::ImuSampled>& recent_imu, bool keep_state);
  std::vector<Candidate> localMap(const Map& map) const;
  int matchByProjection(const FrameState& f, const std::vector<Candidate>& cands, double radius,
                        std::vector<int>& mp, std::vector<int>& dist) const;
  // Motion-only optimisation; returns the number of inliers and clears outlier matches.
  int optimizeFrame(FrameState& f, const NavStated& ref, const imu::ImuPreintegration<double>* pre,
                    const imu::ImuNoise<double>& noise, const std::vector<Candidate>& cands, bool stationary);
  bool needKeyframe(const FrameState& f, int inliers, bool stationary, const Map& map) const;
  void insertKeyframe(FrameState& f, bool stationary);
  double medianFlow(const FrameState& f) const;

  Context& ctx_;
  std::function<void(int, int)> keyframe_inserted_;
  std::function<void()> new_map_started_;
  OrbExtractor left_extractor_, right_extractor_;

  bool have_last_ = false;
  FrameState last_;
  std::optional<imu::ImuPreintegration<double>> pre_kf_;     // last keyframe → now
  std::optional<imu::ImuPreintegration<double>> pre_frame_;  // last frame → now
  std::int64_t map_version_seen_ = -1;
  int last_kf_ = -1;
  int ref_kf_points_ = 0;
  TrackingState state_ = TrackingState::kWaitingForImu;
  TimeNs lost_since_ns_ = 0;
  bool fresh_map_ = false;  // the next frame is a new map's first after its keyframe
  std::int64_t frame_count_ = 0;
};

}  // namespace furrow::slam::detail
