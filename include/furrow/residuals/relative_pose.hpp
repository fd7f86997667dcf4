#pragma once
/// @file
/// Relative-pose residual between two poses (the odometry edge of a pose graph, e.g. the
/// loosely-coupled GNSS fusion of runtime/slam/loose_fusion.hpp), a cost functor with two kPose
/// blocks (solver/cost.hpp):
///
///     r = (T_i⁻¹ T_j) ⊖ T_ij = [Log(R_m⁻¹ ΔR);  R_m⁻¹ (Δt - t_m)]   ∈ R⁶, rotation first,
///
/// with ΔR = R_iᵀ R_j, Δt = R_iᵀ (t_j - t_i) the predicted relative motion (pose j in the frame
/// of pose i), T_ij = (R_m, t_m) the measured one, and ⊖ the exact inverse of the pose ⊕ of
/// se3.hpp. Units: radians for r[0..2], metres (in the frame of the measured pose j) for r[3..5].
///
/// **Jacobians** for the right perturbation `T ⊕ [δφ; δt] = (R Exp(δφ), t + R δt)` of both
/// blocks, with r_φ = Log(R_m⁻¹ ΔR) and J_r⁻¹ the inverse right Jacobian of SO(3):
///
///     d r_φ/dδφ_i = -J_r⁻¹(r_φ) ΔRᵀ     d r_φ/dδt_i = 0
///     d r_t/dδφ_i =  R_mᵀ [Δt]×         d r_t/dδt_i = -R_mᵀ
///     d r_φ/dδφ_j =  J_r⁻¹(r_φ)         d r_φ/dδt_j = 0
///     d r_t/dδφ_j =  0                  d r_t/dδt_j =  R_mᵀ ΔR
///
/// Derivation: Exp(-δφ_i) ΔR = ΔR Exp(-ΔRᵀ δφ_i) and Log(E Exp(δ)) = Log(E) + J_r⁻¹ δ + O(δ²);
/// (R_i Exp(δφ_i))ᵀ (t_j - t_i - R_i δt_i) = Exp(-δφ_i)(Δt - δt_i) ≈ Δt - δt_i + [Δt]× δφ_i, and
/// R_iᵀ (t_j + R_j δt_j - t_i) = Δt + ΔR δt_j exactly (R_mᵀ ΔR = R_m⁻¹ ΔR = E).
///
/// The rotation part uses the Log chart: valid while the rotation error stays below π (J_r⁻¹ is
/// finite there); the residual itself is defined everywhere. The residual is unwhitened (the
/// solver applies the edge's information). A non-finite measurement (or a zero quaternion)
/// throws InvalidInput at construction.

#include <array>
#include <cmath>

#include "furrow/common/error.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::residuals {

/// Relative-pose (odometry) residual r = (T_i⁻¹ T_j) ⊖ T_ij_measured, blocks (T_i, T_j).
template <typename T>
class RelativePose {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 6;
  static constexpr std::array<solver::Manifold, 2> kBlocks{solver::Manifold::kPose, solver::Manifold::kPose};
  using Residual = Vec6<T>;
  using Jacobian = Mat6<T>;

  /// @param T_i_j_measured  measured pose of frame j in frame i (e.g. T_W_Bi⁻¹ T_W_Bj of an
  ///                        odometry) [rotation; m]
  /// @throws InvalidInput when the measurement is not finite or has a zero quaternion.
  explicit RelativePose(const SE3<T>& T_i_j_measured)
      : R_m_inv_(T_i_j_measured.so3().inverse()), t_m_(T_i_j_measured.translation()) {
    const auto& q = T_i_j_measured.so3().quaternion();
    if (!q.coeffs().allFinite() || std::abs(q.squaredNorm() - T(1)) >= T(1e-3) || !t_m_.allFinite())
      throw InvalidInput("RelativePose: measured relative pose is not finite (or has a zero quaternion)");
  }

  /// Typed API: r(T_i, T_j) with optional 6x6 Jacobians w.r.t. [δφ, δt] of T_i and of T_j.
  Residual operator()(const SE3<T>& T_i, const SE3<T>& T_j, Jacobian* d_r_d_pose_i = nullptr,
                      Jacobian* d_r_d_pose_j = nullptr) const {
    Residual r;
    compute(T_i, T_j, r, d_r_d_pose_i, d_r_d_pose_j);
    return r;
  }

  /// Cost functor entry point (storage and Jacobian layout of solver/cost.hpp).
  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    Eigen::Map<Residual> r(residual);
    Eigen::Map<Jacobian> Ji(jacobians ? jacobians[0] : nullptr);
    Eigen::Map<Jacobian> Jj(jacobians ? jacobians[1] : nullptr);
    compute(SE3<T>::fromData(params[0]), SE3<T>::fromData(params[1]), r, Ji.data() ? &Ji : nullptr,
            Jj.data() ? &Jj : nullptr);
    return r.allFinite();
  }

  /// The measured T_i_j.
  SE3<T> measurement() const { return SE3<T>(R_m_inv_.inverse(), t_m_); }

 private:
  template <typename RVec, typename JMat>
  void compute(const SE3<T>& T_i, const SE3<T>& T_j, RVec& r, JMat* Ji, JMat* Jj) const {
    const SO3<T> R_i_inv = T_i.so3().inverse();
    const SO3<T> dR = R_i_inv * T_j.so3();
    const Vec3<T> dt = R_i_inv * Vec3<T>(T_j.translation() - T_i.translation());
    const SO3<T> E = R_m_inv_ * dR;
    const Vec3<T> phi = E.log();
    r.template head<3>() = phi;
    r.template tail<3>() = R_m_inv_ * Vec3<T>(dt - t_m_);
    if (!Ji && !Jj) return;
    const Mat3<T> Jr_inv = SO3<T>::rightJacobianInverse(phi);
    const Mat3<T> Rm_t = R_m_inv_.matrix();
    if (Ji) {
      Ji->template topLeftCorner<3, 3>() = -Jr_inv * dR.matrix().transpose();
      Ji->template topRightCorner<3, 3>().setZero();
      Ji->template bottomLeftCorner<3, 3>() = Rm_t * SO3<T>::hat(dt);
      Ji->template bottomRightCorner<3, 3>() = -Rm_t;
    }
    if (Jj) {
      Jj->template topLeftCorner<3, 3>() = Jr_inv;
      Jj->template topRightCorner<3, 3>().setZero();
      Jj->template bottomLeftCorner<3, 3>().setZero();
      Jj->template bottomRightCorner<3, 3>() = E.matrix();
    }
  }

  SO3<T> R_m_inv_;
  Vec3<T> t_m_;
};

static_assert(solver::CostFunctor<RelativePose<double>>);
static_assert(solver::CostFunctor<RelativePose<float>>);

}  // namespace furrow::residuals
