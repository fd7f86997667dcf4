#pragma once
/// @file
/// Sparse Levenberg-Marquardt with a Schur complement on the landmarks, for `Problem<T>`.
///
/// Each iteration solves the damped normal equations (H + λD) δ = -g of the robust-corrected,
/// whitened Jacobian (H = J̃ᵀJ̃, g = J̃ᵀr̃, see loss.hpp). With the landmark blocks (3x3 V_l,
/// couplings W_l) eliminated,
///
///     S = U + λD_U - Σ_l W_lᵀ (V_l + λD_l)⁻¹ W_l,     S δ_U = -g_U + Σ_l W_lᵀ (V_l + λD_l)⁻¹ g_l,
///     δ_l = -(V_l + λD_l)⁻¹ (g_l + W_l δ_U),
///
/// S is dense (keyframes only), factored in place by Cholesky (upper triangle).
///
/// Damping (Marquardt): D = clamp(diag(H), min_diagonal, max_diagonal), refreshed after every
/// re-linearisation. Step acceptance by the gain ratio of Nielsen (Madsen, Nielsen & Tingleff,
/// "Methods for Non-Linear Least Squares Problems", 2004, sec. 3.2):
///
///     ϱ = (F(x) - F(x ⊕ δ)) / (L(0) - L(δ)),   L(0) - L(δ) = ½ δᵀ(λ D δ - g),
///
/// accepted when ϱ > min_gain_ratio: λ ← λ · max(1/3, 1 - (2ϱ - 1)³), ν ← 2; rejected:
/// λ ← λ ν, ν ← 2 ν, and the damped Schur system is rebuilt from the stored linearisation
/// (no re-evaluation). This is the update Ceres's LEVENBERG_MARQUARDT trust region uses with
/// radius = 1/λ.
///
/// After an accepted step, the next candidate is linearised at once into spare buffers (its
/// cost comes with it); accepted, the buffers are swapped and no separate re-linearisation is
/// needed. After a rejection, and at the last iteration, only the candidate's cost is evaluated.
/// The landmark elimination accumulates into a compact dense block over the reduced columns
/// coupled to landmarks, scattered once into S. Phase timers are thread CPU time.
///
/// No heap allocation happens inside the iteration loop: every buffer is sized at the start of
/// `solve`. Single-threaded and in a fixed order, so the same problem gives bit-identical
/// results.

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>

#if defined(__unix__) || defined(__APPLE__)
#include <time.h>
#endif

#include "furrow/solver/problem.hpp"

namespace furrow::solver {

namespace detail {
/// Thread CPU time [s] for the phase timers (preemption on a shared machine is not counted);
/// steady wall time where the thread CPU clock is unavailable.
inline double threadSeconds() {
#if defined(CLOCK_THREAD_CPUTIME_ID)
  timespec ts;
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0) return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
#endif
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace detail

/// Why a solve stopped. Success statuses first; failures keep the last good state.
enum class Status : std::uint8_t {
  kGradientTolerance,   ///< ‖g‖∞ ≤ gradient_tolerance at the current linearisation point
  kStepTolerance,       ///< ‖δ‖₂ ≤ step_tolerance · (‖x‖₂ + step_tolerance), x the free ambient state
  kFunctionTolerance,   ///< |F_old - F_new| / F_old ≤ function_tolerance after an accepted step
  kDampingLimit,        ///< λ > max_lambda after repeated rejections (no progress possible)
  kMaxIterations,       ///< iterations (accepted + rejected steps) reached max_iterations
  kTimeBudget,          ///< wall time since the start of solve ≥ max_time_s
  kInterrupted,         ///< *interrupt was true at the start of an iteration
  kLinearSolverFailure, ///< the damped system was not positive definite max_linear_failures times in a row
  kNonFinite,           ///< the cost, gradient or Hessian became non-finite at a linearisation point
  kInvalidInitialState, ///< a parameter block is non-finite (or a zero quaternion) at the start
};

inline const char* toString(Status s) {
  switch (s) {
    case Status::kGradientTolerance: return "gradient tolerance";
    case Status::kStepTolerance: return "step tolerance";
    case Status::kFunctionTolerance: return "function tolerance";
    case Status::kDampingLimit: return "damping limit";
    case Status::kMaxIterations: return "max iterations";
    case Status::kTimeBudget: return "time budget";
    case Status::kInterrupted: return "interrupted";
    case Status::kLinearSolverFailure: return "linear solver failure";
    case Status::kNonFinite: return "non-finite cost";
    case Status::kInvalidInitialState: return "invalid initial state";
  }
  return "?";
}
/// True for the statuses where the returned state is an (approximate) optimum or the user's
/// budget ran out normally.
inline bool isUsable(Status s) {
  return s != Status::kLinearSolverFailure && s != Status::kNonFinite && s != Status::kInvalidInitialState;
}

struct Options {
  int max_iterations = 10;
  double max_time_s = std::numeric_limits<double>::infinity();
  double gradient_tolerance = 1e-10;
  double step_tolerance = 1e-8;
  double function_tolerance = 1e-6;
  double initial_lambda = 1e-4;  ///< Ceres's default initial trust radius 1e4
  double min_lambda = 1e-16;     ///< λ does not go below (Ceres max_trust_region_radius 1e16)
  double max_lambda = 1e32;      ///< beyond: kDampingLimit
  double min_diagonal = 1e-6;    ///< D clamp (Ceres min_lm_diagonal)
  double max_diagonal = 1e32;    ///< D clamp (Ceres max_lm_diagonal)
  double min_gain_ratio = 1e-3;  ///< accept a step when ϱ > this (Ceres min_relative_decrease)
  int max_linear_failures = 5;   ///< consecutive non-PD damped systems before kLinearSolverFailure
  /// Linearise a candidate right away after an accepted step (saves the cost pass when it is
  /// accepted). The iterates are bit-identical either way; only the work differs.
  bool speculative_linearization = true;
  const std::atomic<bool>* interrupt = nullptr;  ///< checked at the start of every iteration
};

/// One step attempt.
struct IterationRecord {
  int iteration = 0;        ///< 1-based
  double cost = 0;          ///< F at the current state after this iteration
  double candidate_cost = 0;///< F(x ⊕ δ) (NaN if it could not be evaluated)
  double lambda = 0;        ///< λ used for this step
  double gain_ratio = 0;    ///< ϱ
  double step_norm = 0;     ///< ‖δ‖₂
  double gradient_max_norm = 0;  ///< ‖g‖∞ at the linearisation point used
  bool accepted = false;
  bool linear_solver_ok = true;
};

struct Summary {
  Status status = Status::kInvalidInitialState;
  double initial_cost = 0;  ///< F = ½ Σρ at the start (excluded residuals left out)
  double final_cost = 0;
  int iterations = 0;
  int accepted_steps = 0;
  int excluded_residuals = 0;  ///< residuals that failed at the start and were left out
  int reduced_dim = 0;         ///< size of the dense Schur system
  int num_landmarks = 0;
  // Per-phase thread CPU time [s] (time_total_s: wall time of the whole solve).
  double time_linearize_s = 0;  ///< evaluate + whiten + robustify + accumulate H, g, V, W
  double time_schur_s = 0;      ///< damping + landmark elimination into S
  double time_cholesky_s = 0;   ///< in-place Cholesky of S and the reduced solve
  double time_backsub_s = 0;    ///< landmark back-substitution
  double time_cost_s = 0;       ///< candidate ⊕ and cost evaluation
  double time_setup_s = 0;      ///< structure and allocation at the start of solve
  double time_total_s = 0;
  double flops_schur = 0;     ///< floating point operations of one Schur build (counted, not timed)
  double flops_cholesky = 0;  ///< of one Cholesky factorisation + solve
  int schur_builds = 0;
  std::vector<IterationRecord> trace;
};

template <typename T>
class LevenbergMarquardt {
 public:
  using MatrixX = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using VectorX = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  explicit LevenbergMarquardt(Options options = {}) : opt_(options) {}
  Options& options() { return opt_; }

  /// Called after every iteration (no allocation is made around the call).
  std::function<void(const IterationRecord&)> callback;

  /// Minimises the problem from the values in the user's memory; writes the final accepted
  /// values back (always finite: failures keep the last good state).
  Summary solve(Problem<T>& p);

  /// Marginal covariances, after `solve`, of free non-landmark blocks (poses, rotations,
  /// vectors) at the final state: Σ_b = [S⁻¹]_bb, with S = H_rr − H_rl H_ll⁻¹ H_lr the
  /// undamped Schur complement of the Gauss-Newton matrix H = J̃ᵀJ̃ (whitened, robust-
  /// corrected Jacobian, landmarks eliminated), in the tangent of each block (cost.hpp).
  /// From S = UᵀU (Cholesky): Σ_b = YᵀY with Uᵀ Y = E_b, E_b the block's identity columns.
  /// The final state is re-linearised only when the stored linearisation is not at it (the
  /// solve stopped right after an accepted step that was not linearised speculatively). `p`
  /// must be the problem of the last `solve`, unchanged since. False (cov cleared) when no
  /// solve ran, `p` is another problem, a block is fixed or a landmark, or S or a landmark's
  /// H_ll is not positive definite. Σ is only as meaningful as the gauge: with a free gauge S
  /// is (near) singular. Allocates.
  bool marginalCovariances(Problem<T>& p, const std::vector<BlockId>& blocks, std::vector<MatrixX>& cov);

 private:
  Summary& finish(Problem<T>& p, Summary& sum, Status st, std::chrono::steady_clock::time_point t_start) {
    sum.status = st;
    // p.x_ only ever holds the initial state or accepted (finite-cost) states.
    for (const auto& b : p.blocks_)
      if (!b.fixed) Problem<T>::writeBlock(b, p.x_.data() + b.ambient);
    sum.time_total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return sum;
  }
  void record(Summary& sum, const IterationRecord& rec) {
    sum.trace.push_back(rec);  // capacity reserved for max_iterations
    if (callback) callback(rec);
  }
  static double squaredNorm(const std::vector<T>& v) {
    double s = 0;
    for (const T& a : v) s += double(a) * double(a);
    return s;
  }

  /// O(1): exchanges the current and the spare normal equations (no allocation).
  void swapNormalEquations() {
    H_.swap(H2_);
    g_.swap(g2_);
    V_.swap(V2_);
    gl_.swap(gl2_);
    W_.swap(W2_);
  }

  bool linearize(Problem<T>& p, const T* x, double& F, bool first, bool assign, int* excluded);

  double gradientMaxNorm() const {
    double m = nr_ > 0 ? double(g_.cwiseAbs().maxCoeff()) : 0.0;
    for (const T& v : gl_) m = std::max(m, double(std::abs(v)));
    return m;
  }

  void computeDiagonal() {
    const T lo = T(opt_.min_diagonal), hi = T(opt_.max_diagonal);
    for (int i = 0; i < nr_; ++i) Dr_[i] = std::clamp(H_(i, i), lo, hi);
    for (int l = 0; l < nl_; ++l)
      for (int k = 0; k < 3; ++k) Dl_[3 * l + k] = std::clamp(V_[9 * l + 4 * k], lo, hi);
  }

  /// Compact numbering of the reduced columns coupled to a landmark (increasing with the
  /// reduced column): the landmark elimination accumulates into the small dense Sc_ (for a
  /// local BA the pose columns only), which stays in L1/L2, and is scattered into S once.
  void prepareCompact(const detail::Structure& s) {
    full_of_.assign(static_cast<std::size_t>(nr_), 0);
    std::vector<int>& mark = full_of_;  // first pass: 1 where a slot's columns are
    for (std::size_t i = 0; i < s.slot_col.size(); ++i)
      for (int k = 0; k < s.slot_dim[i]; ++k) mark[s.slot_col[i] + k] = 1;
    std::vector<int> cc(static_cast<std::size_t>(nr_), -1);
    nc_ = 0;
    for (int c = 0; c < nr_; ++c)
      if (mark[c]) cc[c] = nc_++;
    full_of_.assign(static_cast<std::size_t>(nc_), 0);
    for (int c = 0; c < nr_; ++c)
      if (cc[c] >= 0) full_of_[cc[c]] = c;
    slot_cc_.resize(s.slot_col.size());
    for (std::size_t i = 0; i < s.slot_col.size(); ++i) slot_cc_[i] = cc[s.slot_col[i]];
    Sc_.setZero(nc_, nc_);
  }

  // Sc(ci.., cj..) += Yi (DI x 3) · Wj (3 x DJ), ci < cj (upper triangle).
  template <int DI, int DJ>
  void schurPair(int ci, int cj, const T* Yi, const T* Wj) {
    Eigen::Map<Mat<T, DI, DJ>, 0, Eigen::OuterStride<>> Sb(Sc_.data() + ci + cj * nc_, Eigen::OuterStride<>(nc_));
    Sb.noalias() += Eigen::Map<const Mat<T, DI, 3>>(Yi) * Eigen::Map<const Mat<T, 3, DJ>>(Wj);
  }
  // Upper triangle of Sc(c.., c..) += Yi Wi (a diagonal block).
  template <int D>
  void schurDiag(int cc, const T* Yi, const T* Wi) {
    const Eigen::Map<const Mat<T, D, 3>> Y(Yi);
    const Eigen::Map<const Mat<T, 3, D>> Wm(Wi);
    T* Sb = Sc_.data() + cc + cc * nc_;
    for (int c = 0; c < D; ++c)
      for (int r = 0; r <= c; ++r) Sb[r + c * nc_] += Y.row(r).dot(Wm.col(c));
  }
  void schurPairDyn(int di, int dj, int ci, int cj, const T* Yi, const T* Wj) {
    if (di == 6) {
      if (dj == 6) schurPair<6, 6>(ci, cj, Yi, Wj);
      else schurPair<6, 3>(ci, cj, Yi, Wj);
    } else {
      if (dj == 6) schurPair<3, 6>(ci, cj, Yi, Wj);
      else schurPair<3, 3>(ci, cj, Yi, Wj);
    }
  }
  template <int D>
  void couplingTerms(const T* W, const Mat3<T>& Vinv, const Vec3<T>& q, int c, T* Y) {
    const Eigen::Map<const Mat<T, 3, D>> Wm(W);
    Eigen::Map<Mat<T, D, 3>>(Y).noalias() = Wm.transpose() * Vinv;
    b_.template segment<D>(c).noalias() += Wm.transpose() * q;
  }
  template <int D>
  void backTerm(const T* W, int c, Vec3<T>& r) const {
    r.noalias() -= Eigen::Map<const Mat<T, 3, D>>(W) * dr_.template segment<D>(c);
  }

  /// Builds and solves the damped Schur system; false when it is not positive definite.
  bool solveDamped(T lambda, const detail::Structure& s, Summary& sum);

  // Flops of one Schur build (multiply-add = 2) and one dense Cholesky + solve.
  void countFlops(const detail::Structure& s, Summary& sum) const {
    double f = 0;
    for (int l = 0; l < nl_; ++l) {
      f += 60;  // 3x3 damping, Cholesky, inverse, q
      for (int i = s.slot_begin[l]; i < s.slot_begin[l + 1]; ++i) {
        const double di = s.slot_dim[i];
        f += 2.0 * di * 9 + 2.0 * di * 3;  // Y_i = W_iᵀ V⁻¹, b_i += W_iᵀ q
        for (int j = i; j < s.slot_begin[l + 1]; ++j) f += 2.0 * di * s.slot_dim[j] * 3;
      }
    }
    sum.flops_schur = f;
    const double n = nr_;
    sum.flops_cholesky = n * n * n / 3.0 + 2.0 * n * n;
  }

  Options opt_;
  int nr_ = 0, nl_ = 0, nc_ = 0;
  bool solved_ = false;     // a solve linearised the problem (marginalCovariances may run)
  bool lin_at_x_ = false;   // H_, V_, W_ are the linearisation at the final state p.x_
  int excluded_ = 0;        // residuals excluded by the solve's first linearisation
  const Problem<T>* solved_problem_ = nullptr;  // the problem of the last solve
  MatrixX H_, S_, Sc_;
  std::vector<int> full_of_, slot_cc_;
  VectorX g_, b_, Dr_, dr_;
  std::vector<T> V_, gl_, Dl_, dl_, Vinv_, W_, Y_, x_cand_;
  MatrixX H2_;  ///< spare normal equations (speculative linearisation)
  VectorX g2_;
  std::vector<T> V2_, gl2_, W2_;
};

// Out of the class (not inline), so that an explicit instantiation definition can serve every
// translation unit that declares it extern (see the end of this file).
template <typename T>
Summary LevenbergMarquardt<T>::solve(Problem<T>& p) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  auto since = [](Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto cpuSince = [](double c0) { return detail::threadSeconds() - c0; };
  const double c_start = detail::threadSeconds();
  Summary sum;
  solved_ = lin_at_x_ = false;
  sum.trace.reserve(static_cast<std::size_t>(std::max(0, opt_.max_iterations)));

  // ---- setup: state, structure, buffers --------------------------------------------------
  p.x_.resize(p.ambient_size_);
  for (const auto& b : p.blocks_) Problem<T>::readBlock(b, p.x_.data() + b.ambient);
  for (const auto& b : p.blocks_) {
    if (!Problem<T>::validBlock(b, p.x_.data() + b.ambient)) {
      sum.status = Status::kInvalidInitialState;
      sum.time_total_s = since(t_start);
      return sum;
    }
  }
  p.prepareStructure();
  const detail::Structure& s = p.structure_;
  nr_ = s.nr, nl_ = s.nl;
  sum.reduced_dim = nr_, sum.num_landmarks = nl_;
  H_.setZero(nr_, nr_);
  S_.setZero(nr_, nr_);
  g_.setZero(nr_), b_.setZero(nr_), Dr_.setZero(nr_), dr_.setZero(nr_);
  // V, gl, W are zeroed by the first linearisation.
  V_.resize(9 * nl_), gl_.resize(3 * nl_), Dl_.assign(3 * nl_, T(0)), dl_.assign(3 * nl_, T(0));
  Vinv_.resize(9 * nl_);
  W_.resize(s.wsize);
  // Spare normal equations for the speculative linearisation of a candidate (see solve).
  H2_.setZero(nr_, nr_), g2_.setZero(nr_);
  V2_.assign(9 * nl_, T(0)), gl2_.assign(3 * nl_, T(0));
  W2_.resize(s.wsize);
  int max_slots = 0;
  for (int l = 0; l < nl_; ++l) max_slots = std::max(max_slots, s.slot_begin[l + 1] - s.slot_begin[l]);
  Y_.assign(18 * max_slots, T(0));
  prepareCompact(s);
  x_cand_ = p.x_;
  countFlops(s, sum);
  sum.time_setup_s = cpuSince(c_start);

  // ---- first linearisation --------------------------------------------------------------
  double F = 0;
  double t0 = detail::threadSeconds();
  const bool lin_ok = linearize(p, p.x_.data(), F, true, false, &sum.excluded_residuals);
  sum.time_linearize_s += cpuSince(t0);
  excluded_ = sum.excluded_residuals;
  lin_at_x_ = lin_ok;
  solved_ = lin_ok;
  solved_problem_ = &p;
  sum.initial_cost = sum.final_cost = F;
  if (!lin_ok) return finish(p, sum, Status::kNonFinite, t_start);
  double gmax = gradientMaxNorm();
  if (gmax <= opt_.gradient_tolerance) return finish(p, sum, Status::kGradientTolerance, t_start);

  double lambda = opt_.initial_lambda, nu = 2.0;
  bool fresh = true;
  // After an accepted step the next candidate is linearised right away (into the spare
  // buffers) instead of only evaluating its cost: when it is accepted too, that is the
  // linearisation the next iteration needs and the cost pass is saved. After a rejection,
  // and at the last iteration (where the final point is not re-linearised), only the cost
  // is evaluated.
  bool speculate = opt_.speculative_linearization;
  int linear_failures = 0;
  for (;;) {
    if (opt_.interrupt && opt_.interrupt->load(std::memory_order_relaxed))
      return finish(p, sum, Status::kInterrupted, t_start);
    if (sum.iterations >= opt_.max_iterations) return finish(p, sum, Status::kMaxIterations, t_start);
    if (since(t_start) >= opt_.max_time_s) return finish(p, sum, Status::kTimeBudget, t_start);
    if (fresh) computeDiagonal();
    IterationRecord rec;
    rec.iteration = ++sum.iterations;
    rec.lambda = lambda;
    rec.gradient_max_norm = gmax;
    rec.cost = F;
    const bool ok = solveDamped(T(lambda), s, sum);
    rec.linear_solver_ok = ok;
    if (!ok) {
      rec.candidate_cost = std::numeric_limits<double>::quiet_NaN();
      lambda *= nu, nu *= 2.0, fresh = false;
      record(sum, rec);
      if (++linear_failures >= opt_.max_linear_failures) return finish(p, sum, Status::kLinearSolverFailure, t_start);
      if (lambda > opt_.max_lambda) return finish(p, sum, Status::kDampingLimit, t_start);
      continue;
    }
    linear_failures = 0;
    // Step size and predicted decrease.
    const double step_sq = double(dr_.squaredNorm()) + squaredNorm(dl_);
    rec.step_norm = std::sqrt(step_sq);
    double x_norm_sq = 0;
    for (std::size_t i = 0; i < p.blocks_.size(); ++i) {
      if (s.col[i] == detail::kFixedCol) continue;
      const T* v = p.x_.data() + p.blocks_[i].ambient;
      for (int k = 0; k < ambientDim(p.blocks_[i].manifold); ++k) x_norm_sq += double(v[k]) * double(v[k]);
    }
    if (rec.step_norm <= opt_.step_tolerance * (std::sqrt(x_norm_sq) + opt_.step_tolerance)) {
      record(sum, rec);
      return finish(p, sum, Status::kStepTolerance, t_start);
    }
    double gd = double(g_.dot(dr_)), dDd = 0;
    for (int i = 0; i < nr_; ++i) dDd += double(Dr_[i]) * double(dr_[i]) * double(dr_[i]);
    for (int i = 0; i < 3 * nl_; ++i) {
      gd += double(gl_[i]) * double(dl_[i]);
      dDd += double(Dl_[i]) * double(dl_[i]) * double(dl_[i]);
    }
    const double predicted = 0.5 * (lambda * dDd - gd);
    // Candidate.
    t0 = detail::threadSeconds();
    p.plusImpl(p.x_.data(), dr_.data(), dl_.data(), x_cand_.data());
    double F_new = 0;
    bool cost_ok = true;
    bool cand_lin = false;  // x_cand_ linearised into the current buffers, x's in the spare ones
    if (speculate && sum.iterations < opt_.max_iterations) {
      swapNormalEquations();
      cand_lin = linearize(p, x_cand_.data(), F_new, false, sum.excluded_residuals == 0, nullptr);
      sum.time_linearize_s += cpuSince(t0);
      t0 = detail::threadSeconds();
      // A failed linearisation: back to x's, and decide by the cost alone (as without it).
      if (!cand_lin) swapNormalEquations(), F_new = 0;
    }
    if (!cand_lin) {
      for (const auto& grp : p.groups_) cost_ok = cost_ok && grp->cost(x_cand_.data(), F_new);
      F_new *= 0.5;
    }
    sum.time_cost_s += cpuSince(t0);
    rec.candidate_cost = cost_ok ? F_new : std::numeric_limits<double>::quiet_NaN();
    const double ratio = (cost_ok && std::isfinite(F_new) && predicted > 0) ? (F - F_new) / predicted
                                                                           : -std::numeric_limits<double>::infinity();
    rec.gain_ratio = ratio;
    if (ratio > opt_.min_gain_ratio) {
      rec.accepted = true;
      ++sum.accepted_steps;
      std::swap(p.x_, x_cand_);
      lin_at_x_ = cand_lin;  // the linearisation in H_ is the candidate's, or still the old x's
      const double dF = F - F_new;
      const double F_old = F;
      F = F_new;
      rec.cost = F;
      sum.final_cost = F;
      const double c = 2.0 * ratio - 1.0;
      lambda = std::max(opt_.min_lambda, lambda * std::max(1.0 / 3.0, 1.0 - c * c * c));
      nu = 2.0;
      record(sum, rec);
      if (std::abs(dF) <= opt_.function_tolerance * F_old) return finish(p, sum, Status::kFunctionTolerance, t_start);
      // The final point is not re-linearised when no further iteration can run.
      if (sum.iterations >= opt_.max_iterations) return finish(p, sum, Status::kMaxIterations, t_start);
      speculate = opt_.speculative_linearization;
      if (!cand_lin) {
        double F_lin = 0;
        t0 = detail::threadSeconds();
        // Every W slot, V and gl has a first writer unless residuals were excluded.
        const bool relin_ok = linearize(p, p.x_.data(), F_lin, false, sum.excluded_residuals == 0, nullptr);
        sum.time_linearize_s += cpuSince(t0);
        if (!relin_ok) return finish(p, sum, Status::kNonFinite, t_start);
        lin_at_x_ = true;
      }
      gmax = gradientMaxNorm();
      fresh = true;
      if (gmax <= opt_.gradient_tolerance) return finish(p, sum, Status::kGradientTolerance, t_start);
    } else {
      if (cand_lin) swapNormalEquations();  // back to the linearisation at x
      speculate = false;
      lambda *= nu, nu *= 2.0, fresh = false;
      record(sum, rec);
      if (lambda > opt_.max_lambda) return finish(p, sum, Status::kDampingLimit, t_start);
    }
  }
}

template <typename T>
bool LevenbergMarquardt<T>::marginalCovariances(Problem<T>& p, const std::vector<BlockId>& blocks, std::vector<MatrixX>& cov) {
  cov.clear();
  if (!solved_ || &p != solved_problem_) return false;
  const detail::Structure& s = p.structure_;
  if (s.nr != nr_ || s.nl != nl_) return false;
  for (BlockId b : blocks) {
    if (b < 0 || b >= static_cast<BlockId>(s.col.size()) || s.col[std::size_t(b)] < 0) return false;
    if (s.col[std::size_t(b)] + tangentDim(p.blocks_[std::size_t(b)].manifold) > nr_) return false;
  }
  if (!lin_at_x_) {
    double F = 0;
    if (!linearize(p, p.x_.data(), F, false, excluded_ == 0, nullptr)) return false;
    lin_at_x_ = true;
  }
  Summary scratch;
  if (!solveDamped(T(0), s, scratch)) return false;  // S_ now holds U (upper triangle)
  for (BlockId b : blocks) {
    const int c = s.col[std::size_t(b)], d = tangentDim(p.blocks_[std::size_t(b)].manifold);
    MatrixX Y = MatrixX::Zero(nr_, d);
    Y.block(c, 0, d, d).setIdentity();
    S_.template triangularView<Eigen::Upper>().transpose().solveInPlace(Y);
    if (!Y.allFinite()) {
      cov.clear();
      return false;
    }
    cov.push_back(Y.transpose() * Y);
  }
  return true;
}

template <typename T>
bool LevenbergMarquardt<T>::linearize(Problem<T>& p, const T* x, double& F, bool first, bool assign, int* excluded) {
  H_.setZero();
  g_.setZero();
  if (!assign) {
    std::fill(V_.begin(), V_.end(), T(0));
    std::fill(gl_.begin(), gl_.end(), T(0));
    std::fill(W_.begin(), W_.end(), T(0));
  }
  detail::NormalEquations<T> ne{nr_, H_.data(), g_.data(), V_.data(), gl_.data(), W_.data()};
  double c = 0;
  int ex = 0;
  for (const auto& grp : p.groups_)
    if (!grp->linearize(x, ne, c, first, assign, ex)) return false;
  if (excluded) *excluded = ex;
  F = 0.5 * c;
  if (!std::isfinite(F) || !g_.allFinite() || !H_.diagonal().allFinite()) return false;
  for (const T& v : gl_)
    if (!std::isfinite(double(v))) return false;
  for (int l = 0; l < nl_; ++l)
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(double(V_[9 * l + 4 * k]))) return false;
  return true;
}

template <typename T>
bool LevenbergMarquardt<T>::solveDamped(T lambda, const detail::Structure& s, Summary& sum) {
  double t0 = detail::threadSeconds();
  S_ = H_;  // same size: no allocation
  for (int i = 0; i < nr_; ++i) S_(i, i) += lambda * Dr_[i];
  b_ = -g_;
  Sc_.setZero();
  for (int l = 0; l < nl_; ++l) {
    Mat3<T> Vd = Eigen::Map<const Mat3<T>>(V_.data() + 9 * l);
    for (int k = 0; k < 3; ++k) Vd(k, k) += lambda * Dl_[3 * l + k];
    const Eigen::LLT<Mat3<T>> llt(Vd);
    if (llt.info() != Eigen::Success) {
      sum.time_schur_s += detail::threadSeconds() - t0;
      return false;
    }
    Eigen::Map<Mat3<T>> Vinv(Vinv_.data() + 9 * l);
    Vinv = llt.solve(Mat3<T>::Identity());
    const Vec3<T> q = Vinv * Eigen::Map<const Vec3<T>>(gl_.data() + 3 * l);
    const int s0 = s.slot_begin[l], s1 = s.slot_begin[l + 1];
    for (int i = s0; i < s1; ++i) {
      T* Yi = Y_.data() + 18 * (i - s0);
      if (s.slot_dim[i] == 6) couplingTerms<6>(W_.data() + s.slot_woff[i], Vinv, q, s.slot_col[i], Yi);
      else couplingTerms<3>(W_.data() + s.slot_woff[i], Vinv, q, s.slot_col[i], Yi);
    }
    for (int i = s0; i < s1; ++i) {
      const T* Yi = Y_.data() + 18 * (i - s0);
      const int di = s.slot_dim[i], ci = slot_cc_[i];
      if (di == 6) schurDiag<6>(ci, Yi, W_.data() + s.slot_woff[i]);
      else schurDiag<3>(ci, Yi, W_.data() + s.slot_woff[i]);
      for (int j = i + 1; j < s1; ++j) schurPairDyn(di, s.slot_dim[j], ci, slot_cc_[j], Yi, W_.data() + s.slot_woff[j]);
    }
  }
  // S -= Sc (upper triangles; the compact order is the reduced order).
  for (int j = 0; j < nc_; ++j) {
    T* Sj = S_.data() + std::size_t(full_of_[j]) * nr_;
    const T* Scj = Sc_.data() + std::size_t(j) * nc_;
    for (int i = 0; i <= j; ++i) Sj[full_of_[i]] -= Scj[i];
  }
  ++sum.schur_builds;
  const double t1 = detail::threadSeconds();
  sum.time_schur_s += t1 - t0;
  if (nr_ > 0) {
    Eigen::Ref<MatrixX> Sref(S_);
    Eigen::LLT<Eigen::Ref<MatrixX>, Eigen::Upper> chol(Sref);
    if (chol.info() != Eigen::Success) {
      sum.time_cholesky_s += detail::threadSeconds() - t1;
      return false;
    }
    dr_ = b_;
    chol.solveInPlace(dr_);
    if (!dr_.allFinite()) return false;
  }
  const double t2 = detail::threadSeconds();
  sum.time_cholesky_s += t2 - t1;
  for (int l = 0; l < nl_; ++l) {
    Vec3<T> r = -Eigen::Map<const Vec3<T>>(gl_.data() + 3 * l);
    for (int i = s.slot_begin[l]; i < s.slot_begin[l + 1]; ++i) {
      if (s.slot_dim[i] == 6) backTerm<6>(W_.data() + s.slot_woff[i], s.slot_col[i], r);
      else backTerm<3>(W_.data() + s.slot_woff[i], s.slot_col[i], r);
    }
    Eigen::Map<Vec3<T>>(dl_.data() + 3 * l) = Eigen::Map<const Mat3<T>>(Vinv_.data() + 9 * l) * r;
  }
  sum.time_backsub_s += detail::threadSeconds() - t2;
  return true;
}

/// Convenience: solve with the given options.
template <typename T>
Summary solve(Problem<T>& problem, const Options& options = {}) {
  LevenbergMarquardt<T> lm(options);
  return lm.solve(problem);
}

}  // namespace furrow::solver

#if defined(FURROW_SOLVER_EXTERN_TEMPLATES)
// Build-time option of furrow's own builds (the tests, furrow::slam): the solver for float and
// double is instantiated once (tests/support/solver_instances.cpp, runtime/slam/src/
// solver_instances.cpp) instead of in every source that uses it. Header-only users leave it
// undefined and get the usual implicit instantiation.
extern template class furrow::solver::LevenbergMarquardt<float>;
extern template class furrow::solver::LevenbergMarquardt<double>;
#endif
