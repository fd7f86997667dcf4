// Robust losses: ρ', ρ'' against central differences (float and double, both regimes),
// values at known points, and the second-order corrector (exact gradient ρ' Jᵀ r, exact
// Gauss-Newton Hessian when ρ'' > 0, plain √ρ' scaling in the fallback).
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "furrow/common/types.hpp"
#include "furrow/solver/loss.hpp"
#include "numdiff.hpp"

using namespace furrow;
using namespace furrow::solver;
using furrow::test::randomVec;
using furrow::test::relErr;

namespace {

template <typename T>
std::vector<Loss<T>> allLosses() {
  return {Loss<T>::trivial(), Loss<T>::huber(T(1.345)), Loss<T>::huber(T(2.5)), Loss<T>::cauchy(T(1.0)),
          Loss<T>::cauchy(T(3.0))};
}

// Derivatives by central differences in double on a double copy of the loss.
double numDeriv(const Loss<double>& loss, double s, int order) {
  const double h = 1e-5 * std::max(1.0, s);
  auto d1 = [&](double x) {
    return (loss.value(x + h) - loss.value(x - h)) / (2 * h);
  };
  if (order == 1) return d1(s);
  double rp[3], rm[3];
  loss.evaluate(s + h, rp);
  loss.evaluate(s - h, rm);
  return (rp[1] - rm[1]) / (2 * h);
}

template <typename T>
Loss<double> toDouble(const Loss<T>& l) {
  switch (l.type()) {
    case LossType::kHuber: return Loss<double>::huber(double(l.threshold()));
    case LossType::kCauchy: return Loss<double>::cauchy(double(l.threshold()));
    default: return Loss<double>::trivial();
  }
}

}  // namespace

TEMPLATE_TEST_CASE("loss derivatives match central differences", "[loss]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-7;
  // s values away from the Huber kink (a² = 1.809, 6.25), both sides of it, large and tiny.
  const std::vector<double> ss = {1e-6, 0.01, 0.5, 1.5, 2.2, 5.0, 7.0, 30.0, 1e3, 1e5};
  for (const auto& loss : allLosses<T>()) {
    const Loss<double> ld = toDouble(loss);
    for (double s : ss) {
      T rho[3];
      loss.evaluate(T(s), rho);
      double rd[3];
      ld.evaluate(s, rd);
      // float and double implementations agree
      CHECK(std::abs(double(rho[0]) - rd[0]) <= tol * std::max(1.0, std::abs(rd[0])));
      CHECK(std::abs(double(rho[1]) - rd[1]) <= tol * std::max(1.0, std::abs(rd[1])));
      CHECK(std::abs(double(rho[2]) - rd[2]) <= tol * std::max(1.0, std::abs(rd[2])));
      // derivatives
      const double n1 = numDeriv(ld, s, 1), n2 = numDeriv(ld, s, 2);
      CHECK(std::abs(rd[1] - n1) <= 1e-6 * std::max(1.0, std::abs(n1)));
      CHECK(std::abs(rd[2] - n2) <= 1e-6 * std::max(1.0, std::abs(n2)));
      // a robust loss never exceeds least squares and is increasing
      CHECK(rd[0] <= s * (1 + 1e-12));
      CHECK(rd[1] > 0.0);
      CHECK(rd[1] <= 1.0 + 1e-12);
    }
    // ρ(0) = 0, ρ'(0) = 1: robust losses behave as least squares near zero
    T r0[3];
    loss.evaluate(T(0), r0);
    CHECK(r0[0] == T(0));
    CHECK(r0[1] == T(1));
  }
}

TEST_CASE("loss values at known points", "[loss]") {
  const auto huber = Loss<double>::huber(2.0);  // b = 4
  double rho[3];
  huber.evaluate(3.0, rho);
  CHECK(rho[0] == 3.0);
  CHECK(rho[1] == 1.0);
  CHECK(rho[2] == 0.0);
  huber.evaluate(16.0, rho);  // 2·2·4 - 4
  CHECK(rho[0] == Approx(12.0).epsilon(1e-15));
  CHECK(rho[1] == Approx(0.5).epsilon(1e-15));
  CHECK(rho[2] == Approx(-0.5 / 32.0).epsilon(1e-15));
  // continuity of value and slope at the kink
  double a[3], b[3];
  huber.evaluate(4.0 - 1e-9, a);
  huber.evaluate(4.0 + 1e-9, b);
  CHECK(std::abs(a[0] - b[0]) < 1e-8);
  CHECK(std::abs(a[1] - b[1]) < 1e-8);

  const auto cauchy = Loss<double>::cauchy(2.0);  // b = 4: 4 log(1 + s/4)
  cauchy.evaluate(4.0, rho);
  CHECK(rho[0] == Approx(4.0 * std::log(2.0)).epsilon(1e-15));
  CHECK(rho[1] == Approx(0.5).epsilon(1e-15));
  CHECK(rho[2] == Approx(-1.0 / 16.0).epsilon(1e-15));
}

TEST_CASE("loss rejects bad thresholds", "[loss]") {
  CHECK_THROWS_AS(Loss<double>::huber(0.0), InvalidInput);
  CHECK_THROWS_AS(Loss<double>::huber(-1.0), InvalidInput);
  CHECK_THROWS_AS(Loss<double>::cauchy(std::nan("")), InvalidInput);
  CHECK_THROWS_AS(Loss<float>::cauchy(std::numeric_limits<float>::infinity()), InvalidInput);
}

TEMPLATE_TEST_CASE("corrector reproduces the robust gradient and Gauss-Newton model", "[loss]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-5 : 1e-12;
  for (const auto& loss : allLosses<T>()) {
    for (double scale : {0.1, 0.7, 1.5, 4.0, 40.0}) {
      const Vec3<T> r = randomVec<T, 3>(scale);
      const Mat<T, 3, 6> J = Mat<T, 3, 6>::Random();
      const T s = r.squaredNorm();
      T rho[3];
      loss.evaluate(s, rho);
      const Corrector<T> c(s, rho);
      Vec3<T> rt = r;
      Mat<T, 3, 6> Jt = J;
      c.correctJacobian(r, Jt);
      c.correctResidual(rt);
      // gradient of ½ρ(‖r‖²) = ρ' Jᵀ r, exactly
      const Vec6<T> grad = rho[1] * J.transpose() * r;
      CHECK(relErr((Jt.transpose() * rt).eval(), grad) < tol * 10);
      // Huber, Cauchy and trivial have ρ'' ≤ 0: plain √ρ' scaling, Hessian ρ' JᵀJ
      REQUIRE(rho[2] <= T(0));
      CHECK(c.isPlainScaling());
      CHECK(relErr((Jt.transpose() * Jt).eval(), (rho[1] * J.transpose() * J).eval()) < tol * 10);
      // the corrected residual keeps the cost to first order: ½‖r̃‖² = ½ρ' s
      CHECK(std::abs(double(rt.squaredNorm()) - double(rho[1] * s)) <= tol * 10 * std::max(1.0, double(s)));
    }
  }
}

TEMPLATE_TEST_CASE("corrector is exact when rho'' > 0", "[loss]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-11;
  // A convex-in-s loss value triple (e.g. ρ = s + s²/4 at s): ρ' = 1 + s/2, ρ'' = 1/2.
  for (double scale : {0.2, 1.0, 3.0}) {
    const Vec3<T> r = randomVec<T, 3>(scale);
    const Mat<T, 3, 6> J = Mat<T, 3, 6>::Random();
    const T s = r.squaredNorm();
    const T rho[3] = {s + s * s / T(4), T(1) + s / T(2), T(0.5)};
    const Corrector<T> c(s, rho);
    CHECK_FALSE(c.isPlainScaling());
    Vec3<T> rt = r;
    Mat<T, 3, 6> Jt = J;
    c.correctJacobian(r, Jt);
    c.correctResidual(rt);
    const Mat<T, 6, 6> H_gn =
        J.transpose() * (rho[1] * Mat3<T>::Identity() + T(2) * rho[2] * r * r.transpose()) * J;
    CHECK(relErr((Jt.transpose() * Jt).eval(), H_gn) < tol);
    CHECK(relErr((Jt.transpose() * rt).eval(), (rho[1] * J.transpose() * r).eval()) < tol);
  }
  // s = 0 falls back to plain scaling
  const T rho0[3] = {T(0), T(1), T(0.5)};
  CHECK(Corrector<T>(T(0), rho0).isPlainScaling());
}

TEST_CASE("corrected gradient equals the numerical gradient of the robust cost", "[loss]") {
  // r(x) = r0 + A x: d/dx ½ρ(‖r(x)‖²) at 0 against J̃ᵀ r̃.
  for (const auto& loss : allLosses<double>()) {
    for (double scale : {0.3, 2.0, 10.0}) {
      const Vec3<double> r0 = randomVec<double, 3>(scale);
      const Mat<double, 3, 4> A = Mat<double, 3, 4>::Random();
      auto f = [&](const Eigen::Vector4d& x) {
        return Eigen::Matrix<double, 1, 1>(0.5 * loss.value((r0 + A * x).squaredNorm()));
      };
      const auto g_num = furrow::test::numericJacobian<double, 4>(f);
      double rho[3];
      loss.evaluate(r0.squaredNorm(), rho);
      const Corrector<double> c(r0.squaredNorm(), rho);
      Vec3<double> rt = r0;
      Mat<double, 3, 4> At = A;
      c.correctJacobian(r0, At);
      c.correctResidual(rt);
      CHECK(relErr((At.transpose() * rt).eval(), g_num.transpose().eval()) < 1e-7);
    }
  }
}
