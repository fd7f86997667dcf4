// Noise models: Lᵀ L = Σ⁻¹ with L upper triangular, from covariance and information, diagonal
// and isotropic shortcuts, whitening, and rejection of non-finite / asymmetric / non-SPD input.
#include <catch2/catch.hpp>

#include "furrow/solver/noise.hpp"
#include "numdiff.hpp"

using namespace furrow;
using namespace furrow::solver;
using furrow::test::relErr;

namespace {
template <typename T, int N>
Mat<T, N, N> randomSpd(double cond) {
  const Mat<T, N, N> A = Mat<T, N, N>::Random();
  Eigen::HouseholderQR<Mat<T, N, N>> qr(A);
  const Mat<T, N, N> Q = qr.householderQ();
  Mat<T, N, 1> ev;
  for (int i = 0; i < N; ++i) ev[i] = T(std::pow(cond, double(i) / (N - 1)) * 0.01);
  return Q * ev.asDiagonal() * Q.transpose();
}
}  // namespace

TEMPLATE_TEST_CASE("square-root information from covariance and information", "[noise]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-3 : 1e-9;
  for (int trial = 0; trial < 10; ++trial) {
    const Mat6<T> cov = randomSpd<T, 6>(100.0);
    const auto g = Gaussian<T, 6>::fromCovariance(cov);
    const Mat6<T>& L = g.sqrtInformation();
    // upper triangular, positive diagonal, Lᵀ L = Σ⁻¹
    CHECK(L.template triangularView<Eigen::StrictlyLower>().toDenseMatrix().isZero(T(0)));
    CHECK((L.diagonal().array() > T(0)).all());
    const Mat6<T> info = cov.inverse();
    CHECK(relErr((L.transpose() * L).eval(), info) < tol);
    CHECK(relErr(g.covariance(), cov) < tol);
    // same L from the information matrix
    const auto g2 = Gaussian<T, 6>::fromInformation(info);
    CHECK(relErr(g2.sqrtInformation(), L) < tol);
    // whitening: ‖L r‖² = rᵀ Σ⁻¹ r
    const Vec6<T> r = Vec6<T>::Random();
    CHECK(std::abs(double(g.chi2(r)) - double(r.dot(info * r))) < tol * std::max(1.0, double(r.dot(info * r))));
  }
}

TEMPLATE_TEST_CASE("diagonal and isotropic noise", "[noise]", float, double) {
  using T = TestType;
  const auto g = Gaussian<T, 3>::fromSigmas(Vec3<T>(T(0.5), T(2), T(4)));
  CHECK(g.sqrtInformation() == Vec3<T>(T(2), T(0.5), T(0.25)).asDiagonal().toDenseMatrix());
  CHECK(g.whiten(Vec3<T>(T(1), T(1), T(1))) == Vec3<T>(T(2), T(0.5), T(0.25)));
  const auto iso = Gaussian<T, 2>::isotropic(T(0.25));
  CHECK(iso.sqrtInformation() == (Mat<T, 2, 2>::Identity() * T(4)).eval());
  CHECK(Gaussian<T, 4>::unit().sqrtInformation() == Mat<T, 4, 4>::Identity());
  const Mat3<T> Lu = (Mat3<T>() << T(2), T(1), T(0), T(0), T(3), T(1), T(0), T(0), T(1)).finished();
  CHECK(Gaussian<T, 3>::fromSqrtInformation(Lu).information() == (Lu.transpose() * Lu).eval());
}

TEST_CASE("noise models reject bad input", "[noise]") {
  using M = Mat3<double>;
  using G3 = Gaussian<double, 3>;
  M nan = M::Identity();
  nan(0, 1) = nan(1, 0) = std::nan("");
  CHECK_THROWS_AS(G3::fromCovariance(nan), InvalidInput);
  M inf = M::Identity();
  inf(2, 2) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(G3::fromInformation(inf), InvalidInput);
  M asym = M::Identity();
  asym(0, 1) = 0.5;
  CHECK_THROWS_AS(G3::fromCovariance(asym), InvalidInput);
  M indefinite = M::Identity();
  indefinite(1, 1) = -1;
  CHECK_THROWS_AS(G3::fromCovariance(indefinite), NotPositiveDefinite);
  CHECK_THROWS_AS(G3::fromInformation(indefinite), NotPositiveDefinite);
  M singular = M::Zero();
  singular(0, 0) = 1;
  CHECK_THROWS_AS(G3::fromCovariance(singular), NotPositiveDefinite);
  CHECK_THROWS_AS(G3::fromSigmas(Vec3<double>(1, 0, 1)), NotPositiveDefinite);
  CHECK_THROWS_AS(G3::fromSigmas(Vec3<double>(1, -1, 1)), NotPositiveDefinite);
  CHECK_THROWS_AS(G3::isotropic(std::nan("")), NotPositiveDefinite);
  M lower = M::Identity();
  lower(2, 0) = 1;
  CHECK_THROWS_AS(G3::fromSqrtInformation(lower), InvalidInput);
  // the error message says what is wrong
  try {
    G3::fromCovariance(indefinite);
    FAIL("no throw");
  } catch (const NotPositiveDefinite& e) {
    CHECK(std::string(e.what()).find("not positive definite") != std::string::npos);
  }
}
