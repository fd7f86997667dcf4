#pragma once
/// @file
/// SE(3), rigid-body transforms, stored as a rotation (SO3) and a translation.
///
/// Conventions:
/// - `T_a_b` maps points of frame b into frame a: `p_a = T_a_b * p_b = R_a_b p_b + t_a_b`.
/// - Tangent vectors put the **rotation first**: ξ = [φ; ρ] (radians; metres).
/// - Group exponential: `Exp([φ; ρ]) = (Exp(φ), V(φ) ρ)` with V = J_l(φ) of SO(3).
/// - The **estimation ⊕ on poses** (what the solver, every residual Jacobian and the navigation
///   state use) is the right perturbation of rotation and translation in the body frame:
///
///       T ⊕ [δφ; δt] = (R · Exp(δφ),  t + R · δt)  =  T · (Exp(δφ), δt)
///
///   It is `T · Exp(δ)` to first order (the two retractions share their first derivative at
///   δ = 0) and makes the residual Jacobians simple. `T1 ⊖ T0` is its exact inverse:
///   `[Log(R0⁻¹ R1); R0⁻¹ (t1 - t0)]`.

#include "furrow/lie/so3.hpp"

namespace furrow {

template <typename T>
class SE3 {
 public:
  using Scalar = T;
  using Tangent = Vec6<T>;
  using Point = Vec3<T>;
  using Matrix4 = Eigen::Matrix<T, 4, 4>;
  using Adjoint = Mat6<T>;
  static constexpr int kTangentDim = 6;
  static constexpr int kAmbientDim = 7;  ///< storage: quaternion x, y, z, w, then translation

  SE3() : t_(Point::Zero()) {}
  SE3(const SO3<T>& R, const Point& t) : R_(R), t_(t) {}
  SE3(const Eigen::Quaternion<T>& q, const Point& t) : R_(q), t_(t) {}
  static SE3 identity() { return SE3(); }
  static SE3 fromMatrix(const Matrix4& m) {
    return SE3(SO3<T>::fromMatrix(m.template topLeftCorner<3, 3>()), m.template topRightCorner<3, 1>());
  }
  /// From the solver's 7-scalar storage [qx qy qz qw tx ty tz].
  static SE3 fromData(const T* d) { return SE3(SO3<T>::fromData(d), Point(d[4], d[5], d[6])); }
  /// Writes the 7-scalar storage [qx qy qz qw tx ty tz].
  void toData(T* d) const {
    const auto& c = R_.quaternion().coeffs();
    d[0] = c[0], d[1] = c[1], d[2] = c[2], d[3] = c[3];
    d[4] = t_[0], d[5] = t_[1], d[6] = t_[2];
  }

  const SO3<T>& so3() const { return R_; }
  SO3<T>& so3() { return R_; }
  Mat3<T> rotationMatrix() const { return R_.matrix(); }
  const Point& translation() const { return t_; }
  Point& translation() { return t_; }
  Matrix4 matrix() const {
    Matrix4 m = Matrix4::Identity();
    m.template topLeftCorner<3, 3>() = R_.matrix();
    m.template topRightCorner<3, 1>() = t_;
    return m;
  }

  SE3 inverse() const {
    const SO3<T> Rinv = R_.inverse();
    return SE3(Rinv, -(Rinv * t_));
  }
  SE3 operator*(const SE3& o) const { return SE3(R_ * o.R_, R_ * o.t_ + t_); }
  Point operator*(const Point& p) const { return R_ * p + t_; }
  SE3& operator*=(const SE3& o) { return *this = *this * o; }

  template <typename U>
  SE3<U> cast() const {
    return SE3<U>(R_.template cast<U>(), t_.template cast<U>());
  }

  /// Adjoint for the rotation-first tangent: `T Exp(ξ) T⁻¹ = Exp(Ad ξ)`,
  /// Ad = [[R, 0], [[t]× R, R]].
  Adjoint adjoint() const {
    const Mat3<T> R = R_.matrix();
    Adjoint A;
    A.template topLeftCorner<3, 3>() = R;
    A.template topRightCorner<3, 3>().setZero();
    A.template bottomLeftCorner<3, 3>() = SO3<T>::hat(t_) * R;
    A.template bottomRightCorner<3, 3>() = R;
    return A;
  }

  /// 4x4 matrix of the Lie algebra element for ξ = [φ; ρ].
  static Matrix4 hat(const Tangent& xi) {
    Matrix4 m = Matrix4::Zero();
    m.template topLeftCorner<3, 3>() = SO3<T>::hat(xi.template head<3>());
    m.template topRightCorner<3, 1>() = xi.template tail<3>();
    return m;
  }
  static Tangent vee(const Matrix4& m) {
    Tangent xi;
    xi.template head<3>() = SO3<T>::vee(m.template topLeftCorner<3, 3>());
    xi.template tail<3>() = m.template topRightCorner<3, 1>();
    return xi;
  }

  /// Group exponential `Exp([φ; ρ]) = (Exp φ, J_l(φ) ρ)`.
  static SE3 exp(const Tangent& xi) {
    const Vec3<T> phi = xi.template head<3>();
    return SE3(SO3<T>::exp(phi), SO3<T>::leftJacobian(phi) * xi.template tail<3>());
  }
  /// Group logarithm, inverse of exp (rotation angle in [0, π]).
  Tangent log() const {
    Tangent xi;
    const Vec3<T> phi = R_.log();
    xi.template head<3>() = phi;
    xi.template tail<3>() = SO3<T>::leftJacobianInverse(phi) * t_;
    return xi;
  }

  /// Estimation ⊕: `(R Exp(δφ), t + R δt)` for δ = [δφ; δt].
  SE3 plus(const Tangent& d) const {
    return SE3(R_.plus(d.template head<3>()), t_ + R_ * Point(d.template tail<3>()));
  }
  /// Inverse of plus: `[Log(R0⁻¹ R1); R0⁻¹ (t1 - t0)]` with this = T1, other = T0.
  Tangent minus(const SE3& other) const {
    Tangent d;
    d.template head<3>() = R_.minus(other.R_);
    d.template tail<3>() = other.R_.inverse() * Point(t_ - other.t_);
    return d;
  }

  /// Geodesic interpolation on SE(3): `a · Exp(s · Log(a⁻¹ b))`.
  static SE3 interpolate(const SE3& a, const SE3& b, T s) { return a * exp(s * (a.inverse() * b).log()); }

  /// Left Jacobian of SE(3) for the rotation-first tangent:
  /// `Exp(ξ + δ) ≈ Exp(J_l(ξ) δ) Exp(ξ)`, J_l = [[J_l(φ), 0], [Q(ξ), J_l(φ)]]
  /// (Barfoot 2017, eq. 7.85, reordered).
  static Adjoint leftJacobian(const Tangent& xi) {
    const Vec3<T> phi = xi.template head<3>();
    const Mat3<T> J = SO3<T>::leftJacobian(phi);
    Adjoint out;
    out.template topLeftCorner<3, 3>() = J;
    out.template topRightCorner<3, 3>().setZero();
    out.template bottomLeftCorner<3, 3>() = Q(phi, xi.template tail<3>());
    out.template bottomRightCorner<3, 3>() = J;
    return out;
  }
  /// Right Jacobian of SE(3): `Exp(ξ + δ) ≈ Exp(ξ) Exp(J_r(ξ) δ)`, J_r(ξ) = J_l(-ξ).
  static Adjoint rightJacobian(const Tangent& xi) { return leftJacobian(-xi); }
  /// Inverse of the left Jacobian: [[J⁻¹, 0], [-J⁻¹ Q J⁻¹, J⁻¹]].
  static Adjoint leftJacobianInverse(const Tangent& xi) {
    const Vec3<T> phi = xi.template head<3>();
    const Mat3<T> Ji = SO3<T>::leftJacobianInverse(phi);
    Adjoint out;
    out.template topLeftCorner<3, 3>() = Ji;
    out.template topRightCorner<3, 3>().setZero();
    out.template bottomLeftCorner<3, 3>() = -Ji * Q(phi, xi.template tail<3>()) * Ji;
    out.template bottomRightCorner<3, 3>() = Ji;
    return out;
  }
  static Adjoint rightJacobianInverse(const Tangent& xi) { return leftJacobianInverse(-xi); }

  bool isApprox(const SE3& o, T tol = Eigen::NumTraits<T>::dummy_precision()) const {
    return minus(o).norm() <= tol;
  }

 private:
  // Barfoot's Q(φ, ρ), the coupling block of the SE(3) left Jacobian.
  static Mat3<T> Q(const Vec3<T>& phi, const Vec3<T>& rho) {
    const Mat3<T> P = SO3<T>::hat(phi);
    const Mat3<T> Rh = SO3<T>::hat(rho);
    const T t2 = phi.squaredNorm();
    T c1, c2, c3;
    if (t2 < T(0.0625)) {
      const T t4 = t2 * t2, t6 = t4 * t2;
      c1 = T(1) / T(6) - t2 / T(120) + t4 / T(5040) - t6 / T(362880);
      c2 = T(1) / T(24) - t2 / T(720) + t4 / T(40320) - t6 / T(3628800);
      c3 = T(1) / T(120) - t2 / T(2520) + t4 / T(120960) - t6 / T(9979200);
    } else {
      const T t = std::sqrt(t2);
      const T s = std::sin(t), c = std::cos(t);
      c1 = (t - s) / (t2 * t);
      c2 = (t2 + T(2) * c - T(2)) / (T(2) * t2 * t2);
      c3 = (T(2) * t - T(3) * s + t * c) / (T(2) * t2 * t2 * t);
    }
    const Mat3<T> PR = P * Rh, RP = Rh * P, PRP = PR * P;
    return T(0.5) * Rh + c1 * (PR + RP + PRP) + c2 * (P * PR + RP * P - T(3) * PRP) +
           c3 * (PRP * P + P * PRP);
  }

  SO3<T> R_;
  Point t_;
};

using SE3d = SE3<double>;
using SE3f = SE3<float>;

}  // namespace furrow
