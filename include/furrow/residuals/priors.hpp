#pragma once
/// @file
/// Prior residuals (estimate ⊖ prior), each a cost functor with one block (solver/cost.hpp):
///
///   | type             | block       | residual                                      | Jacobian                    |
///   |------------------|-------------|-----------------------------------------------|-----------------------------|
///   | PosePrior<T>     | kPose       | T ⊖ T_p = [Log(R_p⁻¹ R); R_p⁻¹ (t - t_p)] (6) | diag(J_r⁻¹(r_φ), R_p⁻¹ R)   |
///   | RotationPrior<T> | kRotation   | R ⊖ R_p = Log(R_p⁻¹ R) (3)                    | J_r⁻¹(r)                    |
///   | Vec3Prior<T>     | kEuclidean3 | x - x_p (3): a velocity, a bias, a point      | I                           |
///
/// The pose Jacobian is exact for the ⊕ of se3.hpp, `(R Exp(δφ), t + R δt)`:
/// Log(R_p⁻¹ R Exp(δφ)) = r_φ + J_r⁻¹(r_φ) δφ + O(δφ²) (so3.hpp), and
/// R_p⁻¹ (t + R δt - t_p) is linear in δt with matrix R_p⁻¹ R and independent of δφ.
/// Residuals are unwhitened (the solver applies the prior's information). The rotation part
/// uses the Log chart, valid while the rotation error stays below π (J_r⁻¹ is finite there).
/// A non-finite prior throws InvalidInput at construction.

#include <array>
#include <cmath>

#include "furrow/common/error.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::residuals {

namespace priors_detail {
// Finite and a unit quaternion (the SO3 constructor normalises, but a zero quaternion stays zero).
template <typename T>
bool validRotation(const SO3<T>& R) {
  const auto& q = R.quaternion();
  return q.coeffs().allFinite() && std::abs(q.squaredNorm() - T(1)) < T(1e-3);
}
}  // namespace priors_detail

/// Prior on a pose: r = T ⊖ T_prior ∈ R⁶, rotation first.
template <typename T>
class PosePrior {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 6;
  static constexpr std::array<solver::Manifold, 1> kBlocks{solver::Manifold::kPose};
  using Residual = Vec6<T>;
  using Jacobian = Mat6<T>;

  /// @throws InvalidInput when T_prior is not finite.
  explicit PosePrior(const SE3<T>& T_prior) : R_p_inv_(T_prior.so3().inverse()), t_p_(T_prior.translation()) {
    if (!priors_detail::validRotation(T_prior.so3()) || !t_p_.allFinite())
      throw InvalidInput("PosePrior: prior pose is not finite (or has a zero quaternion)");
  }

  /// Typed API: r = T ⊖ T_prior, optional 6x6 Jacobian w.r.t. [δφ, δt] of T.
  Residual operator()(const SE3<T>& X, Jacobian* d_r_d_pose = nullptr) const {
    Residual r;
    compute(X, r, d_r_d_pose);
    return r;
  }

  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    Eigen::Map<Residual> r(residual);
    Eigen::Map<Jacobian> J(jacobians ? jacobians[0] : nullptr);
    compute(SE3<T>::fromData(params[0]), r, J.data() ? &J : nullptr);
    return r.allFinite();
  }

 private:
  template <typename RVec, typename JMat>
  void compute(const SE3<T>& X, RVec& r, JMat* J) const {
    const SO3<T> dR = R_p_inv_ * X.so3();
    const Vec3<T> phi = dR.log();
    r.template head<3>() = phi;
    r.template tail<3>() = R_p_inv_ * Vec3<T>(X.translation() - t_p_);
    if (J) {
      J->template topLeftCorner<3, 3>() = SO3<T>::rightJacobianInverse(phi);
      J->template topRightCorner<3, 3>().setZero();
      J->template bottomLeftCorner<3, 3>().setZero();
      J->template bottomRightCorner<3, 3>() = dR.matrix();
    }
  }

  SO3<T> R_p_inv_;
  Vec3<T> t_p_;
};

/// Prior on a rotation (e.g. the world → ENU alignment R_A0_W): r = Log(R_p⁻¹ R) ∈ R³.
template <typename T>
class RotationPrior {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<solver::Manifold, 1> kBlocks{solver::Manifold::kRotation};
  using Residual = Vec3<T>;
  using Jacobian = Mat3<T>;

  /// @throws InvalidInput when R_prior is not finite.
  explicit RotationPrior(const SO3<T>& R_prior) : R_p_inv_(R_prior.inverse()) {
    if (!priors_detail::validRotation(R_prior))
      throw InvalidInput("RotationPrior: prior rotation is not finite (or has a zero quaternion)");
  }

  Residual operator()(const SO3<T>& R, Jacobian* d_r_d_rot = nullptr) const {
    Residual r;
    compute(R, r, d_r_d_rot);
    return r;
  }

  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    Eigen::Map<Residual> r(residual);
    Eigen::Map<Jacobian> J(jacobians ? jacobians[0] : nullptr);
    compute(SO3<T>::fromData(params[0]), r, J.data() ? &J : nullptr);
    return r.allFinite();
  }

 private:
  template <typename RVec, typename JMat>
  void compute(const SO3<T>& R, RVec& r, JMat* J) const {
    const Vec3<T> phi = (R_p_inv_ * R).log();
    r = phi;
    if (J) *J = SO3<T>::rightJacobianInverse(phi);
  }

  SO3<T> R_p_inv_;
};

/// Prior on a Euclidean 3-vector (velocity [m/s], gyro bias [rad/s], accel bias [m/s²], a
/// GNSS bias [m], a landmark [m]): r = x - x_prior, d r/dx = I.
template <typename T>
class Vec3Prior {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<solver::Manifold, 1> kBlocks{solver::Manifold::kEuclidean3};
  using Residual = Vec3<T>;
  using Jacobian = Mat3<T>;

  /// @throws InvalidInput when x_prior is not finite.
  explicit Vec3Prior(const Vec3<T>& x_prior) : x_p_(x_prior) {
    if (!x_p_.allFinite()) throw InvalidInput("Vec3Prior: prior value is not finite");
  }

  Residual operator()(const Vec3<T>& x, Jacobian* d_r_d_x = nullptr) const {
    if (d_r_d_x) d_r_d_x->setIdentity();
    return x - x_p_;
  }

  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    Eigen::Map<Residual> r(residual);
    r = Eigen::Map<const Vec3<T>>(params[0]) - x_p_;
    if (jacobians && jacobians[0]) Eigen::Map<Jacobian>(jacobians[0]).setIdentity();
    return r.allFinite();
  }

  const Vec3<T>& prior() const { return x_p_; }

 private:
  Vec3<T> x_p_;
};

static_assert(solver::CostFunctor<PosePrior<double>>);
static_assert(solver::CostFunctor<RotationPrior<float>>);
static_assert(solver::CostFunctor<Vec3Prior<double>>);

}  // namespace furrow::residuals
