#pragma once
/// @file
/// The GNSS information about a map's past, kept for a sliding-window BA once the keyframes that
/// carried the fixes have left the window: a Gaussian on one rigid correction of the map's past
/// relative to its current estimate (a linearised marginal prior reduced to the 7 dof that the
/// past's fixes observe beyond the visual-inertial shape: rotation, translation and scale), and
/// on the receiver's slowly varying bias.
///
/// State x = [ω; ρ; s; b] ∈ R¹⁰. The correction c = [ω; ρ; s] [rad, m, -] is in world
/// coordinates about the reference point p_ref and relative to the current estimate:
///   p ↦ p + ω × (p - p_ref) + s (p - p_ref) + ρ   (first order of (1 + s) Exp(ω) about p_ref, then + ρ).
/// b [m] is the receiver's bias in frame A, absolute (the fixes' error the map must not follow).
/// A fix z in A predicted as h(p) = R_A_W (p - p_W_A) + b has the residual, with r = z - R_A_W (p - p_W_A),
///   r(x) = z - h(p ⊕ c) ≈ r + J x,  J = d r / d x = [R_A_W [p - p_ref]×, -R_A_W, -R_A_W (p - p_ref), -I],
/// and each fix is folded in once, as the measurement r = -J x + n, n ~ N(0, Σ_z / w) (w: the
/// robust kernel's weight), by the Kalman update (H = -J, Joseph form):
///   S = J P Jᵀ + Σ_z / w,  K = P Hᵀ S⁻¹,  x' = x + K (r + J x),  P' = (I - K H) P (I - K H)ᵀ + K Σ_z/w Kᵀ,
/// which for a linear model equals the batch Gauss-Newton step on prior and fixes, and needs no
/// inverse of P (a state may be held: zero variance; the bias is held at 0 unless given a
/// variance, and the scale when its drift is 0).
/// The correction's mean is what the past's fixes still ask of the current estimate: when the BA
/// moves the map by Δ, `applied(Δ)` takes it off (c ← c - Δ), so the past keeps pulling towards
/// its fixes instead of only resisting motion.
///
/// Moving the reference point p_ref → p_new is a change of coordinates (ρ' = ρ + ω × d + s d,
/// d = p_new - p_ref), which also turns a yaw or scale error into the position error it causes
/// ahead: a stereo-inertial map's drift in a field is mostly yaw (cross-track) and scale of the
/// odometry (along-track, about 0.5-1 % per row measured: issue 7 note). Between keyframes the
/// map drifts: a random walk Q·dt, Q = diag(q²) for [ω_x, ω_y, ω_z, ρ_x, ρ_y, ρ_z, s]. The
/// bias is a random walk q_b²·dt too, or, with a correlation time τ, a first-order Gauss-Markov
/// process: b ← φ b, P_bb ← φ² P_bb + q_b² (τ/2)(1 - φ²), φ = exp(-dt/τ), whose stationary σ is
/// q_b √(τ/2). The bias and the translation are told apart only by their dynamics: a
/// Gauss-Markov bias returns to zero, a drift stays (the state augmentation of a coloured
/// measurement error).

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <span>

#include "furrow/common/types.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/lie/so3.hpp"

namespace furrow::gnss {

/// One fix's term: the antenna position at the current estimate, the residual and its weight.
template <typename T>
struct CorrectionTerm {
  Vec3<T> p_W;              ///< antenna position predicted by the map [m]
  Vec3<T> r_A;              ///< residual z - R_A_W (p_W - p_W_A) in A, the bias not taken off [m]
  Mat3<T> info_A;           ///< Σ_z⁻¹ in A [1/m²]
  T weight = T(1);          ///< robust-kernel weight at r (0: nothing)
};

/// Mean and covariance of a correction (rotation, translation, scale) of a map's past and of the
/// receiver's bias (see the file comment).
template <typename T>
class RigidCorrectionFilter {
 public:
  static constexpr int kDim = 10;  ///< [ω (3), ρ (3), s, b (3)]
  static constexpr int kBias = 7;  ///< index of b in the state
  using Vec6T = Vec6<T>;
  using Mat6T = Mat6<T>;
  using State = Eigen::Matrix<T, kDim, 1>;
  using Cov = Eigen::Matrix<T, kDim, kDim>;

  /// Starts at mean 0 and covariance `P0` [rad², m², -, m²] about `p_ref_W` at `t_ns`; the
  /// bias's correlation time stays.
  void reset(const Vec3<T>& p_ref_W, const Cov& P0, std::int64_t t_ns) {
    c_.setZero();
    P_ = P0;
    p_ref_ = p_ref_W;
    t_ref_ns_ = t_ns;
  }

  /// The bias's correlation time τ [s]: > 0 a first-order Gauss-Markov process, otherwise
  /// (the default) a random walk.
  void setBiasCorrelationTime(T tau_s) { bias_tau_s_ = std::isfinite(double(tau_s)) && tau_s > T(0) ? tau_s : T(0); }
  T biasCorrelationTime() const { return bias_tau_s_; }

  /// The state x = [ω; ρ; s; b] [rad, m, -, m] and its covariance.
  const State& mean() const { return c_; }
  /// The receiver's bias b in A [m] and its covariance [m²].
  Vec3<T> bias() const { return c_.template tail<3>(); }
  Mat3<T> biasCovariance() const { return P_.template bottomRightCorner<3, 3>(); }
  const Cov& covariance() const { return P_; }
  const Vec3<T>& reference() const { return p_ref_; }
  std::int64_t referenceTime() const { return t_ref_ns_; }

  /// d r / d x of a fix predicted at `p_W` (r = z - R_A_W (p - p_W_A) - b).
  static Mat<T, 3, kDim> jacobian(const Vec3<T>& p_W, const Vec3<T>& p_ref_W, const SO3<T>& R_A_W) {
    Mat<T, 3, kDim> J;
    J.template leftCols<3>() = R_A_W.matrix() * SO3<T>::hat(p_W - p_ref_W);
    J.template middleCols<3>(3) = -R_A_W.matrix();
    J.col(6) = -(R_A_W * Vec3<T>(p_W - p_ref_W));
    J.template rightCols<3>() = -Mat3<T>::Identity();
    return J;
  }

  /// The correction that maps pose `before` to `after` about before's position:
  /// [Log(R_after R_beforeᵀ); t_after - t_before].
  static Vec6T between(const SE3<T>& before, const SE3<T>& after) {
    Vec6T d;
    d << (after.so3() * before.so3().inverse()).log(), after.translation() - before.translation();
    return d;
  }

  /// Folds in fixes (each once). Terms with a zero weight, non-finite values or a singular
  /// information are skipped, as is an update that would not be finite. Returns the number
  /// folded in. With `nis` (terms.size() entries) each term's normalised innovation squared
  /// νᵀ S⁻¹ ν (ν = r + J x before its update, S as above) is written there, NaN for a term
  /// not folded in.
  int absorb(std::span<const CorrectionTerm<T>> terms, const SO3<T>& R_A_W, T* nis = nullptr) {
    int n = 0;
    for (std::size_t i = 0; i < terms.size(); ++i) {
      const CorrectionTerm<T>& t = terms[i];
      if (nis) nis[i] = std::numeric_limits<T>::quiet_NaN();
      if (!(t.weight > T(0)) || !t.p_W.allFinite() || !t.r_A.allFinite() || !t.info_A.allFinite()) continue;
      const Eigen::LDLT<Mat3<T>> info(t.info_A);
      if (info.info() != Eigen::Success || !(info.vectorD().array() > T(0)).all()) continue;
      const Mat3<T> R_n = info.solve(Mat3<T>::Identity()) / t.weight;  // Σ_z / w
      const Mat<T, 3, kDim> H = -jacobian(t.p_W, p_ref_, R_A_W);
      const Mat3<T> S = H * P_ * H.transpose() + R_n;
      const Eigen::LDLT<Mat3<T>> S_ldlt(S);
      if (S_ldlt.info() != Eigen::Success || !(S_ldlt.vectorD().array() > T(0)).all()) continue;
      const Mat<T, kDim, 3> K = S_ldlt.solve(H * P_).transpose();  // P Hᵀ S⁻¹ (P, S symmetric)
      const Vec3<T> innovation = t.r_A - H * c_;                     // r + J c
      const State c = c_ + K * innovation;
      const Cov IKH = Cov::Identity() - K * H;
      Cov P = IKH * P_ * IKH.transpose() + K * R_n * K.transpose();
      P = T(0.5) * (P + P.transpose());
      if (!c.allFinite() || !P.allFinite()) continue;
      c_ = c;
      P_ = P;
      if (nis) nis[i] = innovation.dot(S_ldlt.solve(innovation));
      ++n;
    }
    return n;
  }

  /// The map's past was moved rigidly by `delta` = [ω; ρ] (about the reference point): that
  /// much of the correction is done (c ← c - Δ).
  void applied(const Vec6T& delta) {
    if (delta.allFinite()) c_.template head<6>() -= delta;
  }

  /// The map was moved to the fixes by other means (a BA that used them again): the
  /// correction's mean is stale and goes; the bias (the receiver's) and the covariance stay.
  void clearMean() { c_.template head<7>().setZero(); }

  /// Moves the reference point to `p_new_W` (same correction, other coordinates:
  /// ρ' = ρ + ω × d + s d, d = p_new - p_ref) and the reference time to `t_ns`, adding the drift
  /// since with `q_per_sqrt_s` [rad/√s ×3, m/√s ×3, 1/√s, m/√s ×3]: diag(q²)·dt for the
  /// correction, and for the bias the same or its Gauss-Markov step (file comment). Time never
  /// goes back. Returns false (and leaves the filter) when the result is not finite.
  bool moveReference(const Vec3<T>& p_new_W, std::int64_t t_ns, const State& q_per_sqrt_s) {
    const Vec3<T> d = p_new_W - p_ref_;
    Cov A = Cov::Identity();
    A.template block<3, 3>(3, 0) = -SO3<T>::hat(d);
    A.template block<3, 1>(3, 6) = d;
    State q2 = q_per_sqrt_s.cwiseProduct(q_per_sqrt_s);
    if (t_ns > t_ref_ns_) {
      const T dt = static_cast<T>(static_cast<double>(t_ns - t_ref_ns_) * 1e-9);
      q2 *= dt;
      if (bias_tau_s_ > T(0)) {
        const T phi = std::exp(-dt / bias_tau_s_);
        A.template bottomRightCorner<3, 3>() *= phi;
        q2.template tail<3>() = q_per_sqrt_s.template tail<3>().cwiseProduct(q_per_sqrt_s.template tail<3>()) *
                                (T(0.5) * bias_tau_s_ * (T(1) - phi * phi));
      }
    } else {
      q2.setZero();
    }
    Cov P = A * P_ * A.transpose();
    const State c = A * c_;
    P += Cov(q2.asDiagonal());
    P = T(0.5) * (P + P.transpose());
    if (!P.allFinite() || !c.allFinite() || !p_new_W.allFinite()) return false;
    P_ = P;
    c_ = c;
    p_ref_ = p_new_W;
    if (t_ns > t_ref_ns_) t_ref_ns_ = t_ns;
    return true;
  }

  /// The correction at the reference point (ω, ρ; the scale moves only points away from it) as
  /// a prior on a pose there (precondition: its position is the reference point), in its right-perturbation
  /// coordinates (R Exp(δφ), t + R δt): δφ = Rᵀ ω, δt = Rᵀ ρ. `mean` is the δ the pose should
  /// move by, `cov` its covariance, given the bias at its mean (for a BA that takes the fixes'
  /// bias as known, `bias()`): P_ρρ - P_ρb P_bb⁺ P_bρ, the Schur complement (P_bb⁺ the
  /// pseudo-inverse: a held bias conditions nothing).
  void inBody(const SO3<T>& R_W_B, Vec6T& mean, Mat6T& cov) const {
    Mat6T B = Mat6T::Zero();
    B.template topLeftCorner<3, 3>() = R_W_B.inverse().matrix();
    B.template bottomRightCorner<3, 3>() = B.template topLeftCorner<3, 3>();
    mean = B * c_.template head<6>();
    Mat6T P_cc = P_.template topLeftCorner<6, 6>();
    const Mat3<T> P_bb = P_.template bottomRightCorner<3, 3>();
    if (P_bb.norm() > T(0)) {
      const Eigen::SelfAdjointEigenSolver<Mat3<T>> es(P_bb);
      const Vec3<T> ev = es.eigenvalues();
      const T eps = ev.maxCoeff() * T(std::is_same_v<T, float> ? 1e-5 : 1e-12);
      Vec3<T> inv;
      for (int i = 0; i < 3; ++i) inv[i] = ev[i] > eps ? T(1) / ev[i] : T(0);
      const Mat3<T> P_bb_pinv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
      const Mat<T, 6, 3> P_cb = P_.template block<6, 3>(0, kBias);
      P_cc -= P_cb * P_bb_pinv * P_cb.transpose();
    }
    const Mat6T S = B * P_cc * B.transpose();
    cov = T(0.5) * (S + S.transpose());
  }

 private:
  State c_ = State::Zero();
  Cov P_ = Cov::Identity();
  Vec3<T> p_ref_ = Vec3<T>::Zero();
  std::int64_t t_ref_ns_ = 0;
  T bias_tau_s_ = T(0);
};

}  // namespace furrow::gnss
