#pragma once
/// @file
/// Trajectory error metrics, computed the way the reference tool evo (M. Grupp,
/// github.com/MichaelGrupp/evo) does, so numbers can be compared across tools:
///
/// - association by time stamp: for each stamp of the shorter trajectory, the nearest stamp of
///   the longer one (after adding `offset_s` to the estimate's stamps), kept when within `max_dt_s`;
/// - alignment of the estimate onto the reference: SE(3) / Sim(3) Umeyama on the positions,
///   4-DoF position+yaw (z up), first-pose (origin), or none;
/// - APE: per pose ||t_est - t_ref|| (translation) or the angle of R_refᵀ R_est (rotation);
/// - RPE: E_ij = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j) for consecutive pairs chosen on the estimate by
///   index step (frames) or accumulated path length (metres); translation norm or angle of E_ij
///   (inverses by transposing the rotation block, as evo's se3_inverse);
/// - statistics: rmse, mean, median, std (population), min, max, sse.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "furrow/eval/trajectory.hpp"

namespace furrow::eval {

enum class AlignMode { kSe3, kSim3, kPosYaw, kOrigin, kNone };
AlignMode parseAlignMode(const std::string& s);  ///< se3 sim3 posyaw origin none
const char* toString(AlignMode m);

enum class Relation { kTranslation, kRotationDeg };
Relation parseRelation(const std::string& s);  ///< trans | rot (degrees)
const char* toString(Relation r);

enum class DeltaUnit { kFrames, kMeters };
DeltaUnit parseDeltaUnit(const std::string& s);  ///< frames | m

struct ErrorStats {
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0, sse = 0;
  std::size_t n = 0;
};
/// Statistics of an error vector (throws InvalidInput when empty).
ErrorStats computeStats(const std::vector<double>& e);

/// Index pairs (ref, est) of associated poses.
struct Matches {
  std::vector<std::size_t> ref, est;
  std::size_t size() const { return ref.size(); }
};
/// Associate by time stamp (see the file comment). Without stamps on either side, poses are
/// matched by index and the sizes must agree. Throws InvalidInput when nothing matches.
Matches associate(const Trajectory& ref, const Trajectory& est, double max_dt_s, double offset_s = 0.0);

/// The transform applied to the estimate: p_aligned = scale · R · p + t, R_aligned = R · R_est.
struct AlignInfo {
  AlignMode mode = AlignMode::kNone;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double scale = 1.0;
  double rms_m = 0.0;  ///< position residual RMS on the pairs used [m]
  std::size_t n_used = 0;
};

/// Align `est` onto `ref` (already associated: same size, pose i ↔ pose i) in place, using the
/// first `n_first` poses (all when 0). Throws InvalidInput on degenerate geometry.
AlignInfo alignTrajectory(const Trajectory& ref, Trajectory& est, AlignMode mode, std::size_t n_first = 0);

struct ApeOptions {
  AlignMode align = AlignMode::kSe3;
  Relation relation = Relation::kTranslation;
  double max_dt_s = 0.01;
  double offset_s = 0.0;
  std::size_t n_align = 0;  ///< align on the first N associated poses only (0 = all)
};

struct ApeResult {
  std::vector<double> t_s;      ///< reference stamps of the associated poses [s]
  std::vector<double> error;    ///< per pose [m] or [deg]
  ErrorStats stats;
  AlignInfo align;
  Trajectory ref, est;          ///< associated ref and aligned est (for plots/exports)
};
ApeResult computeApe(const Trajectory& ref, const Trajectory& est, const ApeOptions& opt);

struct RpeOptions {
  double delta = 1.0;
  DeltaUnit unit = DeltaUnit::kFrames;
  Relation relation = Relation::kTranslation;
  AlignMode align = AlignMode::kNone;
  double max_dt_s = 0.01;
  double offset_s = 0.0;
  bool all_pairs = false;  ///< frames only: every i with i + delta in range, not consecutive blocks
};

struct RpeResult {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;  ///< indices into the associated poses
  std::vector<double> t_s;    ///< reference stamp of the second pose of each pair [s]
  std::vector<double> error;
  ErrorStats stats;
  AlignInfo align;
};
RpeResult computeRpe(const Trajectory& ref, const Trajectory& est, const RpeOptions& opt);

/// Consecutive pairs as evo picks them: by index step, or where the path length accumulated
/// along `poses` since the previous pick reaches `delta` metres (the first pick is the first
/// such pose, not pose 0).
std::vector<std::pair<std::size_t, std::size_t>> selectPairs(const std::vector<Eigen::Matrix4d>& poses,
                                                            double delta, DeltaUnit unit, bool all_pairs);

/// How the error returns after an outage (a span without some sensor, e.g. GNSS fixes).
///
/// With e(t) the per-pose APE of one run (whole-run alignment, as computeApe gives it) and an
/// outage [a, b):
/// - level L = mean of e over the poses in [a - before_s, a), the error the run had before it;
/// - bound B = (1 + rel) · L + abs_m (rel = 0.25: issue 8's fault tolerance; abs_m keeps a level
///   near zero from asking the impossible);
/// - recovery time = t_k - b for the first pose k with t_k >= b from which every pose up to
///   t_k + hold_s has e <= B (0 when the error is within B at the first pose after the outage);
///   none when the run ends before such a stretch;
/// - peak = the largest e from a to the recovery (to the run's end when none).
struct RecoveryOptions {
  double before_s = 10.0;  ///< span before the outage that sets the level [s]
  double hold_s = 5.0;     ///< the error stays within the bound this long to count [s]
  double rel = 0.25;       ///< relative margin over the level [-]
  double abs_m = 0.02;     ///< absolute margin [m] (or [deg] for a rotation APE)
  /// An outage without a pose in the span before it or after it: a result with `skipped` set
  /// (true) instead of an InvalidInput for the whole call (false).
  bool skip_unmeasurable = false;
};

struct OutageRecovery {
  double start_s = 0, end_s = 0;  ///< the outage [a, b), stamps of the reference [s]
  double level_m = 0;             ///< L [m]
  double bound_m = 0;             ///< B [m]
  double end_error_m = 0;         ///< e at the first pose at or after b [m]
  double peak_m = 0;              ///< see RecoveryOptions; non-finite errors left out [m]
  std::optional<double> recovery_s;  ///< time from b to the recovery [s]; none: not in this run
  std::string skipped;            ///< why it could not be measured (skip_unmeasurable); empty otherwise
};

/// Recovery after each outage, from the per-pose errors `error` at the stamps `t_s` (increasing;
/// computeApe's `t_s` and `error`). Throws InvalidInput for an empty or reversed outage, one
/// without a pose in the level span before it or after it (unless skip_unmeasurable), or options
/// that are not finite and non-negative (hold_s, before_s > 0).
std::vector<OutageRecovery> computeRecovery(const std::vector<double>& t_s, const std::vector<double>& error,
                                            const std::vector<std::pair<double, double>>& outages,
                                            const RecoveryOptions& opt = {});

/// Outages of a sensor from its stamps (increasing, [s]): each gap between consecutive stamps
/// longer than `min_gap_s`, as (last stamp before it, first stamp after it).
std::vector<std::pair<double, double>> findGaps(const std::vector<double>& stamps_s, double min_gap_s);

}  // namespace furrow::eval
