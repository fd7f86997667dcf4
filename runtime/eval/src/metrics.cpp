// APE / RPE, association and alignment (see metrics.hpp for the definitions).
#include "furrow/eval/metrics.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>

#include "furrow/common/error.hpp"
#include "furrow/geometry/umeyama.hpp"

namespace furrow::eval {

AlignMode parseAlignMode(const std::string& s) {
  if (s == "se3") return AlignMode::kSe3;
  if (s == "sim3") return AlignMode::kSim3;
  if (s == "posyaw") return AlignMode::kPosYaw;
  if (s == "origin") return AlignMode::kOrigin;
  if (s == "none") return AlignMode::kNone;
  throw InvalidInput("unknown alignment '" + s + "' (se3, sim3, posyaw, origin, none)");
}
const char* toString(AlignMode m) {
  switch (m) {
    case AlignMode::kSe3: return "se3";
    case AlignMode::kSim3: return "sim3";
    case AlignMode::kPosYaw: return "posyaw";
    case AlignMode::kOrigin: return "origin";
    case AlignMode::kNone: return "none";
  }
  return "?";
}
Relation parseRelation(const std::string& s) {
  if (s == "trans" || s == "translation") return Relation::kTranslation;
  if (s == "rot" || s == "rotation") return Relation::kRotationDeg;
  throw InvalidInput("unknown pose relation '" + s + "' (trans, rot)");
}
const char* toString(Relation r) { return r == Relation::kTranslation ? "translation_m" : "rotation_deg"; }
DeltaUnit parseDeltaUnit(const std::string& s) {
  if (s == "frames" || s == "f") return DeltaUnit::kFrames;
  if (s == "m" || s == "meters") return DeltaUnit::kMeters;
  throw InvalidInput("unknown delta unit '" + s + "' (m, frames)");
}

ErrorStats computeStats(const std::vector<double>& e) {
  if (e.empty()) throw InvalidInput("no errors to summarise (no pose pairs)");
  ErrorStats s;
  s.n = e.size();
  const double n = double(e.size());
  s.sse = 0.0;
  for (double x : e) s.sse += x * x;
  s.mean = std::accumulate(e.begin(), e.end(), 0.0) / n;
  s.rmse = std::sqrt(s.sse / n);
  double var = 0.0;
  for (double x : e) var += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(var / n);
  std::vector<double> v = e;
  std::sort(v.begin(), v.end());
  s.min = v.front();
  s.max = v.back();
  const std::size_t m = v.size() / 2;
  s.median = v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
  return s;
}

namespace {

/// Inverse of a rigid 4x4 by transposing the rotation block (evo's se3_inverse).
Eigen::Matrix4d rigidInverse(const Eigen::Matrix4d& T) {
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d Rt = T.block<3, 3>(0, 0).transpose();
  inv.block<3, 3>(0, 0) = Rt;
  inv.block<3, 1>(0, 3) = -Rt * T.block<3, 1>(0, 3);
  return inv;
}

/// Rotation angle of a rotation matrix [deg], robust near 0 and π.
double angleDeg(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d w(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double c = 0.5 * (R.trace() - 1.0);
  return std::atan2(0.5 * w.norm(), c) * 180.0 / M_PI;
}

void applyAlignment(Trajectory& est, const AlignInfo& a) {
  for (auto& T : est.poses) {
    T.block<3, 1>(0, 3) = a.scale * (a.R * T.block<3, 1>(0, 3)) + a.t;
    T.block<3, 3>(0, 0) = a.R * T.block<3, 3>(0, 0);
  }
}

}  // namespace

Matches associate(const Trajectory& ref, const Trajectory& est, double max_dt_s, double offset_s) {
  Matches m;
  if (ref.empty() || est.empty()) throw InvalidInput("cannot associate an empty trajectory");
  if (!ref.has_stamps || !est.has_stamps) {
    if (ref.size() != est.size())
      throw InvalidInput("without time stamps poses are matched by index, but " + ref.source + " has " +
                         std::to_string(ref.size()) + " poses and " + est.source + " " +
                         std::to_string(est.size()) + " (give --ref-times/--est-times)");
    m.ref.resize(ref.size());
    std::iota(m.ref.begin(), m.ref.end(), std::size_t{0});
    m.est = m.ref;
    return m;
  }
  if (!(max_dt_s >= 0.0) || !std::isfinite(offset_s)) throw InvalidInput("bad max-dt or offset");
  std::vector<double> te(est.t_s);
  for (double& t : te) t += offset_s;
  const bool est_shorter = est.size() <= ref.size();
  const std::vector<double>& ts = est_shorter ? te : ref.t_s;  // short
  const std::vector<double>& tl = est_shorter ? ref.t_s : te;  // long
  std::vector<std::size_t> is, il;
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const auto it = std::lower_bound(tl.begin(), tl.end(), ts[i]);
    std::size_t j = std::size_t(it - tl.begin());
    if (j == tl.size() || (j > 0 && std::abs(tl[j - 1] - ts[i]) <= std::abs(tl[j] - ts[i]))) --j;
    const double d = std::abs(tl[j] - ts[i]);
    if (d > max_dt_s) continue;
    if (!il.empty() && il.back() == j) {  // keep one partner per pose: the nearer
      if (d < std::abs(tl[j] - ts[is.back()])) is.back() = i;
      continue;
    }
    is.push_back(i);
    il.push_back(j);
  }
  if (is.empty())
    throw InvalidInput("no time stamps of " + est.source + " within " + std::to_string(max_dt_s) +
                       " s of " + ref.source + " (check --max-dt / --offset and the time units)");
  m.est = est_shorter ? is : il;
  m.ref = est_shorter ? il : is;
  return m;
}

AlignInfo alignTrajectory(const Trajectory& ref, Trajectory& est, AlignMode mode, std::size_t n_first) {
  if (ref.size() != est.size()) throw InvalidInput("alignment needs associated trajectories of equal size");
  AlignInfo a;
  a.mode = mode;
  const std::size_t n = n_first == 0 ? ref.size() : std::min(n_first, ref.size());
  if (mode == AlignMode::kNone) return a;
  a.n_used = n;
  if (mode == AlignMode::kOrigin) {
    if (ref.has_orientation && est.has_orientation) {
      const Eigen::Matrix4d T = ref.poses[0] * rigidInverse(est.poses[0]);
      a.R = T.block<3, 3>(0, 0);
      a.t = T.block<3, 1>(0, 3);
    } else {
      a.t = ref.position(0) - est.position(0);
    }
    a.n_used = 1;
  } else {
    Eigen::Matrix<double, 3, Eigen::Dynamic> src(3, n), dst(3, n);
    for (std::size_t i = 0; i < n; ++i) {
      src.col(Eigen::Index(i)) = est.position(i);
      dst.col(Eigen::Index(i)) = ref.position(i);
    }
    const geometry::Alignment<double> g = mode == AlignMode::kPosYaw
                                              ? geometry::alignPositionYaw<double>(src, dst)
                                              : geometry::umeyama<double>(src, dst, mode == AlignMode::kSim3);
    if (!g.ok())
      throw InvalidInput(std::string("cannot align (") + toString(mode) + "): " + geometry::toString(g.status) +
                         ": " + g.reason);
    a.R = g.R;
    a.t = g.t;
    a.scale = g.scale;
  }
  applyAlignment(est, a);
  double ss = 0.0;
  for (std::size_t i = 0; i < n; ++i) ss += (est.position(i) - ref.position(i)).squaredNorm();
  a.rms_m = std::sqrt(ss / double(std::max<std::size_t>(n, 1)));
  return a;
}

ApeResult computeApe(const Trajectory& ref_in, const Trajectory& est_in, const ApeOptions& opt) {
  if (opt.relation == Relation::kRotationDeg && (!ref_in.has_orientation || !est_in.has_orientation))
    throw InvalidInput("rotation APE needs orientation in both trajectories");
  const Matches m = associate(ref_in, est_in, opt.max_dt_s, opt.offset_s);
  ApeResult r;
  r.ref = ref_in.subset(m.ref);
  r.est = est_in.subset(m.est);
  r.align = alignTrajectory(r.ref, r.est, opt.align, opt.n_align);
  r.t_s = r.ref.t_s;
  r.error.resize(r.ref.size());
  for (std::size_t i = 0; i < r.ref.size(); ++i) {
    if (opt.relation == Relation::kTranslation) {
      r.error[i] = (r.est.position(i) - r.ref.position(i)).norm();
    } else {
      r.error[i] = angleDeg(r.ref.poses[i].block<3, 3>(0, 0).transpose() * r.est.poses[i].block<3, 3>(0, 0));
    }
  }
  r.stats = computeStats(r.error);
  return r;
}

std::vector<std::pair<std::size_t, std::size_t>> selectPairs(const std::vector<Eigen::Matrix4d>& poses,
                                                            double delta, DeltaUnit unit, bool all_pairs) {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  if (!(delta > 0.0) || !std::isfinite(delta)) throw InvalidInput("RPE delta must be positive");
  if (unit == DeltaUnit::kFrames) {
    if (delta != std::floor(delta)) throw InvalidInput("RPE delta in frames must be an integer");
    const std::size_t d = std::size_t(delta);
    if (all_pairs) {
      for (std::size_t i = 0; i + d < poses.size(); ++i) pairs.emplace_back(i, i + d);
    } else {
      for (std::size_t i = 0; i + d < poses.size(); i += d) pairs.emplace_back(i, i + d);
    }
  } else {
    if (all_pairs) throw InvalidInput("all-pairs RPE is only offered with delta in frames");
    std::vector<std::size_t> ids;
    double path = 0.0;
    for (std::size_t i = 0; i < poses.size(); ++i) {
      if (i > 0) path += (poses[i].block<3, 1>(0, 3) - poses[i - 1].block<3, 1>(0, 3)).norm();
      if (path >= delta) {
        ids.push_back(i);
        path = 0.0;
      }
    }
    for (std::size_t k = 1; k < ids.size(); ++k) pairs.emplace_back(ids[k - 1], ids[k]);
  }
  if (pairs.empty())
    throw InvalidInput("RPE delta " + std::to_string(delta) + (unit == DeltaUnit::kFrames ? " frames" : " m") +
                       " gives no pose pairs on this trajectory; use a smaller delta");
  return pairs;
}

RpeResult computeRpe(const Trajectory& ref_in, const Trajectory& est_in, const RpeOptions& opt) {
  if (opt.relation == Relation::kRotationDeg && (!ref_in.has_orientation || !est_in.has_orientation))
    throw InvalidInput("rotation RPE needs orientation in both trajectories");
  if (!ref_in.has_orientation || !est_in.has_orientation)
    throw InvalidInput("RPE needs orientation in both trajectories (relative motion is expressed in the "
                       "body frame); use APE for position-only ground truth");
  const Matches m = associate(ref_in, est_in, opt.max_dt_s, opt.offset_s);
  Trajectory ref = ref_in.subset(m.ref);
  Trajectory est = est_in.subset(m.est);
  RpeResult r;
  r.align = alignTrajectory(ref, est, opt.align);
  r.pairs = selectPairs(est.poses, opt.delta, opt.unit, opt.all_pairs);
  for (const auto& [i, j] : r.pairs) {
    const Eigen::Matrix4d Q = rigidInverse(ref.poses[i]) * ref.poses[j];
    const Eigen::Matrix4d P = rigidInverse(est.poses[i]) * est.poses[j];
    const Eigen::Matrix4d E = rigidInverse(Q) * P;
    r.error.push_back(opt.relation == Relation::kTranslation ? E.block<3, 1>(0, 3).norm()
                                                             : angleDeg(E.block<3, 3>(0, 0)));
    r.t_s.push_back(ref.t_s[j]);
  }
  r.stats = computeStats(r.error);
  return r;
}

std::vector<OutageRecovery> computeRecovery(const std::vector<double>& t_s, const std::vector<double>& error,
                                            const std::vector<std::pair<double, double>>& outages,
                                            const RecoveryOptions& opt) {
  if (t_s.size() != error.size()) throw InvalidInput("recovery: stamps and errors differ in number");
  const auto finite_nonneg = [](double x) { return std::isfinite(x) && x >= 0.0; };
  if (!finite_nonneg(opt.rel) || !finite_nonneg(opt.abs_m) || !(opt.before_s > 0.0) || !(opt.hold_s > 0.0) ||
      !std::isfinite(opt.before_s) || !std::isfinite(opt.hold_s))
    throw InvalidInput("recovery: before and hold must be positive, rel and abs non-negative, all finite");
  std::vector<OutageRecovery> out;
  for (const auto& [a, b] : outages) {
    char what[96];
    std::snprintf(what, sizeof what, "outage [%.3f, %.3f) s", a, b);
    if (!std::isfinite(a) || !std::isfinite(b) || !(b > a)) throw InvalidInput(std::string(what) + ": empty or reversed");
    const auto lo = std::lower_bound(t_s.begin(), t_s.end(), a - opt.before_s) - t_s.begin();
    const auto at = std::lower_bound(t_s.begin(), t_s.end(), a) - t_s.begin();
    const auto after = std::lower_bound(t_s.begin(), t_s.end(), b) - t_s.begin();
    OutageRecovery r;
    r.start_s = a;
    r.end_s = b;
    const char* unmeasurable = at == lo                                 ? "no pose in the span before it"
                               : std::size_t(after) == t_s.size() ? "no pose after it"
                                                                   : nullptr;
    if (unmeasurable) {
      if (!opt.skip_unmeasurable) throw InvalidInput(std::string(what) + ": " + unmeasurable);
      r.level_m = r.bound_m = r.end_error_m = r.peak_m = std::numeric_limits<double>::quiet_NaN();
      r.skipped = unmeasurable;
      out.push_back(r);
      continue;
    }
    r.level_m = std::accumulate(error.begin() + lo, error.begin() + at, 0.0) / double(at - lo);
    r.bound_m = (1.0 + opt.rel) * r.level_m + opt.abs_m;
    r.end_error_m = error[std::size_t(after)];
    // The first pose from which the error stays within the bound for hold_s: `cand` is the first
    // pose after the latest one above the bound.
    std::size_t cand = std::size_t(after), end = t_s.size();
    for (std::size_t i = std::size_t(after); i < t_s.size(); ++i) {
      if (!(error[i] <= r.bound_m)) {  // NaN counts as above
        cand = i + 1;
      } else if (t_s[i] - t_s[cand] >= opt.hold_s) {
        r.recovery_s = t_s[cand] - b;
        end = cand + 1;
        break;
      }
    }
    r.peak_m = 0.0;
    for (auto i = std::size_t(at); i < end; ++i)
      if (std::isfinite(error[i])) r.peak_m = std::max(r.peak_m, error[i]);
    out.push_back(r);
  }
  return out;
}

std::vector<std::pair<double, double>> findGaps(const std::vector<double>& stamps_s, double min_gap_s) {
  if (!(min_gap_s > 0.0) || !std::isfinite(min_gap_s)) throw InvalidInput("gap length must be positive");
  std::vector<std::pair<double, double>> gaps;
  for (std::size_t i = 1; i < stamps_s.size(); ++i) {
    if (!(stamps_s[i] >= stamps_s[i - 1])) throw TimeOrderError("sensor stamps go backwards");
    if (stamps_s[i] - stamps_s[i - 1] > min_gap_s) gaps.emplace_back(stamps_s[i - 1], stamps_s[i]);
  }
  return gaps;
}

}  // namespace furrow::eval
