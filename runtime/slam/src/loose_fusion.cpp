// The loosely-coupled GNSS pose graph (see loose_fusion.hpp for the model and its bounds).
#include "furrow/slam/loose_fusion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "furrow/common/error.hpp"
#include "furrow/gnss/alignment.hpp"
#include "furrow/gnss/covariance.hpp"
#include "furrow/residuals/gnss_position.hpp"
#include "furrow/residuals/relative_pose.hpp"
#include "furrow/solver/levenberg_marquardt.hpp"
#include "furrow/solver/noise.hpp"

namespace furrow::slam {

namespace {

/// Gravity-direction prior on a pose in E: r = R_E_Bᵀ e_z - u_B with u_B = R_W_Bᵀ e_z the VIO's
/// up direction in the body (both frames z-up). For R ⊕ δφ = R Exp(δφ):
/// (R Exp(δφ))ᵀ e_z ≈ v + [v]× δφ, v = Rᵀ e_z, so d r/dδφ = [v]×, d r/dδt = 0. Rank 2: yaw about
/// the vertical is not constrained.
class GravityDirection {
 public:
  using Scalar = double;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<solver::Manifold, 1> kBlocks{solver::Manifold::kPose};

  explicit GravityDirection(const Vec3<double>& up_B) : up_B_(up_B) {}

  bool evaluate(const double* const* params, double* residual, double** jacobians) const {
    const SE3d X = SE3d::fromData(params[0]);
    const Vec3<double> v = X.so3().inverse() * Vec3<double>::UnitZ();
    Eigen::Map<Vec3<double>> r(residual);
    r = v - up_B_;
    if (jacobians && jacobians[0]) {
      Eigen::Map<Mat<double, 3, 6>> J(jacobians[0]);
      J.leftCols<3>() = SO3<double>::hat(v);
      J.rightCols<3>().setZero();
    }
    return r.allFinite();
  }

 private:
  Vec3<double> up_B_;
};
static_assert(solver::CostFunctor<GravityDirection>);

// Stamps are kept within ±2⁶² ns (±146 years) so that every difference of two fits in int64.
constexpr TimeNs kMaxAbsStamp = TimeNs(1) << 62;

bool finitePose(const SE3d& T) {
  const auto& q = T.so3().quaternion();
  return q.coeffs().allFinite() && std::abs(q.squaredNorm() - 1.0) < 1e-3 && T.translation().allFinite();
}

void requirePositive(double v, const char* key) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw InvalidInput(std::string("LooseFusionOptions.") + key + " must be finite and > 0 (got " +
                       std::to_string(v) + ")");
}
void requireNonNegative(double v, const char* key) {
  if (!(v >= 0.0) || !std::isfinite(v))
    throw InvalidInput(std::string("LooseFusionOptions.") + key + " must be finite and >= 0 (got " +
                       std::to_string(v) + ")");
}

}  // namespace

const char* toString(FixStatus s) {
  switch (s) {
    case FixStatus::kAccepted: return "accepted";
    case FixStatus::kRejectedInvalid: return "invalid position";
    case FixStatus::kRejectedCovariance: return "invalid covariance";
    case FixStatus::kRejectedQuality: return "receiver quality";
    case FixStatus::kRejectedTimeOrder: return "time order";
  }
  return "?";
}

LooseFusion::LooseFusion(const LooseFusionOptions& options) : opt_(options) {
  if (!opt_.t_B_A_m.allFinite()) throw InvalidInput("LooseFusionOptions.t_B_A_m (lever arm) is not finite");
  requirePositive(opt_.rel_sigma_t0_m, "rel_sigma_t0_m");
  requirePositive(opt_.rel_sigma_rot0_rad, "rel_sigma_rot0_rad");
  requireNonNegative(opt_.rel_sigma_t_per_sqrt_m, "rel_sigma_t_per_sqrt_m");
  requireNonNegative(opt_.rel_sigma_t_per_sqrt_s, "rel_sigma_t_per_sqrt_s");
  requireNonNegative(opt_.rel_sigma_rot_per_sqrt_m, "rel_sigma_rot_per_sqrt_m");
  requireNonNegative(opt_.rel_sigma_rot_per_sqrt_s, "rel_sigma_rot_per_sqrt_s");
  requirePositive(opt_.floor_sigma_h_m, "floor_sigma_h_m");
  requirePositive(opt_.floor_sigma_v_m, "floor_sigma_v_m");
  requirePositive(opt_.max_interpolation_gap_s, "max_interpolation_gap_s");
  requirePositive(opt_.max_association_dt_s, "max_association_dt_s");
  if (opt_.max_interpolation_gap_s > 1e6 || opt_.max_association_dt_s > 1e6)
    throw InvalidInput("LooseFusionOptions.max_interpolation_gap_s and max_association_dt_s must be <= 1e6 s");
  requirePositive(opt_.node_spacing_m, "node_spacing_m");
  requirePositive(opt_.node_spacing_s, "node_spacing_s");
  requireNonNegative(opt_.align_min_spread_m, "align_min_spread_m");
  requirePositive(opt_.max_time_s, "max_time_s");
  if (!std::isfinite(opt_.gravity_sigma_rad) || !std::isfinite(opt_.huber_sigma) || !std::isfinite(opt_.chi2_gate) ||
      !std::isfinite(opt_.max_hdop))
    throw InvalidInput("LooseFusionOptions: gravity_sigma_rad, huber_sigma, chi2_gate and max_hdop must be finite");
  if (opt_.window_nodes < 2) throw InvalidInput("LooseFusionOptions.window_nodes must be >= 2");
  if (opt_.final_window_nodes < 2) throw InvalidInput("LooseFusionOptions.final_window_nodes must be >= 2");
  if (opt_.max_iterations < 1) throw InvalidInput("LooseFusionOptions.max_iterations must be >= 1");
  if (opt_.final_sweeps < 1) throw InvalidInput("LooseFusionOptions.final_sweeps must be >= 1");
  if (opt_.align_min_fixes < 2) throw InvalidInput("LooseFusionOptions.align_min_fixes must be >= 2");
}

double LooseFusion::driftCoordinate(TimeNs t_ns, double s_m) const {
  // Accumulated translation variance of the relative factors [m²] (plus a tiny time term so that
  // the coordinate increases while the VIO stands still and no noise grows).
  const double ts = nsToSeconds(t_ns);
  return opt_.rel_sigma_t_per_sqrt_m * opt_.rel_sigma_t_per_sqrt_m * s_m +
         (opt_.rel_sigma_t_per_sqrt_s * opt_.rel_sigma_t_per_sqrt_s + 1e-12) * ts;
}

std::optional<SE3d> LooseFusion::addOdometry(TimeNs t_ns, const SE3d& T_W_B, int map_id) {
  if (!finitePose(T_W_B))
    throw InvalidInput("LooseFusion::addOdometry: the pose at t_ns=" + std::to_string(t_ns) + " is not finite");
  if (t_ns > kMaxAbsStamp || t_ns < -kMaxAbsStamp)
    throw InvalidInput("LooseFusion::addOdometry: t_ns=" + std::to_string(t_ns) + " is beyond +-2^62 ns");
  if (!segments_.empty() && !segments_.back().poses.empty() && t_ns <= segments_.back().poses.back().t_ns)
    throw TimeOrderError("LooseFusion::addOdometry: t_ns=" + std::to_string(t_ns) + " is not after the previous pose (" +
                         std::to_string(segments_.back().poses.back().t_ns) + ")");
  if (segments_.empty() || segments_.back().map_id != map_id) {
    // Fixes still waiting belong before this pose: tie them to the old segment's end if close.
    while (!pending_.empty() && pending_.front().t_ns < t_ns) {
      associate(pending_.front());
      pending_.pop_front();
    }
    segments_.emplace_back();
    segments_.back().map_id = map_id;
  }
  Segment& seg = segments_.back();
  const double s = seg.poses.empty() ? 0.0 : seg.poses.back().s_m + (T_W_B.translation() - seg.poses.back().T_W_B.translation()).norm();
  seg.poses.push_back({t_ns, T_W_B, s});
  const PoseRecord& p = seg.poses.back();
  // A node at the segment start and at the spacing; fixes up to this stamp are now bracketed.
  const bool spacing = seg.nodes.empty() || p.s_m - seg.nodes.back().s_m >= opt_.node_spacing_m ||
                       nsToSeconds(p.t_ns - seg.nodes.back().t_ns) >= opt_.node_spacing_s;
  if (spacing) seg.nodes.push_back(Node{p.t_ns, p.T_W_B, p.s_m, seg.aligned ? seg.T_E_W * p.T_W_B : p.T_W_B, {}, false});
  while (!pending_.empty() && pending_.front().t_ns <= t_ns) {
    associate(pending_.front());
    pending_.pop_front();
  }
  if (!seg.aligned) return std::nullopt;
  return seg.T_E_W * T_W_B;
}

FixStatus LooseFusion::addFix(const gnss::Fix& fix) {
  ++stats_.fixes_received;
  if (!std::isfinite(fix.lat_deg) || !std::isfinite(fix.lon_deg) || !std::isfinite(fix.h_ellipsoid_m) ||
      std::abs(fix.lat_deg) > 90.0 || fix.t_ns > kMaxAbsStamp || fix.t_ns < -kMaxAbsStamp) {
    ++stats_.rejected_invalid;
    return FixStatus::kRejectedInvalid;
  }
  const Mat3<double>& C = fix.cov_enu_m2;
  bool cov_ok = C.allFinite() && (C - C.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * std::max(1.0, C.cwiseAbs().maxCoeff());
  if (cov_ok) {
    const Eigen::LLT<Mat3<double>> llt(0.5 * (C + C.transpose()));
    cov_ok = llt.info() == Eigen::Success && (llt.matrixLLT().diagonal().array() > 0.0).all();
  }
  if (!cov_ok) {
    ++stats_.rejected_covariance;
    return FixStatus::kRejectedCovariance;
  }
  const bool bad_type = fix.quality == gnss::FixQuality::kNone || fix.quality == gnss::FixQuality::kDeadReckoning ||
                        static_cast<int>(fix.quality) < static_cast<int>(opt_.min_quality);
  if (bad_type || (fix.satellites > 0 && fix.satellites < opt_.min_satellites) ||
      (fix.hdop > 0.0 && opt_.max_hdop > 0.0 && fix.hdop > opt_.max_hdop)) {
    ++stats_.rejected_quality;
    return FixStatus::kRejectedQuality;
  }
  if (last_fix_t_ns_ && fix.t_ns <= *last_fix_t_ns_) {
    ++stats_.rejected_time_order;
    return FixStatus::kRejectedTimeOrder;
  }
  last_fix_t_ns_ = fix.t_ns;
  if (!enu_.anchored()) enu_ = gnss::LocalEnu::atFix(fix);
  const auto m = enu_.measure(fix);
  gnss::CovarianceConfig floor;
  floor.floor_sigma_h_m = opt_.floor_sigma_h_m;
  floor.floor_sigma_v_m = opt_.floor_sigma_v_m;
  const Mat3<double> cov = gnss::applyFloor(m.cov_m2, floor);
  FixRecord rec{fix.t_ns, m.p_m, solver::Gaussian<double, 3>::fromCovariance(cov).sqrtInformation(), true};
  const bool newer = segments_.empty() || segments_.back().poses.empty() || fix.t_ns > segments_.back().poses.back().t_ns;
  if (newer)
    pending_.push_back(rec);
  else
    associate(rec);
  return FixStatus::kAccepted;
}

void LooseFusion::associate(const FixRecord& f) {
  const TimeNs max_dt = static_cast<TimeNs>(opt_.max_association_dt_s * 1e9);
  const TimeNs max_gap = static_cast<TimeNs>(opt_.max_interpolation_gap_s * 1e9);
  // The segment whose span contains the stamp, else the nearest segment end within max_dt.
  Segment* best = nullptr;
  const PoseRecord* nearest = nullptr;
  TimeNs best_dt = max_dt + 1;
  for (Segment& seg : segments_) {
    if (seg.poses.empty()) continue;
    const auto& ps = seg.poses;
    if (f.t_ns >= ps.front().t_ns && f.t_ns <= ps.back().t_ns) {
      const auto it = std::lower_bound(ps.begin(), ps.end(), f.t_ns,
                                       [](const PoseRecord& p, TimeNs t) { return p.t_ns < t; });
      const PoseRecord& hi = *it;
      const PoseRecord& lo = it == ps.begin() ? *it : *(it - 1);
      if (opt_.association == FixAssociation::kInterpolate && hi.t_ns - lo.t_ns <= max_gap) {
        if (hi.t_ns == lo.t_ns) {
          attach(seg, f, hi);
        } else {
          const double u = double(f.t_ns - lo.t_ns) / double(hi.t_ns - lo.t_ns);
          const PoseRecord at{f.t_ns, SE3d::interpolate(lo.T_W_B, hi.T_W_B, u), lo.s_m + u * (hi.s_m - lo.s_m)};
          attach(seg, f, at);
        }
        return;
      }
      const PoseRecord& n = (f.t_ns - lo.t_ns <= hi.t_ns - f.t_ns) ? lo : hi;
      if (std::abs(n.t_ns - f.t_ns) <= max_dt) {
        attach(seg, f, n);
        return;
      }
      break;  // inside a span but in a VIO gap: no other segment covers it
    }
    for (const PoseRecord* end : {&ps.front(), &ps.back()}) {
      const TimeNs dt = std::abs(end->t_ns - f.t_ns);
      if (dt < best_dt) best_dt = dt, best = &seg, nearest = end;
    }
  }
  // Outside every span (before a segment's first pose, between segments, or after the last
  // pose of a segment that has ended): the nearest segment end, if close.
  if (best && best_dt <= max_dt) {
    attach(*best, f, *nearest);
    return;
  }
  ++stats_.rejected_no_pose;
}

void LooseFusion::attach(Segment& seg, const FixRecord& f, const PoseRecord& at) {
  auto it = std::lower_bound(seg.nodes.begin(), seg.nodes.end(), at.t_ns,
                             [](const Node& n, TimeNs t) { return n.t_ns < t; });
  if (it == seg.nodes.end() || it->t_ns != at.t_ns) {
    const SE3d T_E_B = seg.aligned ? correctionAt(seg, at.t_ns, at.s_m) * at.T_W_B : at.T_W_B;
    it = seg.nodes.insert(it, Node{at.t_ns, at.T_W_B, at.s_m, T_E_B, {}, false});
  }
  it->fixes.push_back(f);
  ++stats_.fixes_associated;
  ++seg.fixes;
  ++seg.fixes_since_solve;
  afterNewFix(seg);
}

void LooseFusion::afterNewFix(Segment& seg) {
  if (!seg.aligned) {
    if (!tryAlign(seg)) return;
    seg.fixes_since_solve = 0;
    const int n = static_cast<int>(seg.nodes.size());
    solveRange(seg, std::max(0, n - opt_.window_nodes), n);
    return;
  }
  if (opt_.optimize_every_n_fixes <= 0 || seg.fixes_since_solve < opt_.optimize_every_n_fixes) return;
  seg.fixes_since_solve = 0;
  const int n = static_cast<int>(seg.nodes.size());
  solveRange(seg, std::max(0, n - opt_.window_nodes), n);
}

bool LooseFusion::tryAlign(Segment& seg) {
  if (seg.fixes < opt_.align_min_fixes) return false;
  std::vector<Vec3<double>> p_E, p_W;
  std::vector<const FixRecord*> recs;
  for (const Node& n : seg.nodes)
    for (const FixRecord& f : n.fixes) {
      p_E.push_back(f.z_E_m);
      p_W.push_back(n.T_W_B * opt_.t_B_A_m);
      recs.push_back(&f);
    }
  gnss::AlignmentConfig cfg;
  cfg.model = gnss::AlignmentModel::kPositionYaw;
  cfg.n_pairs = 0;
  cfg.min_horizontal_spread_m = std::max(opt_.align_min_spread_m, 1e-3);
  auto a = gnss::alignGnssToWorld(p_E, p_W, cfg);
  if (!a.ok) return false;
  if (opt_.chi2_gate > 0.0) {
    // Once more without the pairs outside the gate (multipath outliers among the first fixes).
    std::vector<Vec3<double>> q_E, q_W;
    const SE3d T_E_W = a.T_W_A0.inverse();
    for (std::size_t i = 0; i < p_E.size(); ++i) {
      const double chi2 = (recs[i]->sqrt_info * (p_E[i] - T_E_W * p_W[i])).squaredNorm();
      if (chi2 <= opt_.chi2_gate) q_E.push_back(p_E[i]), q_W.push_back(p_W[i]);
    }
    if (q_E.size() < p_E.size()) {
      if (static_cast<int>(q_E.size()) < opt_.align_min_fixes) return false;
      a = gnss::alignGnssToWorld(q_E, q_W, cfg);
      if (!a.ok) return false;
    }
  }
  seg.T_E_W = a.T_W_A0.inverse();
  for (Node& n : seg.nodes) n.T_E_B = seg.T_E_W * n.T_W_B;
  seg.aligned = true;
  return true;
}

void LooseFusion::solveRange(Segment& seg, int begin, int end, bool hold_next) {
  const int n = static_cast<int>(seg.nodes.size());
  begin = std::max(0, begin), end = std::min(n, end);
  if (end - begin < 1) return;
  // With the fixed neighbours: the node before the window, and the one after it if held.
  const int lo = std::max(0, begin - 1), hi = hold_next ? std::min(n - 1, end) : end - 1;
  solver::Problem<double> problem;
  std::vector<solver::BlockId> ids;
  for (int k = lo; k <= hi; ++k) {
    ids.push_back(problem.addPose(&seg.nodes[k].T_E_B));
    if (k < begin || k >= end) problem.setFixed(ids.back());
  }
  const bool has_fixed = lo < begin || hi >= end;
  // Relative factors between consecutive nodes.
  for (int k = lo; k < hi; ++k) {
    const Node& a = seg.nodes[k];
    const Node& b = seg.nodes[k + 1];
    const double d = std::max(0.0, b.s_m - a.s_m), dt = nsToSeconds(b.t_ns - a.t_ns);
    const double st = std::sqrt(opt_.rel_sigma_t0_m * opt_.rel_sigma_t0_m +
                                opt_.rel_sigma_t_per_sqrt_m * opt_.rel_sigma_t_per_sqrt_m * d +
                                opt_.rel_sigma_t_per_sqrt_s * opt_.rel_sigma_t_per_sqrt_s * dt);
    const double sr = std::sqrt(opt_.rel_sigma_rot0_rad * opt_.rel_sigma_rot0_rad +
                                opt_.rel_sigma_rot_per_sqrt_m * opt_.rel_sigma_rot_per_sqrt_m * d +
                                opt_.rel_sigma_rot_per_sqrt_s * opt_.rel_sigma_rot_per_sqrt_s * dt);
    Vec6<double> inv_sigma;
    inv_sigma << Vec3<double>::Constant(1.0 / sr), Vec3<double>::Constant(1.0 / st);
    problem.addResidual(residuals::RelativePose<double>(a.T_W_B.inverse() * b.T_W_B), {ids[k - lo], ids[k + 1 - lo]},
                        Mat6<double>(inv_sigma.asDiagonal()));
  }
  // GNSS and gravity factors of the free nodes.
  struct FixRef {
    FixRecord* rec;
    int node;
    solver::ResidualId id;
  };
  std::vector<FixRef> refs;
  const solver::Loss<double> loss =
      opt_.huber_sigma > 0.0 ? solver::Loss<double>::huber(opt_.huber_sigma) : solver::Loss<double>();
  for (int k = begin; k < end; ++k) {
    Node& node = seg.nodes[k];
    if (opt_.gravity_sigma_rad > 0.0)
      problem.addResidual(GravityDirection(node.T_W_B.so3().inverse() * Vec3<double>::UnitZ()), {ids[k - lo]},
                          Mat3<double>(Mat3<double>::Identity() / opt_.gravity_sigma_rad));
    for (FixRecord& f : node.fixes) {
      auto factor = residuals::GnssPosition<double>::withAntennaOrigin(f.z_E_m, opt_.t_B_A_m, Vec3<double>::Zero(),
                                                                        SO3<double>::identity());
      const auto id = problem.addResidual(std::move(factor), {ids[k - lo]}, f.sqrt_info, loss);
      if (!f.inlier) problem.setActive(id, false);
      refs.push_back({&f, k, id});
    }
  }
  auto activeFixes = [&] {
    int c = 0;
    for (const auto& r : refs) c += r.rec->inlier;
    return c;
  };
  if (!has_fixed && activeFixes() == 0) return;  // nothing anchors the window (nodes stay unsolved)
  solver::Options lm_opt;
  lm_opt.max_iterations = opt_.max_iterations;
  lm_opt.max_time_s = opt_.max_time_s;
  solver::LevenbergMarquardt<double> lm(lm_opt);
  for (int pass = 0; pass < 2; ++pass) {
    const solver::Summary sum = lm.solve(problem);
    ++stats_.solves;
    stats_.solve_time_total_s += sum.time_total_s;
    stats_.solve_time_max_s = std::max(stats_.solve_time_max_s, sum.time_total_s);
    if (opt_.chi2_gate <= 0.0 || refs.empty()) break;
    // χ² gate against the new estimate. When it would leave out half of the window's fixes or
    // more, the estimate is what is wrong (not the fixes): all of them are kept (Huber only).
    std::vector<char> in(refs.size());
    std::size_t n_in = 0;
    for (std::size_t i = 0; i < refs.size(); ++i) {
      const Vec3<double> res = refs[i].rec->z_E_m - seg.nodes[refs[i].node].T_E_B * opt_.t_B_A_m;
      in[i] = (refs[i].rec->sqrt_info * res).squaredNorm() <= opt_.chi2_gate;
      n_in += in[i];
    }
    if (2 * n_in <= refs.size()) std::fill(in.begin(), in.end(), 1);
    bool changed = false;
    for (std::size_t i = 0; i < refs.size(); ++i) {
      if (bool(in[i]) != refs[i].rec->inlier) {
        refs[i].rec->inlier = in[i];
        problem.setActive(refs[i].id, in[i]);
        changed = true;
      }
    }
    if (!changed || (!has_fixed && activeFixes() == 0)) break;
  }
  for (int k = begin; k < end; ++k) seg.nodes[k].solved = true;
  seg.T_E_W = seg.nodes.back().T_E_B * seg.nodes.back().T_W_B.inverse();
}

void LooseFusion::optimize() {
  while (!pending_.empty()) {
    associate(pending_.front());
    pending_.pop_front();
  }
  for (Segment& seg : segments_) {
    if (!seg.aligned && !tryAlign(seg)) continue;
    seg.fixes_since_solve = 0;
    const int n = static_cast<int>(seg.nodes.size());
    const int W = opt_.final_window_nodes;
    if (n <= W) {
      solveRange(seg, 0, n);
      continue;
    }
    const int stride = std::max(1, W / 2);
    for (int sweep = 0; sweep < opt_.final_sweeps; ++sweep) {
      for (int b = 0;; b += stride) {
        if (sweep == 0 && b > 0) {
          // First forward pass, as the online solves run: nodes never solved yet start from the
          // correction of the last node of the previous window, and the node after the window
          // is held only if it was solved. Block sweeps over a stiff chain cannot bend a far-off
          // initial guess into place.
          const int first_new = b + W - stride;
          if (first_new >= 1 && first_new < n) {
            const Node& last = seg.nodes[first_new - 1];
            const SE3d C = last.T_E_B * last.T_W_B.inverse();
            for (int k = first_new; k < std::min(n, b + W); ++k)
              if (!seg.nodes[k].solved) seg.nodes[k].T_E_B = C * seg.nodes[k].T_W_B;
          }
        }
        solveRange(seg, b, b + W, sweep > 0 || (b + W < n && seg.nodes[b + W].solved));
        if (b + W >= n) break;
      }
      for (int e = n;; e -= stride) {
        solveRange(seg, e - W, e);
        if (e - W <= 0) break;
      }
    }
  }
}

SE3d LooseFusion::correctionAt(const Segment& seg, TimeNs t_ns, double s_m) const {
  if (seg.nodes.empty()) return seg.T_E_W;
  auto C = [](const Node& n) { return n.T_E_B * n.T_W_B.inverse(); };
  const auto it = std::lower_bound(seg.nodes.begin(), seg.nodes.end(), t_ns,
                                   [](const Node& n, TimeNs t) { return n.t_ns < t; });
  if (it == seg.nodes.end()) return C(seg.nodes.back());
  if (it->t_ns == t_ns || it == seg.nodes.begin()) return C(*it);
  const Node& a = *(it - 1);
  const Node& b = *it;
  const double va = driftCoordinate(a.t_ns, a.s_m), vb = driftCoordinate(b.t_ns, b.s_m);
  const double v = driftCoordinate(t_ns, s_m);
  const double u = vb > va ? std::clamp((v - va) / (vb - va), 0.0, 1.0) : 0.5;
  return SE3d::interpolate(C(a), C(b), u);
}

std::vector<FusedPose> LooseFusion::trajectory() const {
  std::vector<FusedPose> out;
  for (const Segment& seg : segments_)
    for (const PoseRecord& p : seg.poses) {
      FusedPose f;
      f.t_ns = p.t_ns;
      f.map_id = seg.map_id;
      f.in_enu = seg.aligned;
      f.T_E_B = seg.aligned ? correctionAt(seg, p.t_ns, p.s_m) * p.T_W_B : p.T_W_B;
      out.push_back(f);
    }
  return out;
}

std::optional<SE3d> LooseFusion::T_E_W(int map_id) const {
  for (auto it = segments_.rbegin(); it != segments_.rend(); ++it)
    if (it->map_id == map_id) return it->aligned ? std::optional<SE3d>(it->T_E_W) : std::nullopt;
  return std::nullopt;
}

LooseFusionStats LooseFusion::stats() const {
  LooseFusionStats s = stats_;
  s.segments = static_cast<int>(segments_.size());
  s.aligned_segments = s.nodes = 0;
  s.fixes_inlier = s.fixes_outlier = 0;
  for (const Segment& seg : segments_) {
    s.aligned_segments += seg.aligned;
    s.nodes += static_cast<int>(seg.nodes.size());
    for (const Node& n : seg.nodes)
      for (const FixRecord& f : n.fixes) (f.inlier ? s.fixes_inlier : s.fixes_outlier)++;
  }
  return s;
}

}  // namespace furrow::slam
