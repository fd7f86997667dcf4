#pragma once
/// @file
/// A GNSS-inertial error-state Kalman filter on the navigation state (`NavState`, its 15-dof
/// tangent and right perturbation ⊕): IMU mechanisation with the same mid-point scheme as the
/// preintegration, and GNSS antenna position updates. It is the live runtime's dead reckoning
/// between SLAM frames (the high-rate pose) and its GNSS-inertial fallback when the camera fails;
/// the SLAM itself does not use it.
///
/// **Propagation** of one interval [t_k, t_k+1] (length δt, measurements at both ends), with
/// ω̄ = ½(ω̃_k + ω̃_k+1) − b_g, ā = ½(ã_k + ã_k+1) − b_a, E = Exp(ω̄ δt), E_h = Exp(½ ω̄ δt),
/// R_h = R E_h and the world acceleration a = R_h ā + g:
///
///   R' = R E,   v' = v + a δt,   p' = p + v δt + ½ a δt²,   b_g' = b_g,   b_a' = b_a.
///
/// Its Jacobian F = ∂(f(x ⊕ δ) ⊖ f(x))/∂δ in the NavState tangent order [δφ, δp (body), δv,
/// δb_g, δb_a] (nav_state.hpp), with J_h = J_r(½ ω̄ δt), A_φ = −R_h [ā]× E_hᵀ,
/// A_g = ½ δt R_h [ā]× J_h, A_a = −R_h:
///
///   δφ'  = Eᵀ δφ − J_r(ω̄ δt) δt δb_g
///   δp'  = R'ᵀ (R δp + δt δv + ½ δt² (A_φ δφ + A_g δb_g + A_a δb_a))
///   δv'  = δv + δt (A_φ δφ + A_g δb_g + A_a δb_a)
///   δb'  = δb.
///
/// The measurement noise enters as −δb (it adds to ω̃ and ã), so with the discrete densities of
/// imu_sample.hpp (white noise σ_c²/δt, bias walk σ_c² δt):
///
///   P' = F P Fᵀ + G_g (σ_g²/δt) G_gᵀ + G_a (σ_a²/δt) G_aᵀ + diag(0₉, σ_bg² δt I, σ_ba² δt I),
///
/// G_g, G_a being F's b_g and b_a columns without the bias rows.
///
/// **Position update.** A fix z of the antenna at t_B_A (body frame) in the filter's world frame,
/// with covariance Σ: h(x) = p + R t_B_A, H = ∂h(x ⊕ δ)/∂δ = [−R [t_B_A]×, R, 0, 0, 0],
/// r = z − h(x), S = H P Hᵀ + Σ. A fix whose normalised innovation rᵀ S⁻¹ r exceeds the gate is
/// refused; otherwise δ = K r with K = P Hᵀ S⁻¹, x ← x ⊕ δ and P ← (I − K H) P (I − K H)ᵀ + K Σ Kᵀ
/// (Joseph form: symmetric and positive semi-definite for any K). The covariance is not
/// re-linearised about x ⊕ δ (the factor J_r(δφ) ≈ I + O(|δφ|) is neglected).
///
/// Everything is templated on the scalar (float and double are tested). Nothing allocates.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"
#include "furrow/imu/imu_sample.hpp"
#include "furrow/state/nav_state.hpp"

namespace furrow::imu {

template <typename T>
class InsFilter {
 public:
  using Scalar = T;
  using State = NavState<T>;
  static constexpr int kDim = 15;
  using Cov = Eigen::Matrix<T, kDim, kDim>;
  static constexpr int kRot = State::kRot, kPos = State::kPos, kVel = State::kVel, kBg = State::kBg,
                       kBa = State::kBa;

  struct Options {
    ImuNoise<T> noise;                       ///< continuous-time densities (imu_sample.hpp)
    Vec3<T> gravity = defaultGravity<T>();   ///< gravity in the world frame [m/s²]
    /// Gate on the normalised innovation rᵀ S⁻¹ r of a position fix (χ², 3 dof; 16.27 is the
    /// 99.9 % quantile). ≤ 0: no gate.
    T gate_chi2 = T(16.27);
  };

  /// What a position update did.
  enum class UpdateStatus : std::uint8_t {
    kApplied,   ///< the state and covariance were corrected
    kGated,     ///< refused: the normalised innovation exceeded the gate
    kInvalid,   ///< refused: a non-finite fix, a covariance that is not positive definite, or S singular
  };
  struct UpdateResult {
    UpdateStatus status = UpdateStatus::kInvalid;
    T nis = T(0);  ///< normalised innovation squared rᵀ S⁻¹ r (0 when invalid)
  };

  /// Throws InvalidInput on invalid noise or non-finite gravity.
  explicit InsFilter(const Options& options) : options_(options) {
    options_.noise.validate();
    if (!options_.gravity.allFinite()) throw InvalidInput("InsFilter: non-finite gravity");
    P_.setZero();
  }

  /// Sets the state (its t_ns is the filter's time) and covariance. Returns false, and changes
  /// nothing, when either is not finite or P is not symmetric with a non-negative diagonal.
  bool reset(const State& x, const Cov& P) {
    if (!x.allFinite() || !P.allFinite()) return false;
    if ((P - P.transpose()).cwiseAbs().maxCoeff() > T(1e-6) * std::max(T(1), P.cwiseAbs().maxCoeff())) return false;
    if ((P.diagonal().array() < T(0)).any()) return false;
    x_ = x;
    P_ = T(0.5) * (P + P.transpose());
    initialised_ = true;
    return true;
  }

  /// One propagation step (file comment) of `x` over `dt_s` [s] > 0 with the measurements at
  /// both ends [rad/s], [m/s²]; the biases are carried over and t_ns is left as it is. When
  /// `d_out_d_in` is given, it receives F.
  static State step(const State& x, const Vec3<T>& gyro0, const Vec3<T>& accel0, const Vec3<T>& gyro1,
                    const Vec3<T>& accel1, T dt_s, const Vec3<T>& gravity, Cov* d_out_d_in = nullptr) {
    const Vec3<T> w = T(0.5) * (gyro0 + gyro1) - x.b_g;
    const Vec3<T> acc = T(0.5) * (accel0 + accel1) - x.b_a;
    const SO3<T>& R = x.T_W_B.so3();
    const SO3<T> E = SO3<T>::exp(w * dt_s), Eh = SO3<T>::exp(T(0.5) * dt_s * w);
    const SO3<T> Rh = R * Eh, R1 = R * E;
    const Vec3<T> a = Rh * acc + gravity;
    State out = x;
    const Vec3<T>& p = x.T_W_B.translation();
    out.T_W_B = SE3<T>(R1, p + x.v_W * dt_s + T(0.5) * dt_s * dt_s * a);
    out.v_W = x.v_W + a * dt_s;
    if (d_out_d_in) {
      Cov& F = *d_out_d_in;
      F.setIdentity();
      const Mat3<T> Rm = R.matrix(), Rhm = Rh.matrix(), R1t = R1.matrix().transpose();
      const Mat3<T> Rh_ax = Rhm * SO3<T>::hat(acc);
      const Mat3<T> A_phi = -Rh_ax * Eh.matrix().transpose();
      const Mat3<T> A_g = T(0.5) * dt_s * Rh_ax * SO3<T>::rightJacobian(T(0.5) * dt_s * w);
      const Mat3<T> A_a = -Rhm;
      const T h2 = T(0.5) * dt_s * dt_s;
      F.template block<3, 3>(kRot, kRot) = E.matrix().transpose();
      F.template block<3, 3>(kRot, kBg) = -SO3<T>::rightJacobian(w * dt_s) * dt_s;
      F.template block<3, 3>(kPos, kRot) = R1t * (h2 * A_phi);
      F.template block<3, 3>(kPos, kPos) = R1t * Rm;
      F.template block<3, 3>(kPos, kVel) = R1t * dt_s;
      F.template block<3, 3>(kPos, kBg) = R1t * (h2 * A_g);
      F.template block<3, 3>(kPos, kBa) = R1t * (h2 * A_a);
      F.template block<3, 3>(kVel, kRot) = dt_s * A_phi;
      F.template block<3, 3>(kVel, kBg) = dt_s * A_g;
      F.template block<3, 3>(kVel, kBa) = dt_s * A_a;
    }
    return out;
  }

  /// Propagates the state and covariance over one interval of `dt_ns` [ns] with the
  /// measurements at its two ends; t_ns advances by dt_ns. Returns false, and changes nothing,
  /// before `reset`, for dt_ns ≤ 0 or a non-finite measurement (a sensor glitch is skipped, not
  /// integrated).
  bool propagate(const Vec3<T>& gyro0, const Vec3<T>& accel0, const Vec3<T>& gyro1, const Vec3<T>& accel1,
                 TimeNs dt_ns) {
    if (!initialised_ || dt_ns <= 0 || !gyro0.allFinite() || !accel0.allFinite() || !gyro1.allFinite() ||
        !accel1.allFinite())
      return false;
    const T dt = nsToSeconds<T>(dt_ns);
    Cov F;
    const State next = step(x_, gyro0, accel0, gyro1, accel1, dt, options_.gravity, &F);
    if (!next.allFinite()) return false;
    // P' = F P Fᵀ + noise; the white-noise inputs map through F's bias columns (rows 0-8).
    Cov P = F * P_ * F.transpose();
    const T qg = options_.noise.gyro_noise_density * options_.noise.gyro_noise_density / dt;
    const T qa = options_.noise.accel_noise_density * options_.noise.accel_noise_density / dt;
    const Eigen::Matrix<T, 9, 3> Gg = F.template block<9, 3>(0, kBg), Ga = F.template block<9, 3>(0, kBa);
    P.template topLeftCorner<9, 9>() += qg * Gg * Gg.transpose() + qa * Ga * Ga.transpose();
    const T wg = options_.noise.gyro_random_walk * options_.noise.gyro_random_walk * dt;
    const T wa = options_.noise.accel_random_walk * options_.noise.accel_random_walk * dt;
    P.diagonal().template segment<3>(kBg).array() += wg;
    P.diagonal().template segment<3>(kBa).array() += wa;
    x_ = next;
    x_.t_ns += dt_ns;
    P_ = T(0.5) * (P + P.transpose());
    return true;
  }

  /// The antenna position h(x) = p + R t_B_A in the world frame [m]; `d_out_d_x` receives H
  /// (file comment) when given.
  static Vec3<T> antennaPosition(const State& x, const Vec3<T>& t_B_A,
                                 Eigen::Matrix<T, 3, kDim>* d_out_d_x = nullptr) {
    const SO3<T>& R = x.T_W_B.so3();
    if (d_out_d_x) {
      d_out_d_x->setZero();
      const Mat3<T> Rm = R.matrix();
      d_out_d_x->template block<3, 3>(0, kRot) = -Rm * SO3<T>::hat(t_B_A);
      d_out_d_x->template block<3, 3>(0, kPos) = Rm;
    }
    return x.T_W_B.translation() + R * t_B_A;
  }

  /// Corrects the state with a fix `z_W` [m] of the antenna at `t_B_A` [m] (body frame), both in
  /// the filter's world frame, with covariance `cov_W` [m²], taken at the filter's time (the
  /// caller propagates to the fix's time first). See the file comment.
  UpdateResult updatePosition(const Vec3<T>& z_W, const Mat3<T>& cov_W, const Vec3<T>& t_B_A) {
    UpdateResult res;
    if (!initialised_ || !z_W.allFinite() || !cov_W.allFinite() || !t_B_A.allFinite()) return res;
    const Mat3<T> Sig = T(0.5) * (cov_W + cov_W.transpose());
    if (Eigen::LLT<Mat3<T>>(Sig).info() != Eigen::Success) return res;
    Eigen::Matrix<T, 3, kDim> H;
    const Vec3<T> r = z_W - antennaPosition(x_, t_B_A, &H);
    const Eigen::Matrix<T, kDim, 3> PHt = P_ * H.transpose();
    const Mat3<T> S = H * PHt + Sig;
    const Eigen::LLT<Mat3<T>> llt(S);
    if (llt.info() != Eigen::Success) return res;
    res.nis = r.dot(llt.solve(r));
    if (!std::isfinite(double(res.nis))) {
      res.nis = T(0);
      return res;
    }
    if (options_.gate_chi2 > T(0) && res.nis > options_.gate_chi2) {
      res.status = UpdateStatus::kGated;
      return res;
    }
    const Eigen::Matrix<T, kDim, 3> K = llt.solve(PHt.transpose()).transpose();  // P Hᵀ S⁻¹
    const typename State::Tangent dx = K * r;
    const Cov IKH = Cov::Identity() - K * H;
    const Cov P = IKH * P_ * IKH.transpose() + K * Sig * K.transpose();
    x_ = x_.plus(dx);
    P_ = T(0.5) * (P + P.transpose());
    res.status = UpdateStatus::kApplied;
    return res;
  }

  bool initialised() const { return initialised_; }
  const State& state() const { return x_; }  ///< the current state (its t_ns is the filter's time)
  const Cov& covariance() const { return P_; }  ///< in the NavState tangent order
  const Options& options() const { return options_; }

 private:
  Options options_;
  State x_;
  Cov P_;
  bool initialised_ = false;
};

}  // namespace furrow::imu
