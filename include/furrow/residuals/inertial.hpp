#pragma once
/// @file
/// The 9-D inertial residual between two navigation states i and j linked by an IMU
/// preintegration (Forster et al., T-RO 2017, eq. 45; ORB-SLAM3's EdgeInertial):
///
///   r_ΔR = Log( ΔR̂(b_g,i)ᵀ R_iᵀ R_j )
///   r_Δv = R_iᵀ (v_j - v_i - g Δt) - Δv̂(b_g,i, b_a,i)
///   r_Δp = R_iᵀ (p_j - p_i - v_i Δt - ½ g Δt²) - Δp̂(b_g,i, b_a,i)
///
/// where ΔR̂, Δv̂, Δp̂ are the deltas corrected to the biases of state i (eq. 44). The residual
/// is unwhitened; its covariance is the preintegration covariance (order [δφ, δv, δp]).
///
/// Analytic Jacobians for the ⊕ of the cost-functor contract (solver/cost.hpp): pose
/// (R Exp(δφ), t + R δt), Euclidean x + δ. With E = Exp(r_ΔR), J_r⁻¹ = J_r⁻¹(r_ΔR),
/// u = R_iᵀ(v_j - v_i - g Δt), w = R_iᵀ(p_j - p_i - v_i Δt - ½ g Δt²), δb = b_i - b̄:
///
///   | block    | r_ΔR                                   | r_Δv      | r_Δp        |
///   |----------|----------------------------------------|-----------|-------------|
///   | δφ_i     | -J_r⁻¹ R_jᵀ R_i                        | [u]×      | [w]×        |
///   | δt_i     | 0                                      | 0         | -I          |
///   | δv_i     | 0                                      | -R_iᵀ     | -R_iᵀ Δt    |
///   | δb_g,i   | -J_r⁻¹ Eᵀ J_r(∂ΔR/∂b_g δb_g) ∂ΔR/∂b_g  | -∂Δv/∂b_g | -∂Δp/∂b_g   |
///   | δb_a,i   | 0                                      | -∂Δv/∂b_a | -∂Δp/∂b_a   |
///   | δφ_j     | J_r⁻¹                                  | 0         | 0           |
///   | δt_j     | 0                                      | 0         | R_iᵀ R_j    |
///   | δv_j     | 0                                      | R_iᵀ      | 0           |

#include <array>
#include <string>
#include <type_traits>

#include <Eigen/Cholesky>

#include "furrow/imu/preintegration.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::residuals {

namespace detail {

/// Information Λ = Σ⁻¹ and its square root S (lower triangular, SᵀS = Λ, S = L⁻¹ for Σ = L Lᵀ),
/// computed in double. Throws NotPositiveDefinite unless Σ is finite, symmetric (to 1e-9
/// relative) and positive definite.
template <typename T, int N>
void informationFromCovariance(const Eigen::Matrix<T, N, N>& cov, Eigen::Matrix<T, N, N>& info,
                               Eigen::Matrix<T, N, N>& sqrt_info, const char* who) {
  using MatD = Eigen::Matrix<double, N, N>;
  const MatD C = cov.template cast<double>();
  if (!C.allFinite()) throw NotPositiveDefinite(std::string(who) + ": non-finite covariance");
  const double scale = C.cwiseAbs().maxCoeff();
  if (!(scale > 0.0)) throw NotPositiveDefinite(std::string(who) + ": zero covariance");
  if ((C - C.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
    throw NotPositiveDefinite(std::string(who) + ": covariance is not symmetric");
  }
  const MatD Cs = 0.5 * (C + C.transpose());
  const Eigen::LLT<MatD> llt(Cs);
  if (llt.info() != Eigen::Success) {
    throw NotPositiveDefinite(std::string(who) + ": covariance is not positive definite");
  }
  const MatD L_inv = llt.matrixL().solve(MatD::Identity());
  const MatD Lambda = L_inv.transpose() * L_inv;
  if (!L_inv.allFinite() || !(L_inv.diagonal().minCoeff() > 0.0)) {
    throw NotPositiveDefinite(std::string(who) + ": covariance is numerically singular");
  }
  if constexpr (std::is_same_v<T, float>) {
    // The information must be representable in float.
    if (Lambda.cwiseAbs().maxCoeff() > 1e30) {
      throw NotPositiveDefinite(std::string(who) + ": information overflows float");
    }
  }
  info = Lambda.template cast<T>();
  sqrt_info = L_inv.template cast<T>();
}

}  // namespace detail

/// Inertial residual as a cost functor (solver/cost.hpp) with blocks
/// (pose_i kPose, v_i, b_g,i, b_a,i, pose_j kPose, v_j) and a typed API.
///
/// It holds a snapshot of the preintegration (deltas, bias Jacobians, linearisation bias, Δt,
/// information) taken at construction: a later change of the preintegration (merge,
/// re-integration) needs a new residual.
template <typename T>
class InertialResidual {
 public:
  using Scalar = T;
  using Manifold = solver::Manifold;
  static constexpr int kResidualDim = 9;
  static constexpr std::array<Manifold, 6> kBlocks{Manifold::kPose,       Manifold::kEuclidean3,
                                                   Manifold::kEuclidean3, Manifold::kEuclidean3,
                                                   Manifold::kPose,       Manifold::kEuclidean3};
  /// Parameter block indices.
  enum Block : int { kPoseI = 0, kVelI = 1, kBgI = 2, kBaI = 3, kPoseJ = 4, kVelJ = 5 };
  /// Residual row offsets.
  static constexpr int kRot = 0, kVel = 3, kPos = 6;

  using Mat96 = Mat<T, 9, 6>;
  using Mat93 = Mat<T, 9, 3>;

  /// `gravity` [m/s²] in the world frame. Throws NotPositiveDefinite when the preintegration's
  /// covariance is not SPD (e.g. a zero-length or noise-free preintegration), InvalidInput on a
  /// non-finite gravity.
  explicit InertialResidual(const imu::ImuPreintegration<T>& pre,
                            const Vec3<T>& gravity = imu::defaultGravity<T>())
      : dR_(pre.deltaR()),
        dv_(pre.deltaV()),
        dp_(pre.deltaP()),
        J_R_g_(pre.d_R_d_bg()),
        J_v_g_(pre.d_v_d_bg()),
        J_v_a_(pre.d_v_d_ba()),
        J_p_g_(pre.d_p_d_bg()),
        J_p_a_(pre.d_p_d_ba()),
        b_g_(pre.biasGyro()),
        b_a_(pre.biasAccel()),
        g_(gravity),
        dt_(pre.dtSeconds()),
        cov_(pre.covariance()) {
    if (!gravity.allFinite()) throw InvalidInput("InertialResidual: non-finite gravity");
    detail::informationFromCovariance<T, 9>(cov_, info_, sqrt_info_, "InertialResidual");
  }

  /// Typed evaluation. Poses are T_W_B of the IMU body; velocities in the world [m/s]; biases
  /// of state i [rad/s], [m/s²]. Any Jacobian pointer may be nullptr (then it is not computed).
  /// Returns false if the residual is not finite.
  bool evaluate(const SE3<T>& pose_i, const Vec3<T>& v_i, const Vec3<T>& bg_i, const Vec3<T>& ba_i,
                const SE3<T>& pose_j, const Vec3<T>& v_j, Vec9<T>* residual,
                Mat96* d_r_d_pose_i = nullptr, Mat93* d_r_d_v_i = nullptr,
                Mat93* d_r_d_bg_i = nullptr, Mat93* d_r_d_ba_i = nullptr,
                Mat96* d_r_d_pose_j = nullptr, Mat93* d_r_d_v_j = nullptr) const {
    const SO3<T>& R_i = pose_i.so3();
    const SO3<T>& R_j = pose_j.so3();
    const Vec3<T> dbg = bg_i - b_g_;
    const Vec3<T> dba = ba_i - b_a_;
    const Vec3<T> phi_b = J_R_g_ * dbg;
    const SO3<T> dR_hat = dR_ * SO3<T>::exp(phi_b);
    const SO3<T> R_ij = R_i.inverse() * R_j;
    const SO3<T> E = dR_hat.inverse() * R_ij;
    const Vec3<T> r_R = E.log();
    const Mat3<T> RiT = R_i.matrix().transpose();
    const Vec3<T> u = RiT * (v_j - v_i - g_ * dt_);
    const Vec3<T> w = RiT * (pose_j.translation() - pose_i.translation() - v_i * dt_ -
                             T(0.5) * dt_ * dt_ * g_);
    Vec9<T> r;
    r.template segment<3>(kRot) = r_R;
    r.template segment<3>(kVel) = u - (dv_ + J_v_g_ * dbg + J_v_a_ * dba);
    r.template segment<3>(kPos) = w - (dp_ + J_p_g_ * dbg + J_p_a_ * dba);
    if (residual) *residual = r;
    if (!r.allFinite()) return false;

    const bool need_jr_inv = d_r_d_pose_i || d_r_d_bg_i || d_r_d_pose_j;
    if (!need_jr_inv && !d_r_d_v_i && !d_r_d_ba_i && !d_r_d_v_j) return true;
    Mat3<T> Jr_inv;
    if (need_jr_inv) Jr_inv = SO3<T>::rightJacobianInverse(r_R);
    const Mat3<T> I3 = Mat3<T>::Identity();

    if (d_r_d_pose_i) {
      Mat96& J = *d_r_d_pose_i;
      J.setZero();
      J.template block<3, 3>(kRot, 0) = -Jr_inv * R_ij.matrix().transpose();
      J.template block<3, 3>(kVel, 0) = SO3<T>::hat(u);
      J.template block<3, 3>(kPos, 0) = SO3<T>::hat(w);
      J.template block<3, 3>(kPos, 3) = -I3;
    }
    if (d_r_d_v_i) {
      Mat93& J = *d_r_d_v_i;
      J.template block<3, 3>(kRot, 0).setZero();
      J.template block<3, 3>(kVel, 0) = -RiT;
      J.template block<3, 3>(kPos, 0) = -RiT * dt_;
    }
    if (d_r_d_bg_i) {
      Mat93& J = *d_r_d_bg_i;
      J.template block<3, 3>(kRot, 0) =
          -Jr_inv * E.matrix().transpose() * SO3<T>::rightJacobian(phi_b) * J_R_g_;
      J.template block<3, 3>(kVel, 0) = -J_v_g_;
      J.template block<3, 3>(kPos, 0) = -J_p_g_;
    }
    if (d_r_d_ba_i) {
      Mat93& J = *d_r_d_ba_i;
      J.template block<3, 3>(kRot, 0).setZero();
      J.template block<3, 3>(kVel, 0) = -J_v_a_;
      J.template block<3, 3>(kPos, 0) = -J_p_a_;
    }
    if (d_r_d_pose_j) {
      Mat96& J = *d_r_d_pose_j;
      J.setZero();
      J.template block<3, 3>(kRot, 0) = Jr_inv;
      J.template block<3, 3>(kPos, 3) = RiT * R_j.matrix();
    }
    if (d_r_d_v_j) {
      Mat93& J = *d_r_d_v_j;
      J.setZero();
      J.template block<3, 3>(kVel, 0) = RiT;
    }
    return true;
  }

  /// Typed evaluation on two navigation states (the biases of `i` are used; those of `j` belong
  /// to the bias random-walk residual).
  bool evaluate(const NavState<T>& i, const NavState<T>& j, Vec9<T>* residual,
                Mat96* d_r_d_pose_i = nullptr, Mat93* d_r_d_v_i = nullptr,
                Mat93* d_r_d_bg_i = nullptr, Mat93* d_r_d_ba_i = nullptr,
                Mat96* d_r_d_pose_j = nullptr, Mat93* d_r_d_v_j = nullptr) const {
    return evaluate(i.T_W_B, i.v_W, i.b_g, i.b_a, j.T_W_B, j.v_W, residual, d_r_d_pose_i, d_r_d_v_i,
                    d_r_d_bg_i, d_r_d_ba_i, d_r_d_pose_j, d_r_d_v_j);
  }

  /// Cost-functor evaluation (solver/cost.hpp): params = {pose_i[7], v_i[3], bg_i[3], ba_i[3],
  /// pose_j[7], v_j[3]}, Jacobians column-major 9x6 / 9x3.
  bool evaluate(const Scalar* const* params, Scalar* residual, Scalar** jacobians) const {
    using CV3 = Eigen::Map<const Vec3<T>>;
    const SE3<T> pose_i = SE3<T>::fromData(params[kPoseI]);
    const SE3<T> pose_j = SE3<T>::fromData(params[kPoseJ]);
    Mat96 Jpi, Jpj;
    Mat93 Jvi, Jbg, Jba, Jvj;
    const bool want = jacobians != nullptr;
    auto sel = [&](int b) { return want && jacobians[b] != nullptr; };
    Vec9<T> r;
    const bool ok = evaluate(pose_i, CV3(params[kVelI]), CV3(params[kBgI]), CV3(params[kBaI]), pose_j,
                             CV3(params[kVelJ]), &r, sel(kPoseI) ? &Jpi : nullptr,
                             sel(kVelI) ? &Jvi : nullptr, sel(kBgI) ? &Jbg : nullptr,
                             sel(kBaI) ? &Jba : nullptr, sel(kPoseJ) ? &Jpj : nullptr,
                             sel(kVelJ) ? &Jvj : nullptr);
    Eigen::Map<Vec9<T>> r_out(residual);
    r_out = r;
    if (!ok) return false;
    if (sel(kPoseI)) Eigen::Map<Mat96>{jacobians[kPoseI]} = Jpi;
    if (sel(kVelI)) Eigen::Map<Mat93>{jacobians[kVelI]} = Jvi;
    if (sel(kBgI)) Eigen::Map<Mat93>{jacobians[kBgI]} = Jbg;
    if (sel(kBaI)) Eigen::Map<Mat93>{jacobians[kBaI]} = Jba;
    if (sel(kPoseJ)) Eigen::Map<Mat96>{jacobians[kPoseJ]} = Jpj;
    if (sel(kVelJ)) Eigen::Map<Mat93>{jacobians[kVelJ]} = Jvj;
    return true;
  }

  /// Covariance of the residual (the preintegration covariance, order [δφ, δv, δp]).
  const Mat9<T>& covariance() const { return cov_; }
  /// Information Λ = Σ⁻¹ (computed in double, checked SPD).
  const Mat9<T>& information() const { return info_; }
  /// Square-root information S (lower triangular), SᵀS = Λ: the whitened residual is S r.
  const Mat9<T>& sqrtInformation() const { return sqrt_info_; }
  const Vec3<T>& gravity() const { return g_; }
  T dtSeconds() const { return dt_; }

 private:
  SO3<T> dR_;
  Vec3<T> dv_, dp_;
  Mat3<T> J_R_g_, J_v_g_, J_v_a_, J_p_g_, J_p_a_;
  Vec3<T> b_g_, b_a_, g_;
  T dt_;
  Mat9<T> cov_, info_, sqrt_info_;
};

static_assert(solver::CostFunctor<InertialResidual<double>>);
static_assert(solver::CostFunctor<InertialResidual<float>>);

}  // namespace furrow::residuals
