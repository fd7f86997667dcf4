#pragma once
/// @file
/// The loosely-coupled GNSS baseline (`--mode loose`): a pose graph of the stereo-inertial (VIO)
/// output and the GNSS fixes, optimised on its own while the VIO is unaware of it, in the manner
/// of VINS-Fusion's global fusion (Qin et al., `global_fusion/src/globalOpt.cpp`).
///
/// **Graph.** Per VIO segment (a VIO reset / new map id starts a new one; no factor crosses it):
/// - nodes T_E_B_k (body pose in the ENU frame E of the first accepted fix, `gnss/enu.hpp`), one
///   per associated fix (at the fix's stamp), one at the segment's first pose, and one whenever
///   the VIO has moved `node_spacing_m` or `node_spacing_s` since the last node (so that GNSS
///   dropouts keep a chain to smooth along);
/// - between consecutive nodes a relative-pose factor (`residuals/relative_pose.hpp`) with the
///   VIO's relative motion T_W_Bk⁻¹ T_W_Bk+1 and a random-walk noise per axis
///       σ_t² = σ_t0² + q_tm² d + q_ts² Δt,   σ_φ² = σ_φ0² + q_φm² d + q_φs² Δt
///   (d the VIO path length between the nodes [m], Δt [s]; q in m/√m, m/√s, rad/√m, rad/√s);
/// - per fix a GNSS position factor (`residuals/gnss_position.hpp`) at the antenna,
///   r = z_E - (R_E_Bk t_BA + t_E_Bk), with the fix covariance rotated into E and floored, a
///   Huber kernel and a χ² gate (a fix whose χ² exceeds `chi2_gate` after a solve is left out
///   of the next pass and of later solves until it falls back inside the gate; a gate that
///   would leave out half of a window's fixes or more is not applied, the estimate being the
///   suspect then);
/// - per node a gravity-direction prior R_E_Bkᵀ e_z = R_W_Bkᵀ e_z (σ `gravity_sigma_rad`): both W
///   and E are z-up, so the VIO's roll and pitch are kept while yaw and position are free.
///   VINS-Fusion leaves this out; it makes the graph well posed on a straight first row.
///
/// **Association** (`FixAssociation`): kInterpolate puts the node at the fix's own stamp with
/// the VIO pose interpolated geodesically between the two bracketing VIO poses (at most
/// `max_interpolation_gap_s` apart); kNearest attaches the fix to the nearest VIO pose within
/// `max_association_dt_s` (the fix then carries the time offset as a position error of
/// speed × offset). Fixes older than the newest VIO pose are associated at once; newer ones wait
/// for the next VIO pose. A fix with no VIO pose close enough is discarded (counted).
///
/// **Initialisation.** A segment is aligned once it has `align_min_fixes` associated fixes with
/// a horizontal spread ≥ `align_min_spread_m`: a 4-DoF (yaw + translation) Umeyama alignment
/// (`gnss/alignment.hpp`) of the fixes with the VIO antenna positions, repeated once without
/// the pairs outside the χ² gate; every node then starts at T_E_W · T_W_Bk.
///
/// **Cost.** The solver's reduced system is dense (6 per free node), so every solve is bounded:
/// online, every `optimize_every_n_fixes` associated fixes, the last `window_nodes` nodes are
/// free and the node before them is held fixed (≤ 2 passes of at most `max_iterations` LM
/// iterations and `max_time_s` each); `optimize()` (the final smoothing the benchmark uses)
/// solves a segment of ≤ `final_window_nodes` nodes at once, a longer one by `final_sweeps`
/// forward-then-backward sweeps of overlapping windows of `final_window_nodes` nodes (stride
/// half a window, neighbours of a window held fixed; in the first forward pass, as online, nodes
/// never solved start from the correction of the last solved node, and the node after a window
/// is free while unsolved). A window of W nodes costs about
/// (6W)³/3 flops per iteration for the Cholesky (W = 60: 1.6·10⁷).
///
/// **Output.** Each VIO pose gets the correction C = T_E_B · T_W_B⁻¹ of the nodes around it,
/// interpolated geodesically in SE(3) by the relative-noise variance accumulated between them
/// (poses before the first / after the last node take that node's C): the fused pose is
/// C · T_W_B. `addOdometry` returns the online pose through the segment's latest T_E_W (the C of
/// its newest node after the last solve), as VINS-Fusion publishes it; `trajectory()` after a
/// final `optimize()` is the smoothed result.
///
/// **Measured** (tests/runtime/test_loose_fusion.cpp, 264 m of 40 m rows and U-turns at 1.5 m/s,
/// VIO at 10 Hz drifting 1.5 mrad/m in yaw, fixes at 2 Hz, σ = 0.5 m): fused body-position RMS
/// 0.13 m against 0.88 m for the raw fixes and 1.4 m for the VIO after its best SE(3)
/// alignment; online output 0.33 m. With 5 % outliers of 5-30 m and a 30 s dropout: 0.12 m, every
/// outlier gated. From the alignment alone (no online solves), the final windowed sweeps come
/// within 5 mm RMS (11 mm max) of one solve of the whole 353-node graph; the relative noise
/// ×0.5 / ×2 raises the RMS to 0.22 / 0.15 m; without the gravity prior the run with faults
/// reaches 2.7 m (roll/pitch then float, and the 1 m antenna height turns them into
/// body-position errors). Association with σ = 5 cm fixes stamped 50 ms off the
/// 10 Hz frames: interpolation 0.029 m, nearest pose 0.081 m; with the σ = 0.5 m run above
/// 0.127 m against 0.146 m: hence kInterpolate by default. Online cost on that run: 382 LM passes
/// of a 40-node window, 9 ms mean, 38 ms max (x86-64, shared machine).
///
/// Not thread-safe: one caller (the tracking thread of `System`) feeds and reads it.
///
/// Bad input: `addOdometry` throws InvalidInput for a non-finite pose or a stamp beyond ±2⁶² ns,
/// and TimeOrderError for a stamp not after the previous one; `addFix` never throws and returns
/// why a fix was refused (non-finite position or stamp beyond ±2⁶² ns, covariance not finite/symmetric/positive definite — a zero covariance
/// is refused, not floored —, receiver-quality gate, stamp not after the previous fix).

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "furrow/common/types.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/gnss/fix.hpp"
#include "furrow/lie/se3.hpp"

namespace furrow::slam {

/// How a fix is tied to the VIO poses (see the file comment).
enum class FixAssociation : std::uint8_t {
  kInterpolate,  ///< node at the fix stamp, VIO pose interpolated between its neighbours
  kNearest,      ///< node at the nearest VIO pose within max_association_dt_s
};

struct LooseFusionOptions {
  Vec3<double> t_B_A_m = Vec3<double>::Zero();  ///< antenna lever arm in the body frame [m]

  // Relative factors: σ² = σ0² + q_m² · d [m] + q_s² · Δt [s], per axis.
  double rel_sigma_t0_m = 0.005;           ///< translation σ floor [m]
  double rel_sigma_t_per_sqrt_m = 0.03;    ///< translation random walk per metre travelled [m/√m]
  double rel_sigma_t_per_sqrt_s = 0.003;   ///< translation random walk per second [m/√s]
  double rel_sigma_rot0_rad = 0.0005;      ///< rotation σ floor [rad]
  double rel_sigma_rot_per_sqrt_m = 0.003; ///< rotation random walk per metre [rad/√m]
  double rel_sigma_rot_per_sqrt_s = 0.0003;///< rotation random walk per second [rad/√s]
  double gravity_sigma_rad = 0.01;         ///< σ of the roll/pitch prior from the VIO [rad]; ≤ 0: none

  // GNSS factors.
  double huber_sigma = 1.345;        ///< Huber threshold in units of σ; ≤ 0: plain least squares
  double chi2_gate = 16.27;          ///< χ²(3 dof) above which a fix is an outlier (99.9 %); ≤ 0: none
  double floor_sigma_h_m = 0.1;      ///< smallest horizontal σ used (covariance floor) [m]
  double floor_sigma_v_m = 0.2;      ///< smallest vertical σ used [m]
  gnss::FixQuality min_quality = gnss::FixQuality::kSingle;  ///< worse (and dead reckoning) refused
  int min_satellites = 4;            ///< refused below, when the receiver reports a count (> 0)
  double max_hdop = 5.0;             ///< refused above, when the receiver reports HDOP (> 0)

  // Association.
  FixAssociation association = FixAssociation::kInterpolate;
  double max_interpolation_gap_s = 0.5;  ///< kInterpolate: largest gap between the bracketing poses, ≤ 1e6 [s]
  double max_association_dt_s = 0.1;     ///< nearest pose within this (kNearest, and at segment ends), ≤ 1e6 [s]

  // Initial alignment.
  int align_min_fixes = 5;           ///< associated fixes before the segment is aligned
  double align_min_spread_m = 3.0;   ///< horizontal RMS spread of those fixes about their centroid [m]

  // Nodes and cost.
  double node_spacing_m = 5.0;       ///< a node at least every this VIO path length [m]
  double node_spacing_s = 5.0;       ///< ... and at least every this time [s]
  int optimize_every_n_fixes = 1;    ///< online solve after this many new associated fixes; ≤ 0: never
  int window_nodes = 40;             ///< free nodes of an online solve
  int max_iterations = 8;            ///< LM iterations per pass
  /// LM time budget per pass [s]: a safety cap (a 40-node pass takes ~10 ms); a pass that hits
  /// it makes the result depend on timing, so reproducible runs need it out of reach.
  double max_time_s = 0.5;
  int final_window_nodes = 60;       ///< free nodes per window of the final optimize()
  int final_sweeps = 2;              ///< forward + backward sweeps of the final optimize()
};

/// Why a fix was refused by addFix (kAccepted: queued or associated).
enum class FixStatus : std::uint8_t {
  kAccepted,
  kRejectedInvalid,     ///< non-finite latitude/longitude/height, |lat| > 90° or |t_ns| > 2⁶²
  kRejectedCovariance,  ///< covariance non-finite, non-symmetric or not positive definite
  kRejectedQuality,     ///< receiver-quality gate (fix type, satellites, HDOP)
  kRejectedTimeOrder,   ///< stamp not after the previous fix's
};
const char* toString(FixStatus s);

/// One output pose.
struct FusedPose {
  TimeNs t_ns = 0;
  int map_id = 0;
  SE3d T_E_B;           ///< body pose in the ENU frame of the first fix (or W when !in_enu)
  bool in_enu = false;  ///< false: the segment was never aligned, T_E_B is the VIO's T_W_B
};

struct LooseFusionStats {
  std::int64_t fixes_received = 0;
  std::int64_t fixes_associated = 0;   ///< tied to a node
  std::int64_t fixes_inlier = 0;       ///< associated and inside the χ² gate at the last solve
  std::int64_t fixes_outlier = 0;      ///< associated and outside the gate
  std::int64_t rejected_invalid = 0, rejected_covariance = 0, rejected_quality = 0, rejected_time_order = 0;
  std::int64_t rejected_no_pose = 0;   ///< no VIO pose close enough in time
  int segments = 0, aligned_segments = 0, nodes = 0;
  int solves = 0;                      ///< LM passes
  double solve_time_total_s = 0, solve_time_max_s = 0;
};

class LooseFusion {
 public:
  /// @throws InvalidInput on a non-finite lever arm or a non-positive σ, spacing or window.
  explicit LooseFusion(const LooseFusionOptions& options = {});

  /// Adds the VIO pose of one frame (strictly increasing stamps). A map_id different from the
  /// previous pose's starts a new segment. Returns the online pose C_latest · T_W_B in E, or
  /// nullopt while the segment is not aligned.
  /// @throws InvalidInput on a non-finite pose, TimeOrderError on a stamp not after the last.
  std::optional<SE3d> addOdometry(TimeNs t_ns, const SE3d& T_W_B, int map_id = 0);

  /// Adds a GNSS fix (any order relative to the VIO poses; fix stamps strictly increasing).
  FixStatus addFix(const gnss::Fix& fix);

  /// Final smoothing of every segment (associates the fixes still waiting, aligns segments that
  /// can be, then the bounded full solve of the file comment).
  void optimize();

  /// The fused body pose for every VIO pose so far, in time order.
  std::vector<FusedPose> trajectory() const;

  /// The ENU frame E (anchored at the first accepted fix); not anchored before it.
  const gnss::LocalEnu& enu() const { return enu_; }
  /// The latest T_E_W of the segment of `map_id` (its last segment), nullopt if not aligned.
  std::optional<SE3d> T_E_W(int map_id) const;

  LooseFusionStats stats() const;
  const LooseFusionOptions& options() const { return opt_; }

 private:
  struct FixRecord {
    TimeNs t_ns;
    Vec3<double> z_E_m;      ///< fix in E [m]
    Mat3<double> sqrt_info;  ///< upper-triangular L, Lᵀ L = Σ⁻¹ [1/m]
    bool inlier = true;
  };
  struct PoseRecord {
    TimeNs t_ns;
    SE3d T_W_B;
    double s_m;  ///< VIO path length since the segment start [m]
  };
  struct Node {
    TimeNs t_ns;
    SE3d T_W_B;  ///< VIO pose at the node
    double s_m;
    SE3d T_E_B;  ///< estimate
    std::vector<FixRecord> fixes;
    bool solved = false;  ///< free in at least one solve
  };
  struct Segment {
    int map_id = 0;
    std::vector<PoseRecord> poses;
    std::vector<Node> nodes;  ///< in time order
    bool aligned = false;
    SE3d T_E_W;               ///< latest correction (online output)
    int fixes_since_solve = 0;
    int fixes = 0;
  };

  void associate(const FixRecord& f);
  void attach(Segment& seg, const FixRecord& f, const PoseRecord& at);
  void afterNewFix(Segment& seg);
  bool tryAlign(Segment& seg);
  /// Solves nodes [begin, end) with the node before (and, if hold_next, after) held fixed.
  void solveRange(Segment& seg, int begin, int end, bool hold_next = true);
  SE3d correctionAt(const Segment& seg, TimeNs t_ns, double s_m) const;
  double driftCoordinate(TimeNs t_ns, double s_m) const;

  LooseFusionOptions opt_;
  gnss::LocalEnu enu_;
  std::vector<Segment> segments_;
  std::deque<FixRecord> pending_;  ///< fixes newer than the newest VIO pose
  std::optional<TimeNs> last_fix_t_ns_;
  LooseFusionStats stats_;
};

}  // namespace furrow::slam
