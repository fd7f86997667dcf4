#pragma once
/// @file
/// A non-linear least-squares problem for the furrow solver: parameter blocks on the manifolds
/// of cost.hpp, residual blocks made of a cost functor, a square-root information and a robust
/// loss,
///
///     F(x) = ½ Σ_i ρ_i(‖L_i r_i(x)‖²),
///
/// minimised by `solver::LevenbergMarquardt` (levenberg_marquardt.hpp).
///
/// Storage: the problem keeps its own contiguous ambient copy of every block (read from the
/// user's memory at the start of a solve, written back only with the final accepted values).
/// Residual blocks are stored by functor type: one group per type holding a flat array of
/// entries with fixed-size Jacobians, so that evaluating, whitening, robustifying and
/// accumulating the normal equations of a whole group costs one virtual call.
///
/// Landmark-like blocks (Vec3 added with `eliminate = true`) are removed by a Schur complement;
/// a residual may touch at most one of them. Residuals are processed in the order they were
/// added: adding them landmark by landmark keeps the per-landmark accumulators hot in cache.

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/solver/cost.hpp"
#include "furrow/solver/loss.hpp"

namespace furrow::solver {

/// Index of a parameter block in its problem.
using BlockId = int;

/// Handle of a residual block: its functor-type group and its index in that group.
struct ResidualId {
  int group = -1;
  int index = -1;
  friend bool operator==(const ResidualId&, const ResidualId&) = default;
};

template <typename T>
class LevenbergMarquardt;

namespace detail {

template <int Begin, int End, typename F>
inline void staticFor(F&& f) {
  if constexpr (Begin < End) {
    f(std::integral_constant<int, Begin>{});
    staticFor<Begin + 1, End>(f);
  }
}

inline constexpr int kFixedCol = -1;   ///< column of a block held constant
inline constexpr int kLandmarkCol = -2;  ///< column of an eliminated block

/// The normal equations being assembled (all storage owned by the solver).
///   H  nr x nr, column-major, upper triangle of the reduced (non-eliminated) block;
///   g  nr, gradient Jᵀ r̃ of the reduced part;
///   V  9 per landmark (3x3, column-major), gl 3 per landmark;
///   W  the landmark-to-reduced coupling blocks Jₗᵀ J_b (3 x dim(b)), at offsets fixed by the
///      structure.
template <typename T>
struct NormalEquations {
  int nr = 0;
  T* H = nullptr;
  T* g = nullptr;
  T* V = nullptr;
  T* gl = nullptr;
  T* W = nullptr;
};

/// Per-block structure resolved at the start of a solve.
struct Structure {
  std::vector<int> ambient;  ///< ambient offset of each block
  std::vector<int> col;      ///< reduced column, kFixedCol or kLandmarkCol
  std::vector<int> landmark; ///< landmark index of eliminated blocks, else -1
  // Per landmark, its coupling slots sorted by reduced column (CSR).
  std::vector<int> slot_begin;  ///< nl + 1
  std::vector<int> slot_block;  ///< block id of each slot
  std::vector<int> slot_col;    ///< reduced column of each slot
  std::vector<int> slot_dim;    ///< tangent dim of each slot's block
  std::vector<int> slot_woff;   ///< offset of each slot's 3 x dim block in W
  int wsize = 0;
  int nr = 0;
  int nl = 0;
  /// Scratch of `prepare`: which W slots / landmarks already have a writer (in linearisation
  /// order), so that the first writer assigns instead of adding and W, V, gl need no zeroing.
  std::vector<unsigned char> w_written, l_written;
  int findSlot(int lm, int block) const {
    for (int s = slot_begin[lm]; s < slot_begin[lm + 1]; ++s)
      if (slot_block[s] == block) return slot_woff[s];
    return -1;
  }
};

// Kernels of the per-block work of Group, on raw column-major storage. Each is instantiated
// once per shape (R, D...), not once per (block a, block b) pair of every functor type: GCC 12
// spends most of a test source's compile time in overload resolution of the Eigen expressions
// inside the per-block lambdas, so those lambdas only compute offsets and call these.

/// Upper triangle of H(c.., c..) += Jᵀ J, J R x D (the lower triangle of the diagonal blocks of
/// H is never read: S copies H and is factored from its upper triangle).
template <typename T, int R, int D>
inline void addGramUpper(T* H, int ld, const T* Jp) {
  const Eigen::Map<const Mat<T, R, D>> J(Jp);
  for (int c = 0; c < D; ++c)
    for (int r = 0; r <= c; ++r) H[r + c * ld] += J.col(r).dot(J.col(c));
}
/// out (D) = Jᵀ r (set) or += Jᵀ r, J R x D.
template <typename T, int R, int D>
inline void addJtr(T* out, const T* Jp, const T* rp, bool set) {
  const Eigen::Map<const Mat<T, R, D>> J(Jp);
  const Eigen::Map<const Mat<T, R, 1>> r(rp);
  Eigen::Map<Mat<T, D, 1>> o(out);
  if (set) o.noalias() = J.transpose() * r;
  else o.noalias() += J.transpose() * r;
}
/// out (DA x DB, column stride ld) += Jaᵀ Jb; Ja R x DA, Jb R x DB.
template <typename T, int R, int DA, int DB>
inline void addJtJ(T* out, int ld, const T* Jap, const T* Jbp) {
  const Eigen::Map<const Mat<T, R, DA>> Ja(Jap);
  const Eigen::Map<const Mat<T, R, DB>> Jb(Jbp);
  Eigen::Map<Mat<T, DA, DB>, 0, Eigen::OuterStride<>> o(out, Eigen::OuterStride<>(ld));
  o.noalias() += Ja.transpose() * Jb;
}
/// out (DA x DB, contiguous) = Jaᵀ Jb (set) or += Jaᵀ Jb.
template <typename T, int R, int DA, int DB>
inline void addJtJPacked(T* out, const T* Jap, const T* Jbp, bool set) {
  const Eigen::Map<const Mat<T, R, DA>> Ja(Jap);
  const Eigen::Map<const Mat<T, R, DB>> Jb(Jbp);
  Eigen::Map<Mat<T, DA, DB>> o(out);
  if (set) o.noalias() = Ja.transpose() * Jb;
  else o.noalias() += Ja.transpose() * Jb;
}
/// J (R x D) ← diag(d) J.
template <typename T, int R, int D>
inline void scaleRows(T* Jp, const Mat<T, R, 1>& d) {
  Eigen::Map<Mat<T, R, D>> J(Jp);
  J = d.asDiagonal() * J;
}
/// J (R x D) ← L J (L diagonal when `diag`), then times `scale` unless it is 1.
template <typename T, int R, int D>
inline void whiten(T* Jp, const Mat<T, R, R>& L, bool diag, T scale) {
  Eigen::Map<Mat<T, R, D>> J(Jp);
  if (diag) J = L.diagonal().asDiagonal() * J;
  else J = (L * J).eval();
  if (scale != T(1)) J *= scale;
}
/// J (R x D) ← the robust correction of the whitened L J (loss.hpp), rw the whitened residual.
template <typename T, int R, int D>
inline void whitenCorrect(T* Jp, const Mat<T, R, R>& L, bool diag, const Corrector<T>& corr, const Mat<T, R, 1>& rw) {
  whiten<T, R, D>(Jp, L, diag, T(1));
  Eigen::Map<Mat<T, R, D>> J(Jp);
  corr.correctJacobian(rw, J);
}
/// Jout(row.., c..) += the corrected L J (J R x D), for the dense reference evaluation.
template <typename T, int R, int D>
inline void denseBlock(Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& Jout, int row, int c, const T* Jp,
                       const Mat<T, R, R>& L, const Corrector<T>& corr, const Mat<T, R, 1>& rw) {
  Mat<T, R, D> Jk = L * Eigen::Map<const Mat<T, R, D>>(Jp);
  corr.correctJacobian(rw, Jk);
  Jout.template block<R, D>(row, c) += Jk;
}
/// All entries of J (R x D) finite.
template <typename T, int R, int D>
inline bool allFinite(const T* Jp) {
  return Eigen::Map<const Mat<T, R, D>>(Jp).allFinite();
}

template <typename T>
class GroupBase {
 public:
  using VectorX = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using MatrixX = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  virtual ~GroupBase() = default;
  virtual int size() const = 0;
  virtual int residualDim() const = 0;
  virtual int numActive() const = 0;
  virtual bool isActive(int i) const = 0;
  virtual void setActive(int i, bool active) = 0;
  virtual void remove(int i) = 0;
  virtual bool isRemoved(int i) const = 0;
  virtual bool touches(int i, BlockId b) const = 0;
  /// (landmark, block) pairs of the active residuals touching a landmark and a free block.
  virtual void collectLinks(const Structure& s, std::vector<std::pair<int, int>>& links) const = 0;
  /// Resolves the per-entry offsets from the structure; clears the per-solve exclusions.
  /// Marks, per entry, whether it is the first (in linearisation order) to write its
  /// landmark's V, gl and its W slots (s.w_written / s.l_written are updated).
  virtual void prepare(Structure& s) = 0;
  /// Pre-allocates room for n residuals.
  virtual void reserve(int n) = 0;
  /// Evaluates, whitens, robustifies and accumulates every active residual at x. Adds Σρ to
  /// cost. With `first`, residuals that fail (false or non-finite) are excluded from this solve
  /// and counted in `excluded`; otherwise a failure returns false. With `assign`, the first
  /// writer of each landmark's V, gl and of each W slot assigns (they need no zeroing; valid
  /// only when no residual is excluded), otherwise everything is added to zeroed storage.
  virtual bool linearize(const T* x, NormalEquations<T>& ne, double& cost, bool first, bool assign,
                         int& excluded) = 0;
  /// Adds Σρ over the active, not excluded residuals at x; false if one fails or is non-finite.
  virtual bool cost(const T* x, double& cost) const = 0;
  /// Whitened squared norm ‖L r‖² of entry i at x; false if it cannot be evaluated.
  virtual bool chi2(int i, const T* x, T& out) const = 0;
  /// Dense corrected residual and Jacobian rows of the active residuals (tests / reference).
  /// Columns: reduced columns first, then 3 per landmark after `nr`.
  virtual bool evaluateDense(const T* x, const Structure& s, int& row, VectorX* r, MatrixX* J,
                             double& cost) const = 0;
  /// Rows the active residuals take in evaluateDense.
  virtual int denseRows() const = 0;
};

template <typename T, typename C>
class Group final : public GroupBase<T> {
 public:
  static constexpr int R = C::kResidualDim;
  static constexpr int N = static_cast<int>(C::kBlocks.size());
  static constexpr std::array<int, N> kTan = [] {
    std::array<int, N> a{};
    for (int k = 0; k < N; ++k) a[k] = tangentDim(C::kBlocks[k]);
    return a;
  }();
  static constexpr std::array<int, N> kOff = [] {
    std::array<int, N> a{};
    int o = 0;
    for (int k = 0; k < N; ++k) a[k] = o, o += tangentDim(C::kBlocks[k]);
    return a;
  }();
  static constexpr int kTotal = [] {
    int o = 0;
    for (int k = 0; k < N; ++k) o += tangentDim(C::kBlocks[k]);
    return o;
  }();
  using Residual = Mat<T, R, 1>;
  using Jacobian = Mat<T, R, kTotal>;
  using SqrtInfo = Mat<T, R, R>;
  using typename GroupBase<T>::VectorX;
  using typename GroupBase<T>::MatrixX;

  /// One residual. The square-root information is interned (`li` indexes Ls_; consecutive
  /// residuals with the same L share one copy), which keeps the entries small and contiguous.
  struct Entry {
    C cost;
    Loss<T> loss;
    std::array<int, N> block{};
    std::array<int, N> amb{};
    std::array<int, N> col{};
    std::array<int, N> woff{};
    int li = 0;
    int lm = -1;
    bool active = true;
    bool removed = false;
    bool excluded = false;
    bool first_l = false;               ///< first writer of its landmark's V and gl
    std::array<bool, N> first_w{};      ///< first writer of W slot woff[k]
  };

  int add(C&& c, const std::array<int, N>& blocks, const SqrtInfo& L, const Loss<T>& loss) {
    if (Ls_.empty() || !(Ls_.back().array() == L.array()).all()) {
      Ls_.push_back(L);
      // Diagonal L: whitening is a row scaling (exact zeros off the diagonal, so the same result).
      Ldiag_.push_back((L.array() * (T(1) - Mat<T, R, R>::Identity().array()) == T(0)).all());
    }
    entries_.push_back(Entry{std::move(c), loss, blocks, {}, {}, {}, static_cast<int>(Ls_.size()) - 1});
    return static_cast<int>(entries_.size()) - 1;
  }
  const Entry& entry(int i) const { return entries_[i]; }
  const SqrtInfo& sqrtInfo(int i) const { return Ls_[entries_[i].li]; }
  void reserve(int n) override { entries_.reserve(static_cast<std::size_t>(n)); }

  int size() const override { return static_cast<int>(entries_.size()); }
  int residualDim() const override { return R; }
  int numActive() const override {
    int n = 0;
    for (const auto& e : entries_) n += e.active;
    return n;
  }
  bool isActive(int i) const override { return entries_[i].active; }
  void setActive(int i, bool a) override {
    if (entries_[i].removed && a) throw InvalidInput("furrow::solver::Problem: cannot re-activate a removed residual");
    entries_[i].active = a;
  }
  void remove(int i) override { entries_[i].active = false, entries_[i].removed = true; }
  bool isRemoved(int i) const override { return entries_[i].removed; }
  bool touches(int i, BlockId b) const override {
    for (int k = 0; k < N; ++k)
      if (entries_[i].block[k] == b) return true;
    return false;
  }

  void collectLinks(const Structure& s, std::vector<std::pair<int, int>>& links) const override {
    for (const auto& e : entries_) {
      if (!e.active) continue;
      int lm = -1;
      for (int k = 0; k < N; ++k)
        if (s.col[e.block[k]] == kLandmarkCol) lm = s.landmark[e.block[k]];
      if (lm < 0) continue;
      for (int k = 0; k < N; ++k)
        if (s.col[e.block[k]] >= 0) links.emplace_back(lm, e.block[k]);
    }
  }

  void prepare(Structure& s) override {
    for (auto& e : entries_) {
      e.excluded = false;
      e.lm = -1;
      for (int k = 0; k < N; ++k) {
        e.amb[k] = s.ambient[e.block[k]];
        e.col[k] = s.col[e.block[k]];
        if (e.col[k] == kLandmarkCol) e.lm = s.landmark[e.block[k]];
      }
      for (int k = 0; k < N; ++k) e.woff[k] = (e.lm >= 0 && e.col[k] >= 0) ? s.findSlot(e.lm, e.block[k]) : -1;
      e.first_l = false;
      e.first_w.fill(false);
      if (!e.active || e.lm < 0) continue;
      if (!s.l_written[e.lm]) e.first_l = true, s.l_written[e.lm] = 1;
      for (int k = 0; k < N; ++k) {
        if (e.woff[k] < 0) continue;
        const int w = e.woff[k] / 3;  // W offsets are multiples of 3 (3 x dim blocks)
        if (!s.w_written[w]) e.first_w[k] = true, s.w_written[w] = 1;
      }
    }
  }

  bool linearize(const T* x, NormalEquations<T>& ne, double& cost, bool first, bool assign, int& excluded) override {
    Residual r;
    Jacobian J;
    double sum = 0;  // summed per group as in cost(), so both give bit-identical costs
    for (auto& e : entries_) {
      if (!e.active || e.excluded) continue;
      const T* p[N];
      T* jp[N];
      for (int k = 0; k < N; ++k) {
        p[k] = x + e.amb[k];
        jp[k] = e.col[k] == kFixedCol ? nullptr : J.data() + R * kOff[k];
      }
      const bool ok = e.cost.evaluate(p, r.data(), jp);
      if (first) {
        bool good = ok && r.allFinite();
        if (good)
          staticFor<0, N>([&](auto K) {
            if (e.col[K] != kFixedCol) good = good && allFinite<T, R, kTan[K]>(J.data() + R * kOff[K]);
          });
        if (!good) {
          e.excluded = true;
          ++excluded;
          continue;
        }
      } else if (!ok) {
        return false;
      }
      const SqrtInfo& L = Ls_[e.li];
      const bool diag = Ldiag_[e.li];
      Residual rw;
      if (diag) rw = L.diagonal().cwiseProduct(r);
      else rw.noalias() = L * r;
      const T s = rw.squaredNorm();
      Residual rc = rw;
      // Row scaling of J when whitening and robust correction are both plain scalings.
      T jscale = T(1);
      bool plain = true;
      if (e.loss.type() == LossType::kTrivial) {
        sum += double(s);
      } else {
        T rho[3];
        e.loss.evaluate(s, rho);
        sum += double(rho[0]);
        const Corrector<T> corr(s, rho);
        if (corr.isPlainScaling()) {
          jscale = corr.jacobianScaling();
          rc *= corr.residualScaling();
        } else {
          plain = false;
          staticFor<0, N>([&](auto K) {
            if (e.col[K] != kFixedCol) whitenCorrect<T, R, kTan[K]>(J.data() + R * kOff[K], L, diag, corr, rw);
          });
          corr.correctResidual(rc);
        }
      }
      if (plain) {
        if (diag) {
          const Residual d = jscale * L.diagonal();
          staticFor<0, N>([&](auto K) {
            if (e.col[K] != kFixedCol) scaleRows<T, R, kTan[K]>(J.data() + R * kOff[K], d);
          });
        } else {
          staticFor<0, N>([&](auto K) {
            if (e.col[K] != kFixedCol) whiten<T, R, kTan[K]>(J.data() + R * kOff[K], L, false, jscale);
          });
        }
      }
      accumulate(e, J, rc, ne, assign);
    }
    cost += sum;
    return true;
  }

  bool cost(const T* x, double& cost) const override {
    Residual r;
    double sum = 0;
    for (const auto& e : entries_) {
      if (!e.active || e.excluded) continue;
      const T* p[N];
      for (int k = 0; k < N; ++k) p[k] = x + e.amb[k];
      if (!e.cost.evaluate(p, r.data(), nullptr)) return false;
      const SqrtInfo& L = Ls_[e.li];
      Residual rw;  // as in linearize
      if (Ldiag_[e.li]) rw = L.diagonal().cwiseProduct(r);
      else rw.noalias() = L * r;
      const T s = rw.squaredNorm();
      sum += double(e.loss.type() == LossType::kTrivial ? s : e.loss.value(s));
    }
    if (!std::isfinite(sum)) return false;
    cost += sum;
    return true;
  }

  bool chi2(int i, const T* x, T& out) const override {
    const Entry& e = entries_[i];
    const T* p[N];
    for (int k = 0; k < N; ++k) p[k] = x + e.amb[k];
    Residual r;
    if (!e.cost.evaluate(p, r.data(), nullptr)) return false;
    out = (Ls_[e.li] * r).squaredNorm();
    return std::isfinite(double(out));
  }

  int denseRows() const override { return R * numActive(); }

  bool evaluateDense(const T* x, const Structure& s, int& row, VectorX* rout, MatrixX* Jout,
                     double& cost) const override {
    Residual r;
    Jacobian J;
    for (const auto& e : entries_) {
      if (!e.active) continue;
      const T* p[N];
      T* jp[N];
      for (int k = 0; k < N; ++k) {
        p[k] = x + e.amb[k];
        jp[k] = e.col[k] == kFixedCol ? nullptr : J.data() + R * kOff[k];
      }
      if (!e.cost.evaluate(p, r.data(), jp)) return false;
      const SqrtInfo& L = Ls_[e.li];
      const Residual rw = L * r;
      const T sq = rw.squaredNorm();
      T rho[3];
      e.loss.evaluate(sq, rho);
      cost += double(rho[0]);
      const Corrector<T> corr(sq, rho);
      Residual rc = rw;
      corr.correctResidual(rc);
      if (rout) rout->template segment<R>(row) = rc;
      if (Jout) {
        staticFor<0, N>([&](auto K) {
          if (e.col[K] == kFixedCol) return;
          const int c = e.col[K] == kLandmarkCol ? s.nr + 3 * e.lm : e.col[K];
          denseBlock<T, R, kTan[K]>(*Jout, row, c, J.data() + R * kOff[K], L, corr, rw);
        });
      }
      row += R;
    }
    return true;
  }

 private:
  // H, g, V, gl, W += the contributions of one corrected residual (with `assign`, the first
  // writer of V, gl and of a W slot stores instead of adding).
  static void accumulate(const Entry& e, const Jacobian& J, const Residual& r, NormalEquations<T>& ne, bool assign) {
    const int nr = ne.nr;
    const bool set_l = assign && e.first_l;
    staticFor<0, N>([&](auto A) {
      constexpr int a = decltype(A)::value;
      constexpr int da = kTan[a];
      const int ca = e.col[a];
      if (ca == kFixedCol) return;
      const T* Ja = J.data() + R * kOff[a];
      if (ca == kLandmarkCol) {
        if constexpr (da == 3) addJtr<T, R, 3>(ne.gl + 3 * e.lm, Ja, r.data(), set_l);
      } else {
        addJtr<T, R, da>(ne.g + ca, Ja, r.data(), false);
      }
      staticFor<a, N>([&](auto B) {
        constexpr int b = decltype(B)::value;
        constexpr int db = kTan[b];
        const int cb = e.col[b];
        if (cb == kFixedCol) return;
        const T* Jb = J.data() + R * kOff[b];
        if constexpr (a == b) {
          if (ca == kLandmarkCol) {
            if constexpr (da == 3) addJtJPacked<T, R, 3, 3>(ne.V + 9 * e.lm, Ja, Ja, set_l);
          } else {
            addGramUpper<T, R, da>(ne.H + ca + ca * nr, nr, Ja);
          }
        } else if (ca == kLandmarkCol) {
          if constexpr (da == 3) addJtJPacked<T, R, 3, db>(ne.W + e.woff[b], Ja, Jb, assign && e.first_w[b]);
        } else if (cb == kLandmarkCol) {
          if constexpr (db == 3) addJtJPacked<T, R, 3, da>(ne.W + e.woff[a], Jb, Ja, assign && e.first_w[a]);
        } else if (ca < cb) {
          addJtJ<T, R, da, db>(ne.H + ca + cb * nr, nr, Ja, Jb);
        } else {
          addJtJ<T, R, db, da>(ne.H + cb + ca * nr, nr, Jb, Ja);
        }
      });
    });
  }

  std::vector<SqrtInfo> Ls_;              ///< interned square-root informations
  std::vector<unsigned char> Ldiag_;      ///< Ls_[i] is diagonal
  std::vector<Entry> entries_;
};

template <typename C>
inline const void* typeTag() {
  static const char tag = 0;
  return &tag;
}

}  // namespace detail

/// The least-squares problem. Not thread-safe; the blocks' memory must outlive it.
template <typename T>
class Problem {
 public:
  using Scalar = T;
  using VectorX = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using MatrixX = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

  Problem() = default;
  Problem(const Problem&) = delete;
  Problem& operator=(const Problem&) = delete;

  /// A pose block (kPose manifold) on the user's SE3.
  BlockId addPose(SE3<T>* pose) { return addBlock(Manifold::kPose, pose, false); }
  /// A rotation block (kRotation manifold) on the user's SO3.
  BlockId addRotation(SO3<T>* rotation) { return addBlock(Manifold::kRotation, rotation, false); }
  /// A Euclidean 3-vector block (velocity, bias, ...), kept in the reduced system.
  BlockId addVector3(Vec3<T>* v) { return addBlock(Manifold::kEuclidean3, v, false); }
  /// A landmark: a Euclidean 3-vector eliminated by the Schur complement.
  BlockId addLandmark(Vec3<T>* p) { return addBlock(Manifold::kEuclidean3, p, true); }

  /// Holds a block constant (or frees it again).
  void setFixed(BlockId b, bool fixed = true) {
    block(b).fixed = fixed;
    dirty_ = true;
  }
  bool isFixed(BlockId b) const { return block(b).fixed; }
  int numBlocks() const { return static_cast<int>(blocks_.size()); }
  Manifold manifold(BlockId b) const { return block(b).manifold; }
  bool isLandmark(BlockId b) const { return block(b).eliminate; }

  /// Adds a residual block: functor `c` on `blocks` (one per entry of C::kBlocks, matching
  /// manifolds, no block twice, at most one landmark), whitened by the square-root information
  /// `sqrt_info` (see noise.hpp) and robustified by `loss`.
  template <CostFunctor C>
  ResidualId addResidual(C c, const std::array<BlockId, C::kBlocks.size()>& blocks,
                         const Mat<T, C::kResidualDim, C::kResidualDim>& sqrt_info,
                         const Loss<T>& loss = Loss<T>()) {
    static_assert(std::is_same_v<typename C::Scalar, T>, "the cost functor's Scalar must be the problem's");
    static_assert(C::kResidualDim > 0);
    int nlm = 0;
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      const BlockInfo& b = block(blocks[k]);
      if (b.manifold != C::kBlocks[k])
        throw InvalidInput("furrow::solver::Problem::addResidual: block " + std::to_string(blocks[k]) +
                           " is not on the manifold the functor expects at position " + std::to_string(k));
      for (std::size_t j = 0; j < k; ++j)
        if (blocks[j] == blocks[k]) throw InvalidInput("furrow::solver::Problem::addResidual: a block appears twice");
      nlm += b.eliminate;
    }
    if (nlm > 1) throw InvalidInput("furrow::solver::Problem::addResidual: a residual may touch at most one landmark");
    if (!sqrt_info.allFinite())
      throw InvalidInput("furrow::solver::Problem::addResidual: non-finite square-root information");
    dirty_ = true;
    const int g = groupIndex<C>();
    auto* grp = static_cast<detail::Group<T, C>*>(groups_[g].get());
    return ResidualId{g, grp->add(std::move(c), blocks, sqrt_info, loss)};
  }

  /// Pre-allocates room for n more parameter blocks (optional; makes building cheaper).
  void reserveBlocks(int n) {
    blocks_.reserve(blocks_.size() + static_cast<std::size_t>(std::max(0, n)));
    user_to_block_.reserve(user_to_block_.size() + static_cast<std::size_t>(std::max(0, n)));
  }
  /// Pre-allocates room for n more residuals of functor type C (optional).
  template <CostFunctor C>
  void reserveResiduals(int n) {
    auto* grp = groups_[groupIndex<C>()].get();
    grp->reserve(grp->size() + std::max(0, n));
  }

  int numGroups() const { return static_cast<int>(groups_.size()); }
  int groupSize(int g) const { return groups_.at(g)->size(); }
  int numResiduals() const {
    int n = 0;
    for (const auto& g : groups_) n += g->size();
    return n;
  }
  /// Every residual id, in insertion order within each group.
  std::vector<ResidualId> residualIds() const {
    std::vector<ResidualId> ids;
    for (int g = 0; g < numGroups(); ++g)
      for (int i = 0; i < groups_[g]->size(); ++i) ids.push_back({g, i});
    return ids;
  }

  /// Deactivated residuals are left out of solves until re-activated.
  void setActive(ResidualId id, bool active) {
    group(id)->setActive(id.index, active);
    dirty_ = true;
  }
  bool isActive(ResidualId id) const { return group(id)->isActive(id.index); }
  /// Removes a residual for good (it stays counted in numResiduals but never comes back).
  void removeResidual(ResidualId id) {
    group(id)->remove(id.index);
    dirty_ = true;
  }
  bool isRemoved(ResidualId id) const { return group(id)->isRemoved(id.index); }

  /// Whitened squared norm χ² = ‖L r‖² of a residual at the problem's current values (after a
  /// solve: the final accepted state; before any: the user's values). False if the functor
  /// cannot evaluate it there.
  bool chi2(ResidualId id, T& out) {
    ensureState();
    return group(id)->chi2(id.index, x_.data(), out);
  }

  /// Ambient state read from the user's memory (all blocks, layout of cost.hpp).
  VectorX userState() const {
    VectorX x(ambient_size_);
    for (const auto& b : blocks_) readBlock(b, x.data() + b.ambient);
    return x;
  }
  /// Tangent dimension of the free blocks: reduced blocks, then 3 per free landmark.
  int tangentDim() {
    prepareStructure();
    return structure_.nr + 3 * structure_.nl;
  }
  /// out = x ⊕ δ, δ in the tangent ordering of `tangentDim()`.
  void plus(const VectorX& x, const VectorX& delta, VectorX& out) {
    prepareStructure();
    out = x;
    plusImpl(x.data(), delta.data(), delta.data() + structure_.nr, out.data());
  }
  /// Dense evaluation at the ambient state x of every active residual: cost ½ Σρ, the
  /// robust-corrected whitened residuals r̃ and Jacobian J̃ (free tangent columns as in
  /// `plus`). For tests and reference solvers; allocates.
  bool evaluate(const VectorX& x, double* cost, VectorX* r, MatrixX* J) {
    prepareStructure();
    int rows = 0;
    for (const auto& g : groups_) rows += g->denseRows();
    if (r) r->setZero(rows);
    if (J) J->setZero(rows, structure_.nr + 3 * structure_.nl);
    int row = 0;
    double c = 0;
    for (const auto& g : groups_)
      if (!g->evaluateDense(x.data(), structure_, row, r, J, c)) return false;
    if (cost) *cost = 0.5 * c;
    return true;
  }

 private:
  friend class LevenbergMarquardt<T>;

  struct BlockInfo {
    Manifold manifold;
    void* user;
    int ambient;
    bool fixed;
    bool eliminate;
  };

  BlockId addBlock(Manifold m, void* user, bool eliminate) {
    if (user == nullptr) throw InvalidInput("furrow::solver::Problem: null parameter block");
    if (!user_to_block_.emplace(user, static_cast<int>(blocks_.size())).second)
      throw InvalidInput("furrow::solver::Problem: this memory is already a parameter block");
    blocks_.push_back(BlockInfo{m, user, ambient_size_, false, eliminate});
    dirty_ = true;
    ambient_size_ += ambientDim(m);
    return static_cast<BlockId>(blocks_.size()) - 1;
  }
  const BlockInfo& block(BlockId b) const {
    if (b < 0 || b >= numBlocks()) throw InvalidInput("furrow::solver::Problem: unknown block id " + std::to_string(b));
    return blocks_[b];
  }
  BlockInfo& block(BlockId b) { return const_cast<BlockInfo&>(static_cast<const Problem*>(this)->block(b)); }
  detail::GroupBase<T>* group(ResidualId id) const {
    if (id.group < 0 || id.group >= numGroups() || id.index < 0 || id.index >= groups_[id.group]->size())
      throw InvalidInput("furrow::solver::Problem: unknown residual id");
    return groups_[id.group].get();
  }
  template <typename C>
  int groupIndex() {
    const void* tag = detail::typeTag<C>();
    for (std::size_t i = 0; i < group_tags_.size(); ++i)
      if (group_tags_[i] == tag) return static_cast<int>(i);
    groups_.push_back(std::make_unique<detail::Group<T, C>>());
    group_tags_.push_back(tag);
    return static_cast<int>(groups_.size()) - 1;
  }

  static void readBlock(const BlockInfo& b, T* dst) {
    switch (b.manifold) {
      case Manifold::kPose: static_cast<const SE3<T>*>(b.user)->toData(dst); break;
      case Manifold::kRotation: {
        const T* q = static_cast<const SO3<T>*>(b.user)->data();
        std::copy(q, q + 4, dst);
        break;
      }
      case Manifold::kEuclidean3: {
        const T* v = static_cast<const Vec3<T>*>(b.user)->data();
        std::copy(v, v + 3, dst);
        break;
      }
    }
  }
  static void writeBlock(const BlockInfo& b, const T* src) {
    switch (b.manifold) {
      case Manifold::kPose: *static_cast<SE3<T>*>(b.user) = SE3<T>::fromData(src); break;
      case Manifold::kRotation: *static_cast<SO3<T>*>(b.user) = SO3<T>::fromData(src); break;
      case Manifold::kEuclidean3: *static_cast<Vec3<T>*>(b.user) = Eigen::Map<const Vec3<T>>(src); break;
    }
  }
  /// Ambient values finite and quaternions of non-zero norm.
  static bool validBlock(const BlockInfo& b, const T* v) {
    const int n = ambientDim(b.manifold);
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(double(v[i]))) return false;
    if (b.manifold != Manifold::kEuclidean3) {
      const T n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3];
      if (!(n2 > T(1e-6))) return false;
    }
    return true;
  }

  /// Block ⊕ for one block: dst = src ⊕ d.
  static void plusBlock(Manifold m, const T* src, const T* d, T* dst) {
    switch (m) {
      case Manifold::kPose: {
        const SE3<T> P = SE3<T>::fromData(src);
        P.plus(Eigen::Map<const Vec6<T>>(d)).toData(dst);
        break;
      }
      case Manifold::kRotation: {
        const SO3<T> Rn = SO3<T>::fromData(src).plus(Eigen::Map<const Vec3<T>>(d));
        std::copy(Rn.data(), Rn.data() + 4, dst);
        break;
      }
      case Manifold::kEuclidean3:
        dst[0] = src[0] + d[0], dst[1] = src[1] + d[1], dst[2] = src[2] + d[2];
        break;
    }
  }
  /// out = x ⊕ (dr, dl) for the free blocks (out's fixed blocks untouched).
  void plusImpl(const T* x, const T* dr, const T* dl, T* out) const {
    for (std::size_t i = 0; i < blocks_.size(); ++i) {
      const BlockInfo& b = blocks_[i];
      const int c = structure_.col[i];
      if (c == detail::kFixedCol) continue;
      const T* d = c == detail::kLandmarkCol ? dl + 3 * structure_.landmark[i] : dr + c;
      plusBlock(b.manifold, x + b.ambient, d, out + b.ambient);
    }
  }

  /// Columns, landmark indices and coupling slots from the current blocks and active residuals.
  void prepareStructure() {
    detail::Structure& s = structure_;
    const int nb = numBlocks();
    s.ambient.resize(nb);
    s.col.assign(nb, detail::kFixedCol);
    s.landmark.assign(nb, -1);
    s.nr = s.nl = 0;
    for (int i = 0; i < nb; ++i) {
      s.ambient[i] = blocks_[i].ambient;
      if (blocks_[i].fixed) continue;
      if (blocks_[i].eliminate) {
        s.col[i] = detail::kLandmarkCol;
        s.landmark[i] = s.nl++;
      } else {
        s.col[i] = s.nr;
        s.nr += solver::tangentDim(blocks_[i].manifold);
      }
    }
    std::vector<std::pair<int, int>> links;
    for (const auto& g : groups_) g->collectLinks(s, links);
    // Sort by landmark then reduced column, so each landmark's slots are in column order.
    std::sort(links.begin(), links.end(), [&](const auto& a, const auto& b) {
      return a.first != b.first ? a.first < b.first : s.col[a.second] < s.col[b.second];
    });
    links.erase(std::unique(links.begin(), links.end()), links.end());
    s.slot_begin.assign(s.nl + 1, 0);
    s.slot_block.resize(links.size());
    s.slot_col.resize(links.size());
    s.slot_dim.resize(links.size());
    s.slot_woff.resize(links.size());
    s.wsize = 0;
    for (std::size_t k = 0; k < links.size(); ++k) {
      const int b = links[k].second;
      s.slot_begin[links[k].first + 1]++;
      s.slot_block[k] = b;
      s.slot_col[k] = s.col[b];
      s.slot_dim[k] = solver::tangentDim(blocks_[b].manifold);
      s.slot_woff[k] = s.wsize;
      s.wsize += 3 * s.slot_dim[k];
    }
    for (int l = 0; l < s.nl; ++l) s.slot_begin[l + 1] += s.slot_begin[l];
    s.w_written.assign(static_cast<std::size_t>(s.wsize / 3), 0);
    s.l_written.assign(static_cast<std::size_t>(s.nl), 0);
    for (const auto& g : groups_) g->prepare(s);
    dirty_ = false;
  }
  /// x_ holds the user's values unless a solve has written its own.
  void ensureState() {
    if (static_cast<int>(x_.size()) != ambient_size_) {
      x_.resize(ambient_size_);
      for (const auto& b : blocks_) readBlock(b, x_.data() + b.ambient);
    }
    if (dirty_) prepareStructure();
  }

  std::vector<BlockInfo> blocks_;
  std::unordered_map<const void*, int> user_to_block_;
  int ambient_size_ = 0;
  std::vector<std::unique_ptr<detail::GroupBase<T>>> groups_;
  std::vector<const void*> group_tags_;
  detail::Structure structure_;
  std::vector<T> x_;  ///< the problem's ambient state (last solve's final values)
  bool dirty_ = true;  ///< structure_ out of date
};

}  // namespace furrow::solver
