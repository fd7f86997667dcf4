// Prior residuals (pose, rotation, Vec3): value = estimate ⊖ prior, exact Jacobians against
// central differences through the same ⊕ (float and double; identity, small angles, rotations
// near π, large errors), cost functor == typed API bit for bit, nullptr Jacobians, bad input.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/residuals/priors.hpp"
#include "lie_samples.hpp"

using namespace furrow;
using furrow::residuals::PosePrior;
using furrow::residuals::RotationPrior;
using furrow::residuals::Vec3Prior;
using namespace furrow::test;

namespace {

// Errors between estimate and prior: zero, tiny, small, generic, large (up to π - 0.05, where
// the Log chart is still smooth).
template <typename T>
std::vector<Vec6<T>> testErrors() {
  std::vector<Vec6<T>> out;
  out.push_back(Vec6<T>::Zero());
  out.push_back((Vec6<T>() << T(1e-9), T(0), T(-1e-9), T(1e-6), T(0), T(0)).finished());
  out.push_back((Vec6<T>() << T(1e-4), T(-2e-4), T(3e-4), T(0.01), T(-0.02), T(0.005)).finished());
  out.push_back((Vec6<T>() << T(0.3), T(-0.2), T(0.1), T(1.5), T(-2), T(0.4)).finished());
  Vec6<T> big;
  big << Vec3<T>(T(1), T(-2), T(0.5)).normalized() * T(M_PI - 0.05), T(-10), T(5), T(3);
  out.push_back(big);
  for (int i = 0; i < 6; ++i) {
    Vec6<T> e = randomVec<T, 6>(0.8);
    if (e.template head<3>().norm() > T(3.0)) e.template head<3>() *= T(3.0) / e.template head<3>().norm();
    out.push_back(e);
  }
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("Pose prior: value and exact Jacobian", "[priors][jacobian]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 5e-5 : 1e-12;
  for (const SO3<T>& Rp : testRotations<T>(10)) {
    const SE3<T> Tp(Rp, Vec3<T>(T(5), T(-20), T(1.5)));
    const PosePrior<T> f(Tp);
    for (const Vec6<T>& e : testErrors<T>()) {
      const SE3<T> X = Tp.plus(e);
      INFO("error " << e.transpose());
      Mat6<T> J;
      const Vec6<T> r = f(X, &J);
      CHECK(f(X) == r);
      // r = X ⊖ T_prior, and it recovers the error put in
      CHECK(relErr(r, X.minus(Tp)) < tol * 10);
      CHECK(relErr(r, e) < tol * 1e3);
      // block structure: diag(J_r⁻¹(r_φ), R_p⁻¹ R)
      CHECK(J.template topRightCorner<3, 3>().isZero(0));
      CHECK(J.template bottomLeftCorner<3, 3>().isZero(0));
      CHECK(relErr(J.template topLeftCorner<3, 3>().eval(),
                   SO3<T>::rightJacobianInverse(r.template head<3>().eval())) < tol);
      CHECK(relErr(J.template bottomRightCorner<3, 3>().eval(),
                   (Rp.matrix().transpose() * X.rotationMatrix()).eval()) < tol * 10);
      if (e.isZero()) CHECK(relErr(J, Mat6<T>::Identity().eval()) < tol);
      // central differences through the pose ⊕
      auto g = [&](const Vec6<T>& d) { return f(X.plus(d)); };
      CHECK(relErr(J, numericJacobian<T, 6>(g)) < jacTol<T>() * (e.template head<3>().norm() > T(3) ? 5 : 1));
    }
  }
}

TEMPLATE_TEST_CASE("Rotation and Vec3 priors: value and Jacobians", "[priors][jacobian]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 5e-5 : 1e-12;
  for (const SO3<T>& Rp : testRotations<T>(10)) {
    const RotationPrior<T> f(Rp);
    for (const Vec6<T>& e6 : testErrors<T>()) {
      const Vec3<T> e = e6.template head<3>();
      const SO3<T> R = Rp.plus(e);
      Mat3<T> J;
      const Vec3<T> r = f(R, &J);
      CHECK(f(R) == r);
      CHECK(relErr(r, R.minus(Rp)) < tol * 10);
      CHECK(relErr(r, e) < tol * 1e3);
      auto g = [&](const Vec3<T>& d) { return f(R.plus(d)); };
      CHECK(relErr(J, numericJacobian<T, 3>(g)) < jacTol<T>() * (e.norm() > T(3) ? 5 : 1));
    }
  }
  const Vec3<T> v_prior(T(1.5), T(-0.2), T(0.05));
  const Vec3Prior<T> fv(v_prior);
  CHECK(fv.prior() == v_prior);
  for (int i = 0; i < 10; ++i) {
    const Vec3<T> x = randomVec<T, 3>(3.0);
    Mat3<T> J;
    const Vec3<T> r = fv(x, &J);
    CHECK(r == (x - v_prior).eval());
    CHECK(J == Mat3<T>::Identity());
    auto g = [&](const Vec3<T>& d) { return fv(Vec3<T>(x + d)); };
    CHECK(relErr(J, numericJacobian<T, 3>(g)) < jacTol<T>());
  }
}

TEMPLATE_TEST_CASE("Prior cost functors equal the typed API", "[priors][functor]", float, double) {
  using T = TestType;
  static_assert(solver::CostFunctor<PosePrior<T>> && solver::CostFunctor<RotationPrior<T>> &&
                solver::CostFunctor<Vec3Prior<T>>);
  const SE3<T> Tp(SO3<T>::exp(Vec3<T>(T(0.4), T(-1.0), T(2.0))), Vec3<T>(T(3), T(4), T(5)));
  const PosePrior<T> fp(Tp);
  const RotationPrior<T> fr(Tp.so3());
  const Vec3Prior<T> fv(Tp.translation());
  for (const Vec6<T>& e : testErrors<T>()) {
    T pose_buf[7];
    Tp.plus(e).toData(pose_buf);
    const SE3<T> X = SE3<T>::fromData(pose_buf);
    {
      Mat6<T> J;
      const Vec6<T> r = fp(X, &J);
      const T* params[1] = {pose_buf};
      T res[6], jac[36];
      T* jacs[1] = {jac};
      REQUIRE(fp.evaluate(params, res, jacs));
      CHECK(Eigen::Map<Vec6<T>>(res) == r);
      CHECK(Eigen::Map<Mat6<T>>(jac) == J);
      T res2[6];
      REQUIRE(fp.evaluate(params, res2, nullptr));
      CHECK(Eigen::Map<Vec6<T>>(res2) == r);
      T* none[1] = {nullptr};
      REQUIRE(fp.evaluate(params, res2, none));
      CHECK(Eigen::Map<Vec6<T>>(res2) == r);
    }
    {
      const SO3<T> R = SO3<T>::fromData(pose_buf);  // the first four scalars are the quaternion
      Mat3<T> J;
      const Vec3<T> r = fr(R, &J);
      const T* params[1] = {pose_buf};
      T res[3], jac[9];
      T* jacs[1] = {jac};
      REQUIRE(fr.evaluate(params, res, jacs));
      CHECK(Eigen::Map<Vec3<T>>(res) == r);
      CHECK(Eigen::Map<Mat3<T>>(jac) == J);
      REQUIRE(fr.evaluate(params, res, nullptr));
      CHECK(Eigen::Map<Vec3<T>>(res) == r);
    }
    {
      const T* params[1] = {pose_buf + 4};
      const Vec3<T> x(pose_buf[4], pose_buf[5], pose_buf[6]);
      Mat3<T> J;
      const Vec3<T> r = fv(x, &J);
      T res[3], jac[9];
      T* jacs[1] = {jac};
      REQUIRE(fv.evaluate(params, res, jacs));
      CHECK(Eigen::Map<Vec3<T>>(res) == r);
      CHECK(Eigen::Map<Mat3<T>>(jac) == J);
      T* none[1] = {nullptr};
      REQUIRE(fv.evaluate(params, res, none));
      CHECK(Eigen::Map<Vec3<T>>(res) == r);
    }
  }
  // non-finite parameters are reported, not silently used
  T bad[7];
  Tp.toData(bad);
  bad[6] = std::numeric_limits<T>::infinity();
  const T* params[1] = {bad};
  T res[6];
  CHECK_FALSE(fp.evaluate(params, res, nullptr));
  const T* vparams[1] = {bad + 4};
  CHECK_FALSE(fv.evaluate(vparams, res, nullptr));
}

TEMPLATE_TEST_CASE("Priors reject bad input at construction", "[priors]", float, double) {
  using T = TestType;
  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  CHECK_THROWS_AS(PosePrior<T>(SE3<T>(SO3<T>::identity(), Vec3<T>(T(0), nan, T(0)))), InvalidInput);
  CHECK_THROWS_AS(PosePrior<T>(SE3<T>(Eigen::Quaternion<T>(T(0), T(0), T(0), T(0)), Vec3<T>::Zero())),
                  InvalidInput);
  CHECK_THROWS_AS(RotationPrior<T>(SO3<T>(Eigen::Quaternion<T>(inf, T(0), T(0), T(0)))), InvalidInput);
  CHECK_THROWS_AS(Vec3Prior<T>(Vec3<T>(T(0), T(0), inf)), InvalidInput);
  CHECK_NOTHROW(PosePrior<T>(SE3<T>::identity()));
}
