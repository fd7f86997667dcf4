// Umeyama alignment (with and without scale) and the 4-DoF position+yaw alignment: recovery of
// known transforms (double to 1e-9, float), noisy residual RMS, and degenerate input reported.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/geometry/umeyama.hpp"
#include "furrow/lie/so3.hpp"
#include "numdiff.hpp"

using namespace furrow;
using furrow::geometry::AlignStatus;
using furrow::test::randomVec;
using furrow::test::relErr;

namespace {
template <typename T>
using Cloud = Eigen::Matrix<T, 3, Eigen::Dynamic>;

template <typename T>
Cloud<T> randomCloud(int n, double scale) {
  Cloud<T> c(3, n);
  for (int i = 0; i < n; ++i) c.col(i) = randomVec<T, 3>(scale);
  return c;
}
template <typename T>
Cloud<T> transform(const Cloud<T>& src, const Mat3<T>& R, const Vec3<T>& t, T s) {
  Cloud<T> d = (s * R) * src;
  d.colwise() += t;
  return d;
}
}  // namespace

TEMPLATE_TEST_CASE("umeyama recovers known rigid and similarity transforms", "[umeyama]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-4 : 1e-9;
  for (int trial = 0; trial < 20; ++trial) {
    const Mat3<T> R = SO3<T>::exp(randomVec<T, 3>(1.5)).matrix();
    const Vec3<T> t = randomVec<T, 3>(10.0);
    const T s = T(0.2 + 3.0 * (trial % 5) / 4.0);
    const int n = 3 + trial * 7;
    const Cloud<T> src = randomCloud<T>(n, 5.0);

    const auto rigid = geometry::umeyama<T>(src, transform<T>(src, R, t, T(1)), false);
    REQUIRE(rigid.ok());
    CHECK(relErr(rigid.R, R) < tol);
    CHECK(relErr(rigid.t, t) < tol);
    CHECK(rigid.scale == T(1));
    CHECK(double(rigid.rms) < tol * 10);
    CHECK(rigid.n == n);

    const auto sim = geometry::umeyama<T>(src, transform<T>(src, R, t, s), true);
    REQUIRE(sim.ok());
    CHECK(relErr(sim.R, R) < tol);
    CHECK(relErr(sim.t, t) < tol);
    CHECK(std::abs(double(sim.scale - s)) < tol * double(s));
    // Without scale on scaled data the result is still a proper rotation.
    const auto rigid_on_sim = geometry::umeyama<T>(src, transform<T>(src, R, t, s), false);
    REQUIRE(rigid_on_sim.ok());
    CHECK(std::abs(double(rigid_on_sim.R.determinant()) - 1.0) < tol * 10);
    if (std::abs(double(s) - 1.0) > 0.1) CHECK(double(rigid_on_sim.rms) > 1e-3);
  }
}

TEST_CASE("umeyama handles reflections, planar clouds and noise", "[umeyama]") {
  // A planar source: still determined (3 non-collinear points), det fix keeps R proper.
  Cloud<double> src(3, 4);
  src << 0, 1, 0, 1,  //
      0, 0, 1, 1,     //
      0, 0, 0, 0;
  const Mat3<double> R = SO3<double>::exp(Vec3<double>(0.3, -0.2, 2.0)).matrix();
  const Vec3<double> t(1, 2, 3);
  const auto a = geometry::umeyama<double>(src, transform<double>(src, R, t, 1.0), false);
  REQUIRE(a.ok());
  CHECK(relErr(a.R, R) < 1e-9);
  CHECK(a.R.determinant() == Approx(1.0));

  // Mirror image: the best proper rotation is not the reflection, residual stays non-zero.
  Cloud<double> mirrored = randomCloud<double>(10, 2.0);
  Cloud<double> dst = mirrored;
  dst.row(0) *= -1.0;
  const auto m = geometry::umeyama<double>(mirrored, dst, false);
  REQUIRE(m.ok());
  CHECK(m.R.determinant() == Approx(1.0));
  CHECK(m.rms > 0.1);

  // Noise: rms equals the noise level and the estimate is close.
  const int n = 2000;
  const Cloud<double> big = randomCloud<double>(n, 20.0);
  Cloud<double> noisy = transform<double>(big, R, t, 1.0);
  for (int i = 0; i < n; ++i) noisy.col(i) += randomVec<double, 3>(0.05);
  const auto b = geometry::umeyama<double>(big, noisy, false);
  REQUIRE(b.ok());
  CHECK(b.rms == Approx(0.05 * std::sqrt(3.0)).epsilon(0.05));
  CHECK(relErr(b.R, R) < 1e-3);
}

TEMPLATE_TEST_CASE("umeyama reports degenerate input", "[umeyama]", float, double) {
  using T = TestType;
  Cloud<T> two = randomCloud<T>(2, 1.0);
  auto r = geometry::umeyama<T>(two, two, false);
  CHECK(r.status == AlignStatus::kTooFewPoints);
  CHECK_FALSE(r.ok());
  CHECK(r.R == Mat3<T>::Identity());
  CHECK_FALSE(r.reason.empty());

  Cloud<T> line(3, 10);
  for (int i = 0; i < 10; ++i) line.col(i) = Vec3<T>(T(1), T(2), T(-1)) * T(i) + Vec3<T>(T(5), T(0), T(1));
  r = geometry::umeyama<T>(line, line, true);
  CHECK(r.status == AlignStatus::kDegenerate);
  CHECK(r.reason.find("collinear") != std::string::npos);

  Cloud<T> same(3, 5);
  same.colwise() = Vec3<T>(T(1), T(2), T(3));
  CHECK(geometry::umeyama<T>(same, same, false).status == AlignStatus::kDegenerate);

  Cloud<T> nan = randomCloud<T>(5, 1.0);
  Cloud<T> dst = nan;
  nan(1, 3) = std::numeric_limits<T>::quiet_NaN();
  CHECK(geometry::umeyama<T>(nan, dst, false).status == AlignStatus::kNonFinite);
  dst(0, 0) = std::numeric_limits<T>::infinity();
  CHECK(geometry::umeyama<T>(dst, dst, false).status == AlignStatus::kNonFinite);

  CHECK(geometry::umeyama<T>(randomCloud<T>(5, 1.0), randomCloud<T>(6, 1.0), false).status ==
        AlignStatus::kSizeMismatch);
}

TEMPLATE_TEST_CASE("position+yaw alignment: known yaw, straight line, degeneracy", "[umeyama]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-4 : 1e-9;
  const T yaw = T(-2.3);
  const Mat3<T> Rz = Eigen::AngleAxis<T>(yaw, Vec3<T>::UnitZ()).toRotationMatrix();
  const Vec3<T> t(T(-40), T(12), T(0.7));
  // A straight crop row, 30 m, with tiny height variation: full 3-D rotation ill posed, 4-DoF fine.
  Cloud<T> row(3, 20);
  for (int i = 0; i < 20; ++i) row.col(i) = Vec3<T>(T(1.5 * i), T(0.75 * i), T(0));
  const auto a = geometry::alignPositionYaw<T>(row, transform<T>(row, Rz, t, T(1)));
  REQUIRE(a.ok());
  CHECK(relErr(a.R, Rz) < tol);
  CHECK(relErr(a.t, t) < tol * 10);
  CHECK(double(a.rms) < tol * 10);
  CHECK(geometry::umeyama<T>(row, transform<T>(row, Rz, t, T(1)), false).status == AlignStatus::kDegenerate);

  // Generic 3-D cloud gives the same yaw as the full solution restricted to z-rotations.
  const Cloud<T> cloud = randomCloud<T>(30, 10.0);
  const auto b = geometry::alignPositionYaw<T>(cloud, transform<T>(cloud, Rz, t, T(1)));
  REQUIRE(b.ok());
  CHECK(relErr(b.R, Rz) < tol);

  // Yaw standard deviation: finite and shrinking with the horizontal extent.
  const T s_small = geometry::yawStdDev<T>(row, a, T(0.1));
  Cloud<T> long_row = row * T(10);
  const auto c = geometry::alignPositionYaw<T>(long_row, transform<T>(long_row, Rz, t, T(1)));
  const T s_long = geometry::yawStdDev<T>(long_row, c, T(0.1));
  CHECK(std::isfinite(double(s_small)));
  CHECK(double(s_long) == Approx(double(s_small) / 10).epsilon(1e-3));

  // All points on one vertical: refused.
  Cloud<T> vertical(3, 5);
  for (int i = 0; i < 5; ++i) vertical.col(i) = Vec3<T>(T(3), T(4), T(i));
  const auto v = geometry::alignPositionYaw<T>(vertical, vertical);
  CHECK(v.status == AlignStatus::kDegenerate);
  CHECK(v.reason.find("yaw") != std::string::npos);
  CHECK(geometry::alignPositionYaw<T>(Cloud<T>(3, 1), Cloud<T>(3, 1)).status == AlignStatus::kTooFewPoints);
}
