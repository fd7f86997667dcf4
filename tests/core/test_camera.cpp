// Rectified stereo pinhole camera: parameter validation, projection / back-projection round
// trips, projection and back-projection Jacobians against central differences (float and
// double; near the optical axis, generic, far away, just above the minimum depth), validity.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/camera/stereo_pinhole.hpp"
#include "numdiff.hpp"

using namespace furrow;
using furrow::camera::StereoPinhole;
using namespace furrow::test;

namespace {

template <typename T>
std::vector<Vec3<T>> testPoints(T min_depth) {
  return {
      Vec3<T>(T(0), T(0), T(2)),              // on the optical axis
      Vec3<T>(T(1e-5), T(-2e-5), T(3)),       // next to it
      Vec3<T>(T(0.4), T(-0.3), T(4)),         // generic
      Vec3<T>(T(-1.5), T(0.8), T(2.5)),       // off-centre
      Vec3<T>(T(25), T(-4), T(150)),          // far away
      Vec3<T>(T(0.01), T(0.02), min_depth * T(1.05)),  // just above the minimum depth
  };
}

}  // namespace

TEMPLATE_TEST_CASE("StereoPinhole parameters and validation", "[camera]", float, double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  CHECK(cam.width_px() == 672);
  CHECK(cam.height_px() == 376);
  CHECK(cam.fx() == T(347.6564));
  CHECK(cam.fy() == T(347.6564));
  CHECK(cam.cx() == T(339.3758));
  CHECK(cam.cy() == T(198.5897));
  CHECK(std::abs(double(cam.bf()) - 41.2733) < 1e-4);
  CHECK(std::abs(double(cam.baseline_m()) - 41.2733 / 347.6564) < 1e-6);

  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  using C = StereoPinhole<T>;
  CHECK_THROWS_AS(C(T(0), T(300), T(320), T(240), T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(-300), T(300), T(320), T(240), T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(0), T(320), T(240), T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(nan, T(300), T(320), T(240), T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(inf, T(300), T(320), T(240), T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), nan, T(240), T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), inf, T(0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), T(0), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), T(-0.1), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), nan, 640, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), T(0.1), 0, 480), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), T(0.1), 640, -1), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), T(0.1), 640, 480, T(0)), InvalidInput);
  CHECK_THROWS_AS(C(T(300), T(300), T(320), T(240), T(0.1), 640, 480, nan), InvalidInput);
  CHECK_THROWS_AS(C::fromBf(T(300), T(300), T(320), T(240), T(-30), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C::fromBf(T(0), T(300), T(320), T(240), T(30), 640, 480), InvalidInput);
  CHECK_THROWS_AS(C::fromBf(T(300), T(300), T(320), T(240), nan, 640, 480), InvalidInput);
  CHECK_NOTHROW(C(T(300), T(310), T(-5), T(1000), T(0.5), 1, 1));

  const auto camd = cam.template cast<double>();
  CHECK(camd.fx() == double(cam.fx()));
  CHECK(camd.bf() == Approx(double(cam.bf())).epsilon(1e-6));
}

TEMPLATE_TEST_CASE("StereoPinhole projection, back-projection and their Jacobians", "[camera][jacobian]", float,
                   double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  const double tol = std::is_same_v<T, float> ? 2e-5 : 1e-12;
  for (const Vec3<T>& p : testPoints<T>(cam.min_depth_m())) {
    INFO("p_C = " << p.transpose());
    Mat3<T> J;
    const Vec3<T> uvr = cam.project(p, &J);
    // the model itself
    CHECK(relErr(uvr, Vec3<T>(cam.fx() * p.x() / p.z() + cam.cx(), cam.fy() * p.y() / p.z() + cam.cy(),
                              cam.fx() * p.x() / p.z() + cam.cx() - cam.bf() / p.z())) < tol);
    CHECK(cam.project(p) == uvr);  // no Jacobian requested: same numbers
    // disparity is bf / z
    CHECK(std::abs(double(uvr.x() - uvr.z()) - double(cam.bf() / p.z())) < tol * 100 * std::max(1.0, double(uvr.x())));
    // Jacobian against central differences
    auto g = [&](const Vec3<T>& d) { return cam.project(Vec3<T>(p + d)); };
    const T h = std::min(furrow::test::defaultStep<T>(), T(0.01) * p.z());
    CHECK(relErr(J, numericJacobian<T, 3>(g, h)) < jacTol<T>());
    // left projection = first two rows
    Mat<T, 2, 3> JL;
    const Vec2<T> uv = cam.projectLeft(p, &JL);
    CHECK(uv == uvr.template head<2>());
    CHECK(JL == J.template topRows<2>());
    // back-projection round trip and its Jacobian
    Mat3<T> Jb;
    const auto back = cam.backProject(uvr.x(), uvr.y(), uvr.x() - uvr.z(), &Jb);
    REQUIRE(back.has_value());
    const double rt_tol = std::is_same_v<T, float> ? 1e-4 : 1e-9;
    CHECK((*back - p).norm() / p.norm() < rt_tol * (p.z() > T(100) ? 50 : 1));
    CHECK(cam.backProject(uvr.x(), uvr.y(), uvr.x() - uvr.z()) == back);
    CHECK(cam.backProjectStereo(uvr).has_value());
    const T disp = uvr.x() - uvr.z();
    auto gb = [&](const Vec3<T>& d) {
      return *cam.backProject(uvr.x() + d.x(), uvr.y() + d.y(), disp + d.z());
    };
    const T hb = std::min(T(std::is_same_v<T, float> ? 1e-2 : 1e-5), T(0.01) * disp);
    CHECK(relErr(Jb, numericJacobian<T, 3>(gb, hb)) < jacTol<T>());
    // the back-projection Jacobian inverts the projection Jacobian on (u, v, d)
    Mat3<T> Juvd = J;
    Juvd.row(2) = J.row(0) - J.row(2);
    CHECK(relErr((Juvd * Jb).eval(), Mat3<T>::Identity().eval()) < (std::is_same_v<T, float> ? 1e-3 : 1e-8));
    // bearing is the direction of p
    CHECK((cam.bearing(uv.x(), uv.y()) - p.normalized()).norm() < T(std::is_same_v<T, float> ? 1e-5 : 1e-10));
  }
}

TEMPLATE_TEST_CASE("StereoPinhole validity: depth, image bounds, disparity", "[camera]", float, double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  const T zmin = cam.min_depth_m();
  CHECK_FALSE(cam.isDepthValid(zmin));  // documented: strictly greater than the minimum
  CHECK(cam.isDepthValid(zmin * T(1.0001)));
  CHECK_FALSE(cam.isDepthValid(T(-1)));
  CHECK_FALSE(cam.isDepthValid(std::numeric_limits<T>::quiet_NaN()));
  CHECK_FALSE(cam.isDepthValid(std::numeric_limits<T>::infinity()));

  CHECK(cam.isInImage(T(-0.5), T(-0.5)));
  CHECK_FALSE(cam.isInImage(T(-0.51), T(10)));
  CHECK(cam.isInImage(T(671.49), T(375.49)));
  CHECK_FALSE(cam.isInImage(T(671.5), T(10)));
  CHECK_FALSE(cam.isInImage(T(10), T(375.5)));
  CHECK_FALSE(cam.isInImage(T(5), T(100), T(10)));
  CHECK(cam.isInImage(T(10), T(100), T(10)));

  CHECK(cam.projectIfVisible(Vec3<T>(T(0), T(0), T(3))).has_value());
  CHECK_FALSE(cam.projectIfVisible(Vec3<T>(T(0), T(0), T(-3))).has_value());  // behind
  CHECK_FALSE(cam.projectIfVisible(Vec3<T>(T(0), T(0), zmin)).has_value());   // at min depth
  CHECK_FALSE(cam.projectIfVisible(Vec3<T>(T(0), T(0), T(0))).has_value());
  CHECK_FALSE(cam.projectIfVisible(Vec3<T>(T(0), std::numeric_limits<T>::quiet_NaN(), T(3))).has_value());
  CHECK_FALSE(cam.projectIfVisible(Vec3<T>(T(100), T(0), T(3))).has_value());  // far right of the image
  // Near the left edge at short range: the left pixel is inside but the right one is not.
  {
    const T z = T(0.5);
    const T u_target = T(5);
    const Vec3<T> p((u_target - cam.cx()) * z / cam.fx(), T(0), z);
    const Vec3<T> uvr = cam.project(p);
    REQUIRE(cam.isInImage(uvr.x(), uvr.y()));
    REQUIRE_FALSE(cam.isInImage(uvr.z(), uvr.y()));
    CHECK_FALSE(cam.projectIfVisible(p).has_value());
  }

  CHECK_FALSE(cam.backProject(T(300), T(200), T(0)).has_value());
  CHECK_FALSE(cam.backProject(T(300), T(200), T(-2)).has_value());
  CHECK_FALSE(cam.backProject(T(300), T(200), std::numeric_limits<T>::quiet_NaN()).has_value());
  CHECK_FALSE(cam.backProject(std::numeric_limits<T>::infinity(), T(200), T(5)).has_value());
  // disparity so large that depth <= min depth
  CHECK_FALSE(cam.backProject(T(300), T(200), cam.bf() / zmin).has_value());
  CHECK(cam.backProject(T(300), T(200), cam.bf() / (zmin * T(1.01))).has_value());
  // a Jacobian output is not touched on failure
  Mat3<T> J = Mat3<T>::Constant(T(7));
  CHECK_FALSE(cam.backProject(T(300), T(200), T(0), &J).has_value());
  CHECK(J == Mat3<T>::Constant(T(7)));
}
