#pragma once
/// @file
/// On-manifold IMU preintegration (Forster, Carlone, Dellaert, Scaramuzza, "On-Manifold
/// Preintegration for Real-Time Visual-Inertial Odometry", T-RO 2017; equation numbers below
/// refer to that paper), with mid-point integration, the noise covariance, the bias Jacobians,
/// the first-order bias update, merging and re-integration.
///
/// **Preintegrated deltas** between times t_i and t_j, in the body frame at t_i, for a bias
/// linearisation point b̄ = (b̄_g, b̄_a) (eq. 33):
///
///   ΔR_ij = R_iᵀ R_j,
///   Δv_ij = R_iᵀ (v_j - v_i - g Δt_ij),
///   Δp_ij = R_iᵀ (p_j - p_i - v_i Δt_ij - ½ g Δt_ij²).
///
/// **Mid-point scheme.** Each interval [t_k, t_k+1] (length δt) carries the measurements at both
/// of its ends (interpolated linearly where t_i or t_j falls between two samples, as ORB-SLAM3
/// does). With ω̄ = ½(ω̃_k + ω̃_k+1) - b̄_g and ā = ½(ã_k + ã_k+1) - b̄_a:
///
///   ΔR_k+½ = ΔR_k Exp(½ ω̄ δt),          ΔR_k+1 = ΔR_k Exp(ω̄ δt),
///   α_k    = ΔR_k+½ ā                    (specific force at mid-interval, frame i),
///   Δv_k+1 = Δv_k + α_k δt,              Δp_k+1 = Δp_k + Δv_k δt + ½ α_k δt².
///
/// For smooth motion each step's error is O(δt³), so the deltas are accurate to O(δt²) over a
/// fixed window (Forster's Euler scheme uses ΔR_k instead of ΔR_k+½ for α and is O(δt) in Δv, Δp).
///
/// **Covariance** of the error [δφ, δv, δp] (order of the inertial residual; ΔR̃ = ΔR Exp(δφ),
/// Δṽ = Δv + δv, Δp̃ = Δp + δp) propagates as Σ_k+1 = A Σ_k Aᵀ + B_g Q_g B_gᵀ + B_a Q_a B_aᵀ
/// (Forster 2017, Appendix A, adapted to the mid-point scheme), with Q = σ_c²/δt · I (discrete
/// white noise, see imu_sample.hpp) and, writing E_h = Exp(½ ω̄ δt), E = Exp(ω̄ δt), M = -ΔR_k+½ [ā]× E_hᵀ,
///
///   A = [ Eᵀ       0     0 ]     B_g = [ -J_r(ω̄ δt) δt               ]     B_a = [ 0             ]
///       [ M δt     I     0 ]           [ ΔR_k+½ [ā]× J_r(½ω̄ δt) δt²/2 ]           [ -ΔR_k+½ δt    ]
///       [ M δt²/2  I δt  I ]           [ ΔR_k+½ [ā]× J_r(½ω̄ δt) δt³/4 ]           [ -ΔR_k+½ δt²/2 ]
///
/// **Bias Jacobians** are the exact derivatives of the discrete scheme w.r.t. b̄ (the same
/// recursions with B_g, B_a as the per-step inputs; Forster 2017, Appendix B, adapted), and give
/// the first-order update (eq. 44)
///
///   ΔR(b) ≈ ΔR(b̄) Exp(∂ΔR/∂b_g δb_g),
///   Δv(b) ≈ Δv(b̄) + ∂Δv/∂b_g δb_g + ∂Δv/∂b_a δb_a,
///   Δp(b) ≈ Δp(b̄) + ∂Δp/∂b_g δb_g + ∂Δp/∂b_a δb_a,    δb = b - b̄.
///
/// **Bias random walk** over the window: Cov(b_j - b_i) = diag(σ_bg² Δt I₃, σ_ba² Δt I₃).

#include <algorithm>
#include <span>
#include <string>
#include <vector>

#include "furrow/imu/imu_sample.hpp"
#include "furrow/state/nav_state.hpp"

namespace furrow::imu {

/// Preintegrated deltas corrected to a given bias (eq. 44).
template <typename T>
struct PreintegratedDeltas {
  SO3<T> dR;                        ///< ΔR_ij
  Vec3<T> dv = Vec3<T>::Zero();     ///< Δv_ij [m/s]
  Vec3<T> dp = Vec3<T>::Zero();     ///< Δp_ij [m]
};

template <typename T>
class ImuPreintegration {
 public:
  using Scalar = T;
  /// Offsets in the 9-D error [δφ, δv, δp] (covariance rows/columns, inertial residual).
  static constexpr int kRot = 0, kVel = 3, kPos = 6;

  /// One integration interval: the measurements at its start and end and its length.
  struct Interval {
    Vec3<T> gyro0, accel0;  ///< measurements at the start [rad/s], [m/s²]
    Vec3<T> gyro1, accel1;  ///< measurements at the end [rad/s], [m/s²]
    TimeNs dt_ns;           ///< length [ns], > 0
  };

  /// An empty (zero-length) preintegration starting at `t_start_ns`: identity deltas, zero
  /// covariance and Jacobians. `b_g` [rad/s], `b_a` [m/s²] are the bias linearisation point.
  /// Throws InvalidInput on non-finite biases or invalid noise.
  ImuPreintegration(const ImuNoise<T>& noise, const Vec3<T>& b_g, const Vec3<T>& b_a,
                    TimeNs t_start_ns = 0)
      : noise_(noise), t_start_ns_(t_start_ns) {
    noise_.validate();
    setBias(b_g, b_a);
    reset();
  }

  /// Preintegrates `samples` over [t_start_ns, t_end_ns] (see integrate()).
  static ImuPreintegration fromSamples(std::span<const ImuSample<T>> samples, TimeNs t_start_ns,
                                       TimeNs t_end_ns, const ImuNoise<T>& noise,
                                       const Vec3<T>& b_g, const Vec3<T>& b_a) {
    ImuPreintegration pre(noise, b_g, b_a, t_start_ns);
    pre.integrate(samples, t_end_ns);
    return pre;
  }

  /// Extends the preintegration from tEndNs() to `t_end_ns` with mid-point steps between the
  /// samples, interpolating the measurements linearly at both ends of the window.
  ///
  /// `samples` must have strictly increasing, finite stamps and finite values, and must bracket
  /// the window: samples.front().t_ns ≤ tEndNs() and samples.back().t_ns ≥ t_end_ns.
  /// `t_end_ns == tEndNs()` is a zero-length extension (nothing changes).
  /// Throws TimeOrderError (stamps not strictly increasing, t_end_ns < tEndNs()) or
  /// InvalidInput (NaN/Inf, samples not covering the window).
  void integrate(std::span<const ImuSample<T>> samples, TimeNs t_end_ns) {
    validateSamples(samples);
    const TimeNs t0 = tEndNs();
    if (t_end_ns < t0) {
      throw TimeOrderError("ImuPreintegration::integrate: end time " + std::to_string(t_end_ns) +
                           " ns is before the current end " + std::to_string(t0) + " ns");
    }
    if (t_end_ns == t0) return;
    if (samples.empty() || samples.front().t_ns > t0 || samples.back().t_ns < t_end_ns) {
      throw InvalidInput(
          "ImuPreintegration::integrate: IMU samples do not cover [" + std::to_string(t0) + ", " +
          std::to_string(t_end_ns) + "] ns" +
          (samples.empty() ? std::string(" (no samples)")
                           : " (samples span [" + std::to_string(samples.front().t_ns) + ", " +
                                 std::to_string(samples.back().t_ns) + "] ns)"));
    }
    // First sample strictly after t0; samples[k-1].t_ns <= t0 < samples[k].t_ns.
    std::size_t k = static_cast<std::size_t>(
        std::upper_bound(samples.begin(), samples.end(), t0,
                         [](TimeNs t, const ImuSample<T>& s) { return t < s.t_ns; }) -
        samples.begin());
    intervals_.reserve(intervals_.size() + (samples.size() - k) + 1);
    ImuSample<T> cur = interpolate(samples[k - 1], samples[k], t0);
    while (k < samples.size() && samples[k].t_ns < t_end_ns) {
      step(cur.gyro, cur.accel, samples[k].gyro, samples[k].accel, samples[k].t_ns - cur.t_ns, true);
      cur = samples[k];
      ++k;
    }
    // Here samples[k].t_ns >= t_end_ns > cur.t_ns.
    const ImuSample<T> last = interpolate(samples[k - 1], samples[k], t_end_ns);
    step(cur.gyro, cur.accel, last.gyro, last.accel, t_end_ns - cur.t_ns, true);
  }

  /// Integrates one interval of length `dt_ns` with the measurements at its start (gyro0,
  /// accel0) and end (gyro1, accel1). `dt_ns == 0` does nothing. Throws TimeOrderError for
  /// dt_ns < 0, InvalidInput for non-finite measurements.
  void integrateInterval(const Vec3<T>& gyro0, const Vec3<T>& accel0, const Vec3<T>& gyro1,
                         const Vec3<T>& accel1, TimeNs dt_ns) {
    if (dt_ns < 0) {
      throw TimeOrderError("ImuPreintegration::integrateInterval: negative interval " +
                           std::to_string(dt_ns) + " ns");
    }
    if (!(gyro0.allFinite() && accel0.allFinite() && gyro1.allFinite() && accel1.allFinite())) {
      throw InvalidInput("ImuPreintegration::integrateInterval: non-finite measurement");
    }
    if (dt_ns == 0) return;
    step(gyro0, accel0, gyro1, accel1, dt_ns, true);
  }

  /// Merges the following preintegration `next` (which must start at tEndNs() and use the same
  /// noise) into this one, so that this covers [tStartNs(), next.tEndNs()]. If `next` was
  /// linearised at another bias it is first re-integrated at this one's. The result equals
  /// integrating the concatenated intervals (deltas, covariance and bias Jacobians):
  ///
  ///   ΔR_ij = ΔR_ik ΔR_kj,  Δv_ij = Δv_ik + ΔR_ik Δv_kj,  Δp_ij = Δp_ik + Δv_ik Δt_kj + ΔR_ik Δp_kj,
  ///   Σ_ij = F Σ_ik Fᵀ + G Σ_kj Gᵀ,  F = ∂(ij)/∂(ik), G = diag(I, ΔR_ik, ΔR_ik).
  ///
  /// Throws TimeOrderError if the windows are not contiguous, InvalidInput if the noise differs.
  void append(const ImuPreintegration& next) {
    if (next.t_start_ns_ != tEndNs()) {
      throw TimeOrderError("ImuPreintegration::append: next starts at " +
                           std::to_string(next.t_start_ns_) + " ns, this ends at " +
                           std::to_string(tEndNs()) + " ns");
    }
    if (!(next.noise_ == noise_)) {
      throw InvalidInput("ImuPreintegration::append: the two preintegrations use different noise");
    }
    if (next.b_g_ != b_g_ || next.b_a_ != b_a_) {
      ImuPreintegration rebiased = next;
      rebiased.reintegrate(b_g_, b_a_);
      appendSameBias(rebiased);
    } else {
      appendSameBias(next);
    }
  }

  /// `a` followed by `b` as one preintegration (see append()).
  static ImuPreintegration merge(const ImuPreintegration& a, const ImuPreintegration& b) {
    ImuPreintegration out = a;
    out.append(b);
    return out;
  }

  /// Re-integrates all stored intervals at a new bias linearisation point (b_g [rad/s],
  /// b_a [m/s²]); used when the bias estimate moved too far for the first-order update.
  void reintegrate(const Vec3<T>& b_g, const Vec3<T>& b_a) {
    setBias(b_g, b_a);
    std::vector<Interval> intervals = std::move(intervals_);
    reset();
    intervals_ = std::move(intervals);
    for (const Interval& iv : intervals_) step(iv.gyro0, iv.accel0, iv.gyro1, iv.accel1, iv.dt_ns, false);
  }

  /// Deltas corrected to the bias (b_g, b_a) to first order (eq. 44).
  PreintegratedDeltas<T> corrected(const Vec3<T>& b_g, const Vec3<T>& b_a) const {
    const Vec3<T> dbg = b_g - b_g_, dba = b_a - b_a_;
    PreintegratedDeltas<T> d;
    d.dR = dR_ * SO3<T>::exp(J_R_g_ * dbg);
    d.dv = dv_ + J_v_g_ * dbg + J_v_a_ * dba;
    d.dp = dp_ + J_p_g_ * dbg + J_p_a_ * dba;
    return d;
  }

  /// Predicts the state at tEndNs() from `state_i` (taken at tStartNs()) with the deltas
  /// corrected to state_i's biases (eq. 44 into eq. 33):
  ///
  ///   R_j = R_i ΔR,  v_j = v_i + g Δt + R_i Δv,  p_j = p_i + v_i Δt + ½ g Δt² + R_i Δp;
  ///
  /// the biases are carried over and t_ns = state_i.t_ns + durationNs(). `gravity` [m/s²] in
  /// the world frame. Throws InvalidInput on a non-finite state or gravity.
  NavState<T> predict(const NavState<T>& state_i, const Vec3<T>& gravity = defaultGravity<T>()) const {
    if (!state_i.allFinite() || !gravity.allFinite()) {
      throw InvalidInput("ImuPreintegration::predict: non-finite state or gravity");
    }
    const PreintegratedDeltas<T> d = corrected(state_i.b_g, state_i.b_a);
    const T dt = dtSeconds();
    const SO3<T>& R_i = state_i.T_W_B.so3();
    NavState<T> out = state_i;
    out.t_ns = state_i.t_ns + durationNs();
    out.T_W_B = SE3<T>(R_i * d.dR, state_i.T_W_B.translation() + state_i.v_W * dt +
                                       T(0.5) * dt * dt * gravity + R_i * d.dp);
    out.v_W = state_i.v_W + gravity * dt + R_i * d.dv;
    return out;
  }

  // ---- accessors ---------------------------------------------------------------------------
  TimeNs tStartNs() const { return t_start_ns_; }
  TimeNs tEndNs() const { return t_start_ns_ + duration_ns_; }
  TimeNs durationNs() const { return duration_ns_; }
  /// Δt_ij [s].
  T dtSeconds() const { return nsToSeconds<T>(duration_ns_); }

  const SO3<T>& deltaR() const { return dR_; }    ///< ΔR_ij at the linearisation bias
  const Vec3<T>& deltaV() const { return dv_; }   ///< Δv_ij [m/s] at the linearisation bias
  const Vec3<T>& deltaP() const { return dp_; }   ///< Δp_ij [m] at the linearisation bias

  /// Covariance of [δφ, δv, δp] (rad², (m/s)², m²; order kRot, kVel, kPos).
  const Mat9<T>& covariance() const { return cov_; }
  /// Covariance of [b_g,j - b_g,i, b_a,j - b_a,i] over the window: diag(σ_bg² Δt I, σ_ba² Δt I).
  Mat6<T> biasWalkCovariance() const { return biasWalkCovariance(noise_, dtSeconds()); }
  /// diag(σ_bg² Δt I₃, σ_ba² Δt I₃) for densities `noise` over `dt_s` seconds.
  static Mat6<T> biasWalkCovariance(const ImuNoise<T>& noise, T dt_s) {
    Mat6<T> C = Mat6<T>::Zero();
    C.diagonal().template head<3>().setConstant(noise.gyro_random_walk * noise.gyro_random_walk * dt_s);
    C.diagonal().template tail<3>().setConstant(noise.accel_random_walk * noise.accel_random_walk * dt_s);
    return C;
  }

  const Mat3<T>& d_R_d_bg() const { return J_R_g_; }  ///< ∂ΔR/∂b_g (right-perturbation) [s]
  const Mat3<T>& d_v_d_bg() const { return J_v_g_; }  ///< ∂Δv/∂b_g [m/rad]
  const Mat3<T>& d_v_d_ba() const { return J_v_a_; }  ///< ∂Δv/∂b_a [s]
  const Mat3<T>& d_p_d_bg() const { return J_p_g_; }  ///< ∂Δp/∂b_g [m·s/rad]
  const Mat3<T>& d_p_d_ba() const { return J_p_a_; }  ///< ∂Δp/∂b_a [s²]

  const Vec3<T>& biasGyro() const { return b_g_; }    ///< linearisation point b̄_g [rad/s]
  const Vec3<T>& biasAccel() const { return b_a_; }   ///< linearisation point b̄_a [m/s²]
  const ImuNoise<T>& noise() const { return noise_; }
  const std::vector<Interval>& intervals() const { return intervals_; }

 private:
  void setBias(const Vec3<T>& b_g, const Vec3<T>& b_a) {
    if (!b_g.allFinite() || !b_a.allFinite()) {
      throw InvalidInput("ImuPreintegration: non-finite bias linearisation point");
    }
    b_g_ = b_g;
    b_a_ = b_a;
  }

  void reset() {
    duration_ns_ = 0;
    dR_ = SO3<T>();
    dv_.setZero();
    dp_.setZero();
    cov_.setZero();
    J_R_g_.setZero();
    J_v_g_.setZero();
    J_v_a_.setZero();
    J_p_g_.setZero();
    J_p_a_.setZero();
    intervals_.clear();
  }

  static void validateSamples(std::span<const ImuSample<T>> samples) {
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (!samples[i].allFinite()) {
        throw InvalidInput("ImuPreintegration: non-finite IMU sample #" + std::to_string(i) +
                           " at t = " + std::to_string(samples[i].t_ns) + " ns");
      }
      if (i > 0 && samples[i].t_ns <= samples[i - 1].t_ns) {
        throw TimeOrderError("ImuPreintegration: IMU stamps not strictly increasing: sample #" +
                             std::to_string(i) + " at " + std::to_string(samples[i].t_ns) +
                             " ns after " + std::to_string(samples[i - 1].t_ns) + " ns" +
                             (samples[i].t_ns == samples[i - 1].t_ns ? " (duplicate)" : ""));
      }
    }
  }

  // Linear interpolation of two samples at t (a.t_ns <= t <= b.t_ns, a.t_ns < b.t_ns).
  static ImuSample<T> interpolate(const ImuSample<T>& a, const ImuSample<T>& b, TimeNs t) {
    if (t == a.t_ns) return a;
    if (t == b.t_ns) return b;
    const T s = T(double(t - a.t_ns) / double(b.t_ns - a.t_ns));
    return ImuSample<T>{t, a.gyro + s * (b.gyro - a.gyro), a.accel + s * (b.accel - a.accel)};
  }

  // One mid-point step (see the file comment); `store` keeps the interval for re-integration.
  void step(const Vec3<T>& g0, const Vec3<T>& a0, const Vec3<T>& g1, const Vec3<T>& a1, TimeNs dt_ns,
            bool store) {
    if (store) intervals_.push_back(Interval{g0, a0, g1, a1, dt_ns});
    const T dt = nsToSeconds<T>(dt_ns);
    const T dt2 = dt * dt;
    const Vec3<T> w = T(0.5) * (g0 + g1) - b_g_;
    const Vec3<T> acc_b = T(0.5) * (a0 + a1) - b_a_;
    const Vec3<T> half = (T(0.5) * dt) * w;
    const SO3<T> E_half = SO3<T>::exp(half);
    const Mat3<T> Eh = E_half.matrix();
    const Mat3<T> EhT = Eh.transpose();
    const Mat3<T> ET = EhT * EhT;  // Exp(ω̄ δt)ᵀ = (Exp(½ω̄ δt)²)ᵀ
    const SO3<T> R_mid = dR_ * E_half;
    const Mat3<T> Rm = R_mid.matrix();
    const Mat3<T> RmA = Rm * SO3<T>::hat(acc_b);  // ΔR_k+½ [ā]×
    const Vec3<T> alpha = Rm * acc_b;
    const Mat3<T> Jr_full = SO3<T>::rightJacobian(T(2) * half);
    const Mat3<T> Jr_half = SO3<T>::rightJacobian(half);
    const Mat3<T> M = -RmA * EhT;                     // ∂α/∂δφ_k
    const Mat3<T> dalpha_deta_g = RmA * Jr_half * (T(0.5) * dt);  // ∂α/∂η_g (= ∂α/∂b̄_g at fixed ΔR_k)

    // Covariance: Σ ← A Σ Aᵀ + B_g Q_g B_gᵀ + B_a Q_a B_aᵀ, using the block structure of A
    // (identity except the first block column and the δt in the δp row) and of B_g.
    const T h = T(0.5) * dt;
    const Mat3<T> Mdt = M * dt;
    Mat9<T> X;  // A Σ
    const Mat<T, 3, 9> MS = Mdt * cov_.template middleRows<3>(kRot);
    X.template middleRows<3>(kRot) = ET * cov_.template middleRows<3>(kRot);
    X.template middleRows<3>(kVel) = MS + cov_.template middleRows<3>(kVel);
    X.template middleRows<3>(kPos) = h * MS + dt * cov_.template middleRows<3>(kVel) + cov_.template middleRows<3>(kPos);
    Mat9<T> cov;  // A Σ Aᵀ
    const Mat<T, 9, 3> Z = X.template middleCols<3>(kRot) * Mdt.transpose();
    cov.template middleCols<3>(kRot) = X.template middleCols<3>(kRot) * ET.transpose();
    cov.template middleCols<3>(kVel) = Z + X.template middleCols<3>(kVel);
    cov.template middleCols<3>(kPos) = h * Z + dt * X.template middleCols<3>(kVel) + X.template middleCols<3>(kPos);
    const T qg = noise_.gyro_noise_density * noise_.gyro_noise_density / dt;
    const T qa = noise_.accel_noise_density * noise_.accel_noise_density / dt;
    // B_g Q_g B_gᵀ with B_g = [-K; D; D δt/2], K = J_r(ω̄ δt) δt, D = ∂α/∂η_g δt.
    const Mat3<T> K = Jr_full * dt;
    const Mat3<T> D = dalpha_deta_g * dt;
    const Mat3<T> KD = -qg * (K * D.transpose());
    const Mat3<T> DD = qg * (D * D.transpose());
    cov.template block<3, 3>(kRot, kRot) += qg * (K * K.transpose());
    cov.template block<3, 3>(kRot, kVel) += KD;
    cov.template block<3, 3>(kVel, kRot) += KD.transpose();
    cov.template block<3, 3>(kRot, kPos) += h * KD;
    cov.template block<3, 3>(kPos, kRot) += h * KD.transpose();
    cov.template block<3, 3>(kVel, kVel) += DD;
    cov.template block<3, 3>(kVel, kPos) += h * DD;
    cov.template block<3, 3>(kPos, kVel) += h * DD;
    cov.template block<3, 3>(kPos, kPos) += (h * h) * DD;
    // B_a Q_a B_aᵀ with B_a = [0; -ΔR_k+½ δt; -ΔR_k+½ δt²/2] is qa·δt²·[0 0 0; 0 I ½δt I; 0 ½δt I ¼δt² I].
    const T ca = qa * dt2;
    cov.template block<3, 3>(kVel, kVel).diagonal().array() += ca;
    cov.template block<3, 3>(kVel, kPos).diagonal().array() += ca * T(0.5) * dt;
    cov.template block<3, 3>(kPos, kVel).diagonal().array() += ca * T(0.5) * dt;
    cov.template block<3, 3>(kPos, kPos).diagonal().array() += ca * T(0.25) * dt2;
    cov_ = T(0.5) * (cov + cov.transpose());

    // Bias Jacobians (old values on the right-hand sides).
    const Mat3<T> dalpha_dbg = M * J_R_g_ + dalpha_deta_g;
    J_p_g_ += J_v_g_ * dt + dalpha_dbg * (T(0.5) * dt2);
    J_p_a_ += J_v_a_ * dt - Rm * (T(0.5) * dt2);
    J_v_g_ += dalpha_dbg * dt;
    J_v_a_ -= Rm * dt;
    J_R_g_ = ET * J_R_g_ - Jr_full * dt;

    // Deltas.
    dp_ += dv_ * dt + alpha * (T(0.5) * dt2);
    dv_ += alpha * dt;
    dR_ = R_mid * E_half;
    duration_ns_ += dt_ns;
  }

  void appendSameBias(const ImuPreintegration& b) {
    const Mat3<T> Ra = dR_.matrix();
    const Mat3<T> RbT = b.dR_.matrix().transpose();
    const T dtb = b.dtSeconds();
    const Mat3<T> Ra_hat_vb = Ra * SO3<T>::hat(b.dv_);
    const Mat3<T> Ra_hat_pb = Ra * SO3<T>::hat(b.dp_);

    Mat9<T> F = Mat9<T>::Identity();
    F.template block<3, 3>(kRot, kRot) = RbT;
    F.template block<3, 3>(kVel, kRot) = -Ra_hat_vb;
    F.template block<3, 3>(kPos, kRot) = -Ra_hat_pb;
    F.template block<3, 3>(kPos, kVel) = Mat3<T>::Identity() * dtb;
    Mat9<T> G = Mat9<T>::Identity();
    G.template block<3, 3>(kVel, kVel) = Ra;
    G.template block<3, 3>(kPos, kPos) = Ra;
    const Mat9<T> cov = F * cov_ * F.transpose() + G * b.cov_ * G.transpose();
    cov_ = T(0.5) * (cov + cov.transpose());

    J_p_g_ = J_p_g_ + J_v_g_ * dtb - Ra_hat_pb * J_R_g_ + Ra * b.J_p_g_;
    J_p_a_ = J_p_a_ + J_v_a_ * dtb + Ra * b.J_p_a_;
    J_v_g_ = J_v_g_ - Ra_hat_vb * J_R_g_ + Ra * b.J_v_g_;
    J_v_a_ = J_v_a_ + Ra * b.J_v_a_;
    J_R_g_ = RbT * J_R_g_ + b.J_R_g_;

    dp_ = dp_ + dv_ * dtb + Ra * b.dp_;
    dv_ = dv_ + Ra * b.dv_;
    dR_ = dR_ * b.dR_;
    duration_ns_ += b.duration_ns_;
    intervals_.insert(intervals_.end(), b.intervals_.begin(), b.intervals_.end());
  }

  ImuNoise<T> noise_;
  Vec3<T> b_g_ = Vec3<T>::Zero(), b_a_ = Vec3<T>::Zero();
  TimeNs t_start_ns_ = 0;
  TimeNs duration_ns_ = 0;
  SO3<T> dR_;
  Vec3<T> dv_ = Vec3<T>::Zero(), dp_ = Vec3<T>::Zero();
  Mat9<T> cov_ = Mat9<T>::Zero();
  Mat3<T> J_R_g_ = Mat3<T>::Zero(), J_v_g_ = Mat3<T>::Zero(), J_v_a_ = Mat3<T>::Zero();
  Mat3<T> J_p_g_ = Mat3<T>::Zero(), J_p_a_ = Mat3<T>::Zero();
  std::vector<Interval> intervals_;
};

using ImuPreintegrationd = ImuPreintegration<double>;
using ImuPreintegrationf = ImuPreintegration<float>;

}  // namespace furrow::imu
