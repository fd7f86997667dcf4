#pragma once
// The SLAM's map (internal to furrow_slam): keyframes with their features and IMU
// preintegration, map points with their observations, shared by tracking and local mapping
// under one mutex. Keyframe i is kfs[i] for good; map point j is points[j] until it is retired,
// and its slot may hold a new point Map::kPointReuseKeyframes keyframes later.
#include <array>
#include <bit>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>
#include <opencv2/core.hpp>
#include "furrow/gnss/fix.hpp"
#include "furrow/imu/preintegration.hpp"
#include "furrow/state/nav_state.hpp"

namespace furrow::slam::detail {

using Descriptor = std::array<std::uint64_t, 4>;  // 256-bit ORB descriptor

inline int hamming(const Descriptor& a, const Descriptor& b) {
  return std::popcount(a[0] ^ b[0]) + std::popcount(a[1] ^ b[1]) + std::popcount(a[2] ^ b[2]) +
         std::popcount(a[3] ^ b[3]);
}

/// One ORB feature of the left image, with its stereo match.
struct Feature {
  float u = 0, v = 0;     // left pixel [px]
  float u_right = -1;     // matched right column [px], < 0 when none
  float depth_m = -1;     // stereo depth [m], < 0 when none
  int octave = 0;
  Descriptor desc{};
};

/// The features of a frame and a grid over them for radius searches.
struct FrameFeatures {
  std::vector<Feature> f;
  static constexpr int kCell = 16;  // grid cell [px]
  int cols = 0, rows = 0;
  std::vector<std::vector<int>> grid;

  void buildGrid(int width, int height) {
    cols = (width + kCell - 1) / kCell;
    rows = (height + kCell - 1) / kCell;
    grid.assign(static_cast<std::size_t>(cols * rows), {});
    for (int i = 0; i < static_cast<int>(f.size()); ++i) {
      const int c = std::clamp(static_cast<int>(f[i].u) / kCell, 0, cols - 1);
      const int r = std::clamp(static_cast<int>(f[i].v) / kCell, 0, rows - 1);
      grid[static_cast<std::size_t>(r * cols + c)].push_back(i);
    }
  }
  template <typename Fn>
  void forEachInRadius(double u, double v, double radius, Fn&& fn) const {
    if (cols == 0) return;
    const int c0 = std::max(0, static_cast<int>((u - radius) / kCell));
    const int c1 = std::min(cols - 1, static_cast<int>((u + radius) / kCell));
    const int r0 = std::max(0, static_cast<int>((v - radius) / kCell));
    const int r1 = std::min(rows - 1, static_cast<int>((v + radius) / kCell));
    const double r2 = radius * radius;
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c)
        for (int i : grid[static_cast<std::size_t>(r * cols + c)]) {
          const double du = f[i].u - u, dv = f[i].v - v;
          if (du * du + dv * dv <= r2) fn(i);
        }
  }
};

struct MapPoint {
  Vec3<double> p_W = Vec3<double>::Zero();
  Descriptor desc{};
  std::vector<std::pair<int, int>> obs;  // (keyframe, feature)
  int first_kf = 0;
  int visible = 1, found = 1;            // ORB-SLAM's found ratio counters
  bool bad = false;
};

/// A GNSS fix attached to a keyframe, already in the map's A0 frame.
struct GnssObservation {
  TimeNs t_ns = 0;
  Vec3<double> z_A0_m = Vec3<double>::Zero();  // antenna position in A0 (ENU) [m]
  Mat3<double> cov_m2 = Mat3<double>::Identity();
  bool outlier = false;
};

struct KeyFrame {
  int id = 0;
  TimeNs t_ns = 0;
  NavStated state;
  FrameFeatures feats;
  std::vector<int> mp;  // map point per feature, -1 none
  // Preintegration from the previous keyframe to this one: none for the map's first, and freed
  // (1.2 KB plus 104 B per IMU interval) once the keyframe is slim and the IMU initialisation over.
  std::unique_ptr<imu::ImuPreintegration<double>> pre;
  bool stationary = false;  // the robot stood still over the interval from the previous keyframe
  bool slim = false;        // features released (outside every window)
  std::vector<GnssObservation> gnss;

  /// Releases the features and their map-point links (LocalMapper::slim, retireMap).
  void releaseFeatures() {
    feats = FrameFeatures();
    std::vector<int>().swap(mp);
    slim = true;
  }
};

/// A map. Its memory is bounded on a long run: keyframes outside every window release their
/// features (LocalMapper::slim) and, once the IMU initialisation no longer re-optimises the
/// whole map, their preintegration; a retired point's slot is reused for a new point. What
/// stays per keyframe is its state and GNSS observations (0.3 KB + 112 B per fix): the trajectory.
struct Map {
  /// Keyframes inserted after a point's retirement before its slot is reused. Only the mapper
  /// retires and only the tracker adds points; neither keeps a retired id past a keyframe
  /// insertion: the tracker checks its ids against `bad` every frame (localMap, insertKeyframe)
  /// and inserts at most one keyframe per frame, and the mapper holds ids only inside one BA
  /// (which skips bad points). One insertion would do; 20 is a margin.
  static constexpr int kPointReuseKeyframes = 20;

  int id = 0;
  TimeNs t_created_ns = 0;
  std::vector<KeyFrame> kfs;
  std::vector<MapPoint> points;
  int imu_stage = 0;      // 0 none, 1 initialised, 2 VIBA1, 3 VIBA2
  std::int64_t version = 0;  // increments when local mapping changes keyframe states
  int live_points = 0;
  std::int64_t points_created = 0;
  std::deque<std::pair<int, int>> free_points;  // retired (point id, kfs.size() then), oldest first
  int slim_upto = 0;       // keyframes [0, slim_upto) are slim, the others keep their features
  int pre_freed_upto = 0;  // keyframes [0, pre_freed_upto) have no preintegration any more
  int with_pre = 0;        // keyframes holding a preintegration
  bool retired = false;    // a newer map took over: features, points, preintegrations freed

  /// Marks point `id` bad and queues its slot for reuse; the caller has already cleared the
  /// keyframes' links to it (KeyFrame::mp).
  void retirePoint(int pid) {
    MapPoint& p = points[static_cast<std::size_t>(pid)];
    if (p.bad) return;
    p.bad = true;
    p.obs.clear();
    p.obs.shrink_to_fit();
    --live_points;
    free_points.emplace_back(pid, static_cast<int>(kfs.size()));
  }
  /// Stores a new point (in a retired slot when one is old enough) and returns its id.
  int addPoint(MapPoint&& p) {
    ++live_points;
    ++points_created;
    if (!free_points.empty() && free_points.front().second + kPointReuseKeyframes <= static_cast<int>(kfs.size())) {
      const int pid = free_points.front().first;
      free_points.pop_front();
      points[static_cast<std::size_t>(pid)] = std::move(p);
      return pid;
    }
    points.push_back(std::move(p));
    return static_cast<int>(points.size()) - 1;
  }
};

}  // namespace furrow::slam::detail
