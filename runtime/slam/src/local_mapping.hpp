#pragma once
// Local mapping (internal to furrow_slam), on its own thread: for each new keyframe, map-point
// culling, the local inertial bundle adjustment over the last N keyframes, the IMU
// initialisation stages, and releasing the features of keyframes no window will see again.
#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include "furrow/solver/problem.hpp"
#include "slam_context.hpp"

namespace furrow::slam::detail {

/// What a factor source (GNSS) sees of a bundle adjustment being built: the keyframes in the
/// problem, their pose blocks and whether they are free.
struct BaWindow {
  const Map* map = nullptr;           // read-only snapshot access (under the context lock)
  std::vector<int> kfs;               // keyframe ids in the problem, ascending
  std::vector<SE3d>* poses = nullptr; // pose of kfs[i] (the problem's memory)
  std::vector<solver::BlockId> pose_blocks;
  std::vector<bool> fixed;
};

/// Adds extra factors to a local BA (called twice: `collect` under the context lock to copy
/// what it needs, `add` without it to add residuals to the problem) and reads the result.
class BaFactorSource {
 public:
  virtual ~BaFactorSource() = default;
  virtual void collect(const Map& map, const std::vector<int>& kfs) = 0;
  virtual void add(solver::Problem<double>& problem, const BaWindow& window) = 0;
  /// After the solve: outlier marks, statistics (under the context lock).
  virtual void finish(Map& map, solver::Problem<double>& problem) = 0;
  /// True when the source's factors observe the map's absolute position (GNSS once aligned):
  /// the keyframes anchoring the window are then held by a prior instead of fixed (under the
  /// context lock, after `collect`).
  virtual bool observesDrift(const Map& map) const = 0;
  /// With `observesDrift`: the source's prior on one rigid correction of all the anchoring
  /// keyframes, in the right-perturbation coordinates [δφ; δt] (rad, m) of the anchor `ref_kf`
  /// (solver/problem.hpp's pose ⊕): the correction's mean (the anchor should move to
  /// T_W_ref ⊕ mean) and covariance. The BA then holds the anchors together and puts this
  /// prior on `ref_kf`; nullopt: each anchor gets the fixed-σ prior of the Tuning. Under the
  /// context lock, after `collect`, once per BA (it advances the source's own filter, which
  /// `finish` then tells how far the BA moved the anchor).
  struct AnchorPrior {
    Vec6<double> mean = Vec6<double>::Zero();
    Mat6<double> cov = Mat6<double>::Identity();
  };
  virtual std::optional<AnchorPrior> anchorPrior(const Map&, int /*ref_kf*/) { return std::nullopt; }
};

class LocalMapper {
 public:
  explicit LocalMapper(Context& ctx);
  ~LocalMapper();
  void start();
  void stop();
  void enqueue(int map_id, int kf);
  /// Blocks until every queued keyframe is processed.
  void waitIdle();
  void setFactorSource(BaFactorSource* s) { factors_ = s; }
  /// Called on the mapping thread, under the context lock, when keyframe `kf` is processed.
  std::function<void(Map& map, int kf)> on_keyframe;
  /// Called (on the mapping thread) after an IMU initialisation stage.
  std::function<void(int map_id, int stage)> on_imu_stage;

  struct BaResult {
    double ms = 0;
    int iterations = 0;
    int window = 0, fixed = 0, points = 0, observations = 0, removed = 0;
    int source_residuals = 0;  ///< residuals the factor source added (tight: the GNSS fixes' position residuals)
    int accepted = 0;          ///< accepted LM steps (of `iterations`, which also count rejected steps and failed solves)
    /// F = ½ Σρ before and after the solve (equal when no step was accepted; logged even when the
    /// status is not usable and the map was left as it was)
    double cost_initial = 0, cost_final = 0;
    std::string status;
  };

 private:
  void run();
  void process(int map_id, int kf);
  void cullPoints(Map& m, int kf);
  /// `init_stage` > 0: an IMU-initialisation BA towards that stage (one shared bias, the
  /// stage's bias priors); 0: a local BA (a bias per keyframe, random walks between them).
  BaResult bundleAdjust(int map_id, int first, int last, int iterations, bool inertial_only, int init_stage = 0);
  void slim(Map& m, int kf);
  void retireMap(Map& m);

  Context& ctx_;
  BaFactorSource* factors_ = nullptr;
  std::thread thread_;
  std::mutex qmutex_;
  std::condition_variable qcv_, idle_cv_;
  std::deque<std::pair<int, int>> queue_;
  bool busy_ = false, stop_ = false;
  std::atomic<bool> interrupt_{false};
};

}  // namespace furrow::slam::detail
