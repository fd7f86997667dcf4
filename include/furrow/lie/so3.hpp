#pragma once
/// @file
/// SO(3), the group of 3-D rotations, stored as a unit quaternion.
///
/// Conventions (used throughout furrow):
/// - `R_a_b` maps vectors of frame b into frame a: `v_a = R_a_b * v_b`.
/// - Tangent vectors are rotation vectors φ ∈ R³ (axis · angle, radians).
/// - Right perturbation: `R ⊕ δ = R · Exp(δ)`, `R1 ⊖ R0 = Log(R0⁻¹ · R1)`.
/// - Right Jacobian J_r(φ): `Exp(φ + δ) ≈ Exp(φ) · Exp(J_r(φ) δ)`;
///   left Jacobian J_l(φ) = J_r(-φ): `Exp(φ + δ) ≈ Exp(J_l(φ) δ) · Exp(φ)`.
///   (Forster et al., "On-Manifold Preintegration", T-RO 2017, eqs. (7)-(9);
///   Barfoot, "State Estimation for Robotics", 2017, sec. 7.1.)
///
/// Every function is numerically stable at φ = 0 (Taylor series) and for angles up to π
/// (the logarithm works from the quaternion with atan2, never from acos of the trace).

#include <cmath>
#include <limits>

#include "furrow/common/types.hpp"

namespace furrow {

template <typename T>
class SO3 {
 public:
  using Scalar = T;
  using Tangent = Vec3<T>;
  using Matrix = Mat3<T>;
  using Quaternion = Eigen::Quaternion<T>;
  static constexpr int kTangentDim = 3;
  static constexpr int kAmbientDim = 4;  ///< quaternion coefficients x, y, z, w

  /// The identity rotation.
  SO3() : q_(Quaternion::Identity()) {}
  /// From a quaternion; it is normalised.
  explicit SO3(const Quaternion& q) : q_(q.normalized()) {}
  /// From a rotation matrix (projected to the nearest rotation through the quaternion).
  static SO3 fromMatrix(const Matrix& R) { return SO3(Quaternion(R)); }
  /// From 4 coefficients x, y, z, w (the solver's storage layout); normalised.
  static SO3 fromData(const T* xyzw) { return SO3(Quaternion(xyzw[3], xyzw[0], xyzw[1], xyzw[2])); }
  static SO3 identity() { return SO3(); }

  const Quaternion& quaternion() const { return q_; }
  Matrix matrix() const { return q_.toRotationMatrix(); }
  const T* data() const { return q_.coeffs().data(); }
  T* data() { return q_.coeffs().data(); }

  SO3 inverse() const { return SO3(q_.conjugate(), NoNormalize{}); }
  SO3 operator*(const SO3& other) const { return SO3(q_ * other.q_, NoNormalize{}).renormalized(); }
  Tangent operator*(const Tangent& v) const { return q_ * v; }
  SO3& operator*=(const SO3& other) { return *this = *this * other; }

  /// Adjoint: `R · Exp(δ) · R⁻¹ = Exp(Ad · δ)`, and Ad = R for SO(3).
  Matrix adjoint() const { return matrix(); }

  template <typename U>
  SO3<U> cast() const {
    return SO3<U>(q_.template cast<U>());
  }

  /// Skew-symmetric matrix: `hat(a) * b = a × b`.
  static Matrix hat(const Tangent& v) {
    Matrix m;
    m << T(0), -v.z(), v.y(), v.z(), T(0), -v.x(), -v.y(), v.x(), T(0);
    return m;
  }
  /// Inverse of hat for a skew-symmetric matrix (uses the antisymmetric part).
  static Tangent vee(const Matrix& m) {
    return Tangent(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)) * T(0.5);
  }

  /// Exponential map: rotation vector → rotation.
  static SO3 exp(const Tangent& phi) {
    const T theta_sq = phi.squaredNorm();
    T real, imag_factor;
    if (theta_sq < smallAngleSq()) {
      // cos(θ/2) = 1 - θ²/8 + θ⁴/384, sin(θ/2)/θ = 1/2 - θ²/48 + θ⁴/3840
      real = T(1) - theta_sq / T(8) + theta_sq * theta_sq / T(384);
      imag_factor = T(0.5) - theta_sq / T(48) + theta_sq * theta_sq / T(3840);
    } else {
      const T theta = std::sqrt(theta_sq);
      const T half = T(0.5) * theta;
      real = std::cos(half);
      imag_factor = std::sin(half) / theta;
    }
    Quaternion q(real, imag_factor * phi.x(), imag_factor * phi.y(), imag_factor * phi.z());
    return SO3(q);
  }

  /// Logarithm: rotation → rotation vector with angle in [0, π].
  Tangent log() const {
    // Use the hemisphere w >= 0 so that θ = 2·atan2(|v|, w) ∈ [0, π].
    T w = q_.w();
    Tangent v = q_.vec();
    if (w < T(0)) {
      w = -w;
      v = -v;
    }
    const T sin_half_sq = v.squaredNorm();
    if (sin_half_sq < smallAngleSq() * T(0.25)) {
      // θ/sin(θ/2) ≈ 2/w · (1 - |v|²/(3 w²)) for small |v| (series of 2·atan(x)/x).
      const T w_sq = w * w;
      return (T(2) / w - T(2) * sin_half_sq / (T(3) * w * w_sq)) * v;
    }
    const T sin_half = std::sqrt(sin_half_sq);
    const T theta = T(2) * std::atan2(sin_half, w);
    return (theta / sin_half) * v;
  }

  /// `this ⊕ δ = this · Exp(δ)`.
  SO3 plus(const Tangent& delta) const { return *this * exp(delta); }
  /// `this ⊖ other = Log(other⁻¹ · this)`, so that `other ⊕ (this ⊖ other) = this`.
  Tangent minus(const SO3& other) const { return (other.inverse() * *this).log(); }

  /// Geodesic interpolation: `a · Exp(s · Log(a⁻¹ b))`, s ∈ [0, 1].
  static SO3 interpolate(const SO3& a, const SO3& b, T s) { return a * exp(s * (a.inverse() * b).log()); }

  /// Right Jacobian J_r(φ) = I - (1-cos θ)/θ² [φ]× + (θ - sin θ)/θ³ [φ]×².
  static Matrix rightJacobian(const Tangent& phi) { return jacobianImpl(phi, T(-1)); }
  /// Left Jacobian J_l(φ) = J_r(-φ).
  static Matrix leftJacobian(const Tangent& phi) { return jacobianImpl(phi, T(1)); }
  /// J_r(φ)⁻¹ = I + ½[φ]× + (1/θ² - (1+cos θ)/(2θ sin θ)) [φ]×².
  static Matrix rightJacobianInverse(const Tangent& phi) { return jacobianInverseImpl(phi, T(-1)); }
  /// J_l(φ)⁻¹ = J_r(-φ)⁻¹.
  static Matrix leftJacobianInverse(const Tangent& phi) { return jacobianInverseImpl(phi, T(1)); }

  bool isApprox(const SO3& other, T tol = Eigen::NumTraits<T>::dummy_precision()) const {
    return minus(other).norm() <= tol;
  }

  /// Below this squared angle the series expansions are used.
  static constexpr T smallAngleSq() { return std::numeric_limits<T>::epsilon(); }

 private:
  struct NoNormalize {};
  SO3(const Quaternion& q, NoNormalize) : q_(q) {}
  SO3 renormalized() const {
    // Products drift off the unit sphere by O(eps); one Newton step on |q| keeps it there
    // without a square root: q · (3 - |q|²) / 2.
    const T n2 = q_.squaredNorm();
    Quaternion q = q_;
    q.coeffs() *= (T(3) - n2) * T(0.5);
    return SO3(q, NoNormalize{});
  }

  // sign = -1 gives J_r, +1 gives J_l.
  static Matrix jacobianImpl(const Tangent& phi, T sign) {
    const T theta_sq = phi.squaredNorm();
    const Matrix W = hat(phi);
    T a, b;  // a = (1 - cos θ)/θ², b = (θ - sin θ)/θ³
    if (theta_sq < T(0.0625)) {
      const T t2 = theta_sq, t4 = t2 * t2, t6 = t4 * t2, t8 = t4 * t4;
      a = T(0.5) - t2 / T(24) + t4 / T(720) - t6 / T(40320) + t8 / T(3628800);
      b = T(1) / T(6) - t2 / T(120) + t4 / T(5040) - t6 / T(362880) + t8 / T(39916800);
    } else {
      const T theta = std::sqrt(theta_sq);
      const T s_half = std::sin(T(0.5) * theta);
      a = T(2) * s_half * s_half / theta_sq;
      b = (theta - std::sin(theta)) / (theta_sq * theta);
    }
    return Matrix::Identity() + sign * a * W + b * W * W;
  }
  static Matrix jacobianInverseImpl(const Tangent& phi, T sign) {
    const T theta_sq = phi.squaredNorm();
    const Matrix W = hat(phi);
    T c;  // 1/θ² - (1 + cos θ)/(2 θ sin θ) = 1/θ² - cot(θ/2)/(2θ)
    if (theta_sq < T(0.0625)) {
      const T t2 = theta_sq, t4 = t2 * t2, t6 = t4 * t2;
      c = T(1) / T(12) + t2 / T(720) + t4 / T(30240) + t6 / T(1209600);
    } else {
      const T theta = std::sqrt(theta_sq);
      const T half = T(0.5) * theta;
      c = T(1) / theta_sq - std::cos(half) / (T(2) * theta * std::sin(half));
    }
    return Matrix::Identity() - sign * T(0.5) * W + c * W * W;
  }

  Quaternion q_;
};

using SO3d = SO3<double>;
using SO3f = SO3<float>;

}  // namespace furrow
