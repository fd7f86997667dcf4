// SO(3), SE(3) and the navigation state: exp/log round trips, Jacobians against central
// differences (float and double; random, identity, small angles, near π), adjoint, plus/minus.
#include <catch2/catch.hpp>

#include "furrow/state/nav_state.hpp"
#include "lie_samples.hpp"

using namespace furrow;
using namespace furrow::test;

namespace {

// Rotation vectors of the kinds the standards name: generic, zero, tiny, small, near π, at π.
template <typename T>
std::vector<Vec3<T>> testAngles() {
  std::vector<Vec3<T>> out;
  out.push_back(Vec3<T>::Zero());
  out.push_back(Vec3<T>(T(1e-9), T(-2e-9), T(0.5e-9)));
  out.push_back(Vec3<T>(T(1e-4), T(2e-4), T(-3e-4)));
  out.push_back(Vec3<T>(T(0.1), T(-0.2), T(0.05)));
  const T near_pi = T(M_PI) - T(std::is_same_v<T, float> ? 1e-2 : 1e-5);
  out.push_back(Vec3<T>(T(0.6), T(0.0), T(0.8)) * near_pi);
  out.push_back(Vec3<T>(T(0.0), T(0.0), T(1.0)) * T(M_PI - 1e-3));
  for (int i = 0; i < 20; ++i) out.push_back(randomRotationVector<T>(1.0, 3.0));
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("SO3 exp/log round trip and hat/vee", "[lie]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-5 : 1e-12;
  for (const auto& phi : testAngles<T>()) {
    const SO3<T> R = SO3<T>::exp(phi);
    const Mat3<T> M = R.matrix();
    CHECK(relErr((M.transpose() * M).eval(), Mat3<T>::Identity().eval()) < tol * 10);
    CHECK(std::abs(double(M.determinant()) - 1.0) < tol * 10);
    // exp(log(R)) == R (log may return -φ' near π, so compare rotations, not vectors)
    const SO3<T> R2 = SO3<T>::exp(R.log());
    CHECK(relErr(R2.matrix(), M) < tol * 10);
    if (phi.norm() < T(3.0)) CHECK(relErr(R.log(), phi) < tol * 100);
    CHECK(relErr(SO3<T>::vee(SO3<T>::hat(phi)), phi) == 0.0);
    // hat(a) b = a x b
    const Vec3<T> b(T(0.3), T(-1), T(2));
    CHECK(relErr((SO3<T>::hat(phi) * b).eval(), phi.cross(b).eval()) < tol);
    // Exp agrees with the Rodrigues matrix formula through Eigen's AngleAxis
    if (phi.norm() > T(1e-6)) {
      const Mat3<T> Raa = Eigen::AngleAxis<T>(phi.norm(), phi.normalized()).toRotationMatrix();
      CHECK(relErr(M, Raa) < tol * 10);
    }
  }
  // log of an exact π rotation: angle π, axis ±z
  const SO3<T> Rpi(Eigen::Quaternion<T>(T(0), T(0), T(0), T(1)));
  CHECK(std::abs(double(Rpi.log().norm()) - M_PI) < tol * 10);
}

TEMPLATE_TEST_CASE("SO3 Jacobians match central differences", "[lie][jacobian]", float, double) {
  using T = TestType;
  for (const auto& phi : testAngles<T>()) {
    if (phi.norm() > T(M_PI - 0.05)) continue;  // the rotation-vector chart itself flips at π
    const SO3<T> R = SO3<T>::exp(phi);
    // J_r: Exp(φ + δ) ≈ Exp(φ) Exp(J_r δ)  ⇒  J_r = d/dδ [Exp(φ+δ) ⊖ Exp(φ)]
    auto g_r = [&](const Vec3<T>& d) { return SO3<T>::exp(phi + d).minus(R); };
    CHECK(relErr(SO3<T>::rightJacobian(phi), numericJacobian<T, 3>(g_r)) < jacTol<T>());
    // J_l: Exp(φ + δ) ≈ Exp(J_l δ) Exp(φ)
    auto g_l = [&](const Vec3<T>& d) { return (SO3<T>::exp(phi + d) * R.inverse()).log(); };
    CHECK(relErr(SO3<T>::leftJacobian(phi), numericJacobian<T, 3>(g_l)) < jacTol<T>());
    // J_r⁻¹: d Log(R ⊕ δ) / dδ
    auto g_ri = [&](const Vec3<T>& d) { return R.plus(d).log(); };
    CHECK(relErr(SO3<T>::rightJacobianInverse(phi), numericJacobian<T, 3>(g_ri)) < jacTol<T>() * 5);
    // inverses are inverses
    CHECK(relErr((SO3<T>::rightJacobian(phi) * SO3<T>::rightJacobianInverse(phi)).eval(),
                 Mat3<T>::Identity().eval()) < (std::is_same_v<T, float> ? 1e-4 : 1e-11));
    CHECK(relErr((SO3<T>::leftJacobian(phi) * SO3<T>::leftJacobianInverse(phi)).eval(),
                 Mat3<T>::Identity().eval()) < (std::is_same_v<T, float> ? 1e-4 : 1e-11));
  }
}

TEMPLATE_TEST_CASE("SO3 group action, adjoint, plus/minus, interpolation", "[lie]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-5 : 1e-12;
  const SO3<T> A = SO3<T>::exp(Vec3<T>(T(0.3), T(-0.4), T(1.2)));
  const SO3<T> B = SO3<T>::exp(Vec3<T>(T(-2.0), T(0.1), T(0.7)));
  const Vec3<T> v(T(1), T(2), T(3));
  CHECK(relErr(((A * B) * v).eval(), (A.matrix() * (B.matrix() * v)).eval()) < tol * 10);
  CHECK(relErr((A.inverse() * A).matrix(), Mat3<T>::Identity().eval()) < tol * 10);
  const Vec3<T> d(T(0.01), T(-0.02), T(0.03));
  // adjoint: A Exp(d) A⁻¹ = Exp(Ad d)
  CHECK(relErr((A * SO3<T>::exp(d) * A.inverse()).matrix(), SO3<T>::exp(A.adjoint() * d).matrix()) < tol * 10);
  // plus/minus inverse of each other
  CHECK(relErr(A.plus(B.minus(A)).matrix(), B.matrix()) < tol * 100);
  CHECK(relErr(A.plus(d).minus(A), d) < tol * 100);
  // interpolation: ends and midpoint angle
  CHECK(relErr(SO3<T>::interpolate(A, B, T(0)).matrix(), A.matrix()) < tol * 10);
  CHECK(relErr(SO3<T>::interpolate(A, B, T(1)).matrix(), B.matrix()) < tol * 100);
  const SO3<T> M = SO3<T>::interpolate(A, B, T(0.5));
  CHECK(std::abs(double(M.minus(A).norm() - B.minus(M).norm())) < tol * 1000);
}

TEMPLATE_TEST_CASE("SE3 exp/log, adjoint and Jacobians", "[lie][jacobian]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-10;
  for (const auto& phi : testAngles<T>()) {
    if (phi.norm() > T(M_PI - 0.05)) continue;
    Vec6<T> xi;
    xi << phi, randomVec<T, 3>(2.0);
    const SE3<T> X = SE3<T>::exp(xi);
    CHECK(relErr(X.log(), xi) < tol * 10);
    // Exp matches the matrix exponential of hat(ξ)
    const Eigen::Matrix<double, 4, 4> Mexp = [&] {
      // series of the 4x4 matrix exponential in double (converges fast for |ξ| < 4)
      const Eigen::Matrix<double, 4, 4> H = SE3<T>::hat(xi).template cast<double>();
      Eigen::Matrix<double, 4, 4> sum = Eigen::Matrix<double, 4, 4>::Identity(), term = sum;
      for (int k = 1; k < 40; ++k) {
        term = term * H / double(k);
        sum += term;
      }
      return sum;
    }();
    CHECK(relErr(X.matrix(), Mexp) < tol * 10);
    // right Jacobian: Exp(ξ + δ) ≈ Exp(ξ) Exp(J_r δ)
    auto g_r = [&](const Vec6<T>& d) { return (X.inverse() * SE3<T>::exp(xi + d)).log(); };
    CHECK(relErr(SE3<T>::rightJacobian(xi), numericJacobian<T, 6>(g_r)) < jacTol<T>() * 5);
    auto g_l = [&](const Vec6<T>& d) { return (SE3<T>::exp(xi + d) * X.inverse()).log(); };
    CHECK(relErr(SE3<T>::leftJacobian(xi), numericJacobian<T, 6>(g_l)) < jacTol<T>() * 5);
    CHECK(relErr((SE3<T>::rightJacobian(xi) * SE3<T>::rightJacobianInverse(xi)).eval(),
                 Mat6<T>::Identity().eval()) < tol);
    // adjoint: X Exp(d) X⁻¹ = Exp(Ad d)
    const Vec6<T> d = randomVec<T, 6>(0.05);
    CHECK(relErr((X * SE3<T>::exp(d) * X.inverse()).matrix(), SE3<T>::exp(X.adjoint() * d).matrix()) < tol * 10);
    // group axioms
    CHECK(relErr((X * X.inverse()).matrix(), Eigen::Matrix<T, 4, 4>::Identity().eval()) < tol);
    const Vec3<T> p(T(0.5), T(-1.5), T(2.0));
    CHECK(relErr((X * p).eval(), (X.matrix() * p.homogeneous()).template head<3>().eval()) < tol);
  }
}

TEMPLATE_TEST_CASE("SE3 estimation plus/minus and storage", "[lie]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-5 : 1e-12;
  Vec6<T> xi;
  xi << T(0.2), T(-0.5), T(2.9), T(10), T(-3), T(0.5);
  const SE3<T> X = SE3<T>::exp(xi);
  const Vec6<T> d = randomVec<T, 6>(0.3);
  const SE3<T> Y = X.plus(d);
  // plus is R Exp(δφ), t + R δt
  CHECK(relErr(Y.rotationMatrix(), (X.rotationMatrix() * SO3<T>::exp(d.template head<3>()).matrix()).eval()) < tol * 10);
  CHECK(relErr(Y.translation(), (X.translation() + X.rotationMatrix() * d.template tail<3>()).eval()) < tol * 100);
  CHECK(relErr(Y.minus(X), d) < tol * 100);
  // first order equal to X · Exp(δ)
  const Vec6<T> small = d * T(1e-3);
  const double gap = relErr(X.plus(small).matrix(), (X * SE3<T>::exp(small)).matrix());
  CHECK(gap < (std::is_same_v<T, float> ? 1e-4 : 1e-5));
  T buf[7];
  X.toData(buf);
  CHECK(relErr(SE3<T>::fromData(buf).matrix(), X.matrix()) < tol);
  // interpolation hits both ends
  CHECK(relErr(SE3<T>::interpolate(X, Y, T(1)).matrix(), Y.matrix()) < tol * 100);
}

TEMPLATE_TEST_CASE("NavState plus/minus", "[lie]", float, double) {
  using T = TestType;
  NavState<T> x;
  x.T_W_B = SE3<T>::exp((Vec6<T>() << T(0.1), T(0.2), T(-1.0), T(5), T(6), T(7)).finished());
  x.v_W = Vec3<T>(T(1), T(0), T(-0.5));
  x.b_g = Vec3<T>(T(0.01), T(0.0), T(-0.01));
  x.b_a = Vec3<T>(T(0.1), T(0.2), T(0.0));
  const Vec15<T> d = randomVec<T, 15>(0.1);
  const NavState<T> y = x.plus(d);
  CHECK(relErr(y.minus(x), d) < (std::is_same_v<T, float> ? 1e-5 : 1e-12));
  CHECK(relErr(y.v_W, (x.v_W + d.template segment<3>(6)).eval()) == 0.0);
  CHECK(y.allFinite());
  NavState<T> bad = x;
  bad.v_W.x() = std::numeric_limits<T>::quiet_NaN();
  CHECK_FALSE(bad.allFinite());
}
