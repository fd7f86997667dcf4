#pragma once
// The tightly-coupled GNSS fusion of Cremona et al. 2023 (internal to furrow_slam): fixes are
// gated, associated with keyframes by time, anchored in the local ENU frame A0 at the first
// associated fix after IMU initialisation, aligned to W by Umeyama on the first fixes, and
// added to the local inertial BA as the core's GNSS position factor with a robust kernel.
// Beyond the paper: receiver-quality gate, covariance floor, χ² gating of innovations against
// the current estimate (reopened after 30 s of rejections), an optional random-walk GNSS bias
// state, re-anchoring on every new map, and the anchors of the window under the prior of a
// filter of the fixes that left it (a correction of the map's past: rotation, translation,
// odometry scale).
#include <deque>
#include <mutex>
#include <optional>
#include "furrow/gnss/alignment.hpp"
#include "furrow/gnss/correction_filter.hpp"
#include "furrow/gnss/covariance.hpp"
#include "furrow/gnss/covariance_scale.hpp"
#include "furrow/gnss/enu.hpp"
#include "local_mapping.hpp"

namespace furrow::slam::detail {

struct GnssOptions {
  double assoc_max_dt_s = 0.3;     // fix ↔ keyframe time threshold [s]
  bool propagate = true;           // carry the fix to the keyframe time with the keyframe velocity
  gnss::CovarianceConfig covariance{5.0, 10.0, 0.15, 0.25};  // defaults, floors [m]
  double huber_sigma = 2.7955;     // √7.815 (3 dof, 95 %)
  double gate_chi2 = 16.27;        // innovation gate (3 dof, 99.9 %)
  // The gate reopens after the newest keyframe's fixes were refused for this long: the estimate,
  // not the receiver, is then the suspect. Long enough for a wrong RTK-fixed episode (tested:
  // 10 s) to stay out; a count of 8 keyframes let it in.
  double regate_after_s = 30.0;
  int min_satellites = 4;
  double max_hdop = 5.0;
  // R_A0_W from the first 20 pairs. The paper fits SE(3); with W gravity-aligned by the IMU
  // only yaw is unknown, and the 4-DoF fit is far better conditioned on a field's flat,
  // nearly straight first metres (measured: see the issue note).
  // Wait until yaw is observable to better than max_yaw_std_deg: a 2° error there is 1.7 m
  // at 50 m from the origin, which the local BA cannot undo once R_A0_W is held.
  gnss::AlignmentConfig alignment{gnss::AlignmentModel::kPositionYaw, 20, 8.0, 0.5, 0.5};
  bool origin_from_alignment = true;  // A0's origin in W from the fit (false: the paper's first fix)
  // Refit R_A0_W (and the origin) on all pairs whenever their number has grown by this factor
  // since the last fit; <= 1: held after the first fit (the paper).
  double realign_growth = 0.0;
  // Estimate the receiver's bias in A0 in the anchor filter (kFilter only): a first-order
  // Gauss-Markov process of stationary σ horizontal, vertical [m] and correlation time [s].
  bool bias_state = false;
  double bias_sigma_h_m = 0.5, bias_sigma_v_m = 1.5, bias_tau_s = 120.0;
  // Scale the receiver's covariance by how much it understates its error, estimated from each
  // fix's innovation when it first enters a local BA (before the BA fits the map to it), with
  // the anchor filter's uncertainty (furrow/gnss/covariance_scale.hpp; kFilter only). The
  // scale applies in the window's factors, their gate and the filter.
  bool adapt_covariance = false;
  // The anchors of a local BA: held fixed (the paper), a fixed σ each (Tuning::anchor_sigma_*),
  // or one rigid correction under the prior of a filter of the fixes that left the window
  // (anchorPrior; furrow/gnss/correction_filter.hpp).
  GnssAnchorPrior anchor_prior = GnssAnchorPrior::kFilter;
  // Drift of the stereo-inertial map that filter assumes, as random walks of the correction:
  // horizontal, vertical [m/√s], yaw, roll/pitch [rad/√s], and the odometry's scale error
  // [1/√s] from an initial σ [-] (drift_scale 0: no scale in the correction). The map's yaw
  // drifts at its gyro-z bias error (up to 9e-4 rad/s measured on the generated set) and its
  // scale by 0.5-1 % per row; chosen on the six generated sequences (issue 7 note, session 9).
  double drift_h_m = 0.01, drift_v_m = 0.003, drift_yaw_rad = 1e-3, drift_tilt_rad = 2e-5;
  double drift_scale = 3e-4, initial_scale_sigma = 0.01;
  // The filter's initial σ as a fraction of the alignment fit's σ (gnss_fusion.cpp, tryAlign).
  // Measured on the 20 s smoke sequence (ATE, vi 0.0085 m), with the filter of session 8 (no
  // mean): 1 → 0.086 m, 0.1 → 0.012 m, 0.01 → 0.010 m.
  double filter_initial_sigma_scale = 0.01;
};

class GnssFusion final : public BaFactorSource {
 public:
  GnssFusion(Context& ctx, const GnssOptions& options);

  /// A fix from the sensor stream (tracking thread). Returns false with `why` when it is
  /// rejected at the door (bad covariance, receiver quality).
  bool addFix(const gnss::Fix& fix, std::string& why);
  /// Associates the waiting fixes with keyframe `kf` and its predecessor (mapping thread,
  /// under the context lock); anchors A0 and aligns when due.
  void onKeyframe(Map& m, int kf);

  void collect(const Map& map, const std::vector<int>& kfs) override;
  void add(solver::Problem<double>& problem, const BaWindow& window) override;
  void finish(Map& map, solver::Problem<double>& problem) override;
  bool observesDrift(const Map& map) const override;
  std::optional<AnchorPrior> anchorPrior(const Map& map, int ref_kf) override;

  /// The geo-reference of a map, once aligned.
  struct GeoFrame {
    int map_id = -1;
    gnss::Geodetic anchor;   // A0 origin (antenna at the first fix)
    SO3<double> R_A0_W;
    Vec3<double> p_W_A0 = Vec3<double>::Zero();
    Vec3<double> bias_A0 = Vec3<double>::Zero();
  };
  std::optional<GeoFrame> geoFrame(int map_id) const;

  struct Stats {
    std::int64_t received = 0, rejected_input = 0, before_init = 0, no_keyframe = 0, attached = 0;
    std::int64_t used = 0, gated = 0, anchors = 0;
  };
  Stats stats() const;

 private:
  struct MapState {
    int map_id = -1;
    bool anchored = false, aligned = false;
    gnss::LocalEnu enu;
    SE3d T_W_B0;
    Vec3<double> p_W_A0 = Vec3<double>::Zero();
    SO3<double> R_A0_W;
    std::vector<std::pair<int, int>> attached;  // (kf, index in kf.gnss) in time order
    TimeNs gated_since_ns = -1;  // keyframe time from which the newest fixes were all gated
    std::string last_refusal;
    std::size_t aligned_pairs = 0;  // pairs at the last (re)alignment
    // Anchor filter: the correction (rotation, translation, odometry scale) that the fixes of
    // the map's past (keyframes below absorbed_below) ask of its current estimate, and the
    // receiver's bias (furrow/gnss/correction_filter.hpp).
    // ref_kf / T_W_Bref_start: the reference anchor of the BA in flight and its pose before it.
    gnss::RigidCorrectionFilter<double> filter;
    int ref_kf = -1;
    SE3d T_W_Bref_start;
    int absorbed_below = 0;
    int absorbs = 0;  // folds into the filter (its log line every 10th)
    // The receiver's covariance scale (adapt_covariance); a new map starts again at 1, as it
    // starts the filter again.
    gnss::CovarianceScale<double> cov_scale;
    int scored_below = 0;                     // keyframes whose fixes have been scored for it
  };
  struct Item {
    int kf, index;
    Vec3<double> z;      // in A0, carried to the keyframe time
    Mat3<double> cov;
  };
  void attach(Map& m, int kf, const gnss::Fix& fix);
  void tryAlign(const Map& m);
  void absorb(const Map& m, int below);

  Context& ctx_;
  GnssOptions opt_;
  mutable std::mutex mutex_;  // guards pending_, stats_, maps_ (with the context lock held or not)
  std::deque<gnss::Fix> pending_;
  std::vector<MapState> maps_;
  Stats stats_;
  // Per BA (mapping thread only).
  std::vector<Item> items_;
  std::vector<solver::ResidualId> rids_;
  int ba_map_ = -1;
  TimeNs ba_t_ns_ = 0;
  int ba_first_free_ = -1;  // oldest free keyframe of the BA being built
  bool ba_gate_open_ = false;  // the χ² gate reopened for this BA (regate_after_s)
};

}  // namespace furrow::slam::detail
