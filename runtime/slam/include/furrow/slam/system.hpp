#pragma once
/// @file
/// The GNSS-stereo-inertial SLAM system: the one object a dataset player or the live runtime
/// feeds, in time order, with IMU samples, rectified stereo pairs and GNSS fixes.
///
///     slam::System slam(rig, options, &log);
///     while (auto e = source.next()) slam.add(*e);   // tracking runs inside add(stereo)
///     slam.finish();                                 // waits for local mapping
///
/// Threads: tracking runs on the caller's thread inside `add(StereoImages)`; local mapping
/// (keyframe insertion, map points, the local inertial BA) runs on its own thread. With
/// `deterministic = true` tracking waits for the mapper after each new keyframe, so the same
/// input gives the same output; otherwise the mapper's BA is interrupted by new keyframes (as
/// on a robot).
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>
#include "furrow/slam/config.hpp"
#include "furrow/slam/run_log.hpp"
#include "furrow/slam/sensor_source.hpp"
#include "furrow/state/nav_state.hpp"

namespace furrow::slam {

/// How GNSS is used (Cremona et al. 2023 compare the three).
enum class FusionMode : std::uint8_t {
  kVi,     ///< stereo-inertial only, GNSS ignored (the paper's ORB-SLAM3 column)
  kLoose,  ///< stereo-inertial, then a separate pose graph with GNSS (VINS-Fusion style)
  kTight,  ///< GNSS position factors inside the local inertial BA (the paper's method)
};
const char* toString(FusionMode m);
/// Parses "vi", "loose", "tight"; throws InvalidInput otherwise.
FusionMode parseFusionMode(const std::string& s);

/// Tracking state of the last frame.
enum class TrackingState : std::uint8_t {
  kWaitingForImu,  ///< no IMU data yet to start from
  kOk,             ///< tracked against the map
  kImuOnly,        ///< visual tracking lost, pose predicted with the IMU
  kLost,           ///< lost for too long: the map is reset or a new one started
};
const char* toString(TrackingState s);

struct SystemOptions {
  FusionMode mode = FusionMode::kVi;
  /// Tracking waits for local mapping after each keyframe (reproducible output).
  bool deterministic = true;
  /// false: frames() and trajectory() hold only the newest frame, for a long live run that
  /// streams its frames through on_frame (memory stays flat). Loose mode keeps them all (its
  /// pose graph re-expresses every frame at the end).
  bool keep_frames = true;
};

/// The estimate of one processed frame.
struct FramePose {
  TimeNs t_ns = 0;
  NavStated state;       ///< body (IMU) state in the world frame W of its map
  int map_id = 0;        ///< increments at every reset / new map
  TrackingState tracking = TrackingState::kWaitingForImu;
  bool keyframe = false;
};

class System {
 public:
  System(const RigConfig& rig, const SystemOptions& options, RunLog* log = nullptr);
  ~System();
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  /// Feeds one event (dispatches on its type). Events must come in time order; an event older
  /// than the last one of its sensor is logged and dropped.
  void add(const SensorEvent& e);
  void addImu(const imu::ImuSampled& s);
  /// Tracks one stereo pair; returns its estimate (also passed to `on_frame`).
  FramePose addStereo(const StereoImages& images);
  void addGnss(const gnss::Fix& fix);

  /// Waits until local mapping has processed every queued keyframe (and, in loose mode, runs
  /// the final global optimisation).
  void finish();

  /// Called on the tracking thread after every processed frame.
  std::function<void(const FramePose&)> on_frame;

  /// Every processed frame (the estimate when it was tracked); only the newest one with
  /// SystemOptions::keep_frames false.
  const std::vector<FramePose>& frames() const;
  /// The keyframes of all maps with their current (optimised) states, in time order.
  std::vector<FramePose> keyframes() const;
  /// The online output of the mode, one pose per tracked frame in time order, as a robot would
  /// have had it at the frame's time: `vi`/`tight` the tracked frames in W; `loose` each frame
  /// through the pose graph's then-latest T_E_W, in E, as VINS-Fusion's global fusion publishes
  /// it (frames before a segment's first alignment take that first T_E_W).
  std::vector<FramePose> trajectory() const;
  /// The offline (smoothed) output after `finish()`: `vi`/`tight` the keyframes as the map holds
  /// them at the end (`keyframes()`); `loose` the pose graph's final smoothed pose of every frame.
  std::vector<FramePose> smoothedTrajectory() const;

  /// Where the trajectory of a map sits on the Earth, once GNSS is aligned (tight: the
  /// paper's A0 and R_A0_W; loose: the pose graph's ENU frame E).
  struct GeoReference {
    int map_id = 0;
    double lat_deg = 0, lon_deg = 0, h_m = 0;  ///< origin of the ENU frame (WGS84)
    SE3d T_E_W;                                ///< world (map) frame → ENU frame [m]
  };
  /// The geo-reference of the newest map that has one (nullopt in vi mode or before alignment).
  std::optional<GeoReference> geoReference() const;

  struct Stats {
    std::int64_t frames = 0, keyframes = 0, map_points = 0, resets = 0;
    std::int64_t gnss_fixes = 0;      ///< fixes received
    std::int64_t gnss_rejected = 0;   ///< refused at the door (covariance, quality, time order)
    std::int64_t gnss_attached = 0;   ///< associated with a keyframe (tight) / a pose (loose)
    std::int64_t gnss_unattached = 0; ///< no keyframe near in time, or before IMU initialisation
    std::int64_t gnss_factor_uses = 0;///< GNSS residuals added over all BAs (tight; the IMU initialisation's too)
    std::int64_t gnss_gated = 0;      ///< residuals refused by the χ² innovation gate (tight)
    bool imu_initialised = false;
    // Memory held by the maps (a long run stays bounded):
    std::int64_t points_created = 0;        ///< map points ever created
    std::int64_t point_slots = 0;           ///< stored points: live + retired awaiting reuse
    std::int64_t keyframes_with_features = 0;     ///< not slimmed (inside the feature window)
    std::int64_t keyframes_with_preintegration = 0;  ///< holding their IMU preintegration
  };
  Stats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace furrow::slam
