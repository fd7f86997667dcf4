// Stereo and monocular reprojection residuals: value against the model, Jacobians against
// central differences through the pose ⊕ (float and double; random poses, identity, small
// angles, near π; points near the optical axis, generic, far, just above the minimum depth),
// cost functor == typed API bit for bit, nullptr Jacobian handling, points behind / too close,
// bad input at construction.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/residuals/reprojection.hpp"
#include "lie_samples.hpp"

using namespace furrow;
using furrow::camera::StereoPinhole;
using furrow::residuals::MonoReprojection;
using furrow::residuals::StereoReprojection;
using namespace furrow::test;

namespace {

// Camera → body extrinsics: identity and a forward-looking camera (z_C = x_B) with an offset.
template <typename T>
std::vector<SE3<T>> testExtrinsics() {
  Mat3<T> R_B_C;
  R_B_C << T(0), T(0), T(1), T(-1), T(0), T(0), T(0), T(-1), T(0);
  const SE3<T> fwd(SO3<T>::fromMatrix(R_B_C), Vec3<T>(T(0.2), T(0.06), T(0.35)));
  const SE3<T> tilted = fwd * SE3<T>(SO3<T>::exp(Vec3<T>(T(-0.25), T(0.02), T(0.01))), Vec3<T>::Zero());
  return {SE3<T>::identity(), fwd, tilted};
}

template <typename T>
std::vector<Vec3<T>> testCameraPoints(T min_depth) {
  return {
      Vec3<T>(T(0), T(0), T(3)),
      Vec3<T>(T(1e-5), T(-1e-5), T(2)),
      Vec3<T>(T(0.7), T(-0.4), T(5)),
      Vec3<T>(T(-2), T(1), T(4)),
      Vec3<T>(T(30), T(-6), T(180)),
      Vec3<T>(T(0.003), T(-0.002), min_depth * T(1.1)),
  };
}

template <typename T>
T pxNoise(int k) {
  return T(0.3) * T((k % 5) - 2);
}

}  // namespace

TEMPLATE_TEST_CASE("Stereo and mono reprojection: value and Jacobians", "[reprojection][jacobian]", float, double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  const double vtol = std::is_same_v<T, float> ? 1e-3 : 1e-8;
  int k = 0;
  for (const SE3<T>& T_B_C : testExtrinsics<T>()) {
    for (const SE3<T>& T_W_B : testPoses<T>(12, 10.0)) {
      for (const Vec3<T>& p_C : testCameraPoints<T>(cam.min_depth_m())) {
        ++k;
        const Vec3<T> p_W = T_W_B * (T_B_C * p_C);
        // Pose and point as the solver stores them (the residual sees fromData of the storage).
        const Vec3<T> uvr_true = cam.project(p_C);
        const Vec3<T> obs = uvr_true + Vec3<T>(pxNoise<T>(k), pxNoise<T>(k + 1), pxNoise<T>(k + 2));
        const StereoReprojection<T> f(cam, T_B_C, obs);
        const MonoReprojection<T> fm(cam, T_B_C, obs.template head<2>());
        INFO("case " << k << " p_C = " << p_C.transpose());

        typename StereoReprojection<T>::PoseJacobian Jp;
        typename StereoReprojection<T>::PointJacobian Jx;
        const auto r = f(T_W_B, p_W, &Jp, &Jx);
        REQUIRE(r.has_value());
        // observed - predicted, predicted = projection of the point through the chain
        const Vec3<T> pred = cam.project((T_B_C.inverse() * (T_W_B.inverse() * p_W)).eval());
        CHECK(relErr(*r, (obs - pred).eval()) < vtol * std::max(1.0, double(obs.norm())));
        CHECK(relErr(*r, (obs - uvr_true).eval()) < (std::is_same_v<T, float> ? 5e-2 : 1e-6));
        // no Jacobian requested: same residual
        CHECK(*f(T_W_B, p_W) == *r);

        auto g_pose = [&](const Vec6<T>& d) { return *f(T_W_B.plus(d), p_W); };
        auto g_point = [&](const Vec3<T>& d) { return *f(T_W_B, Vec3<T>(p_W + d)); };
        // keep the step well below the depth for the point at the minimum depth
        const T h = std::min(furrow::test::defaultStep<T>(), T(0.02) * p_C.z());
        CHECK(relErr(Jp, numericJacobian<T, 6>(g_pose, h)) < jacTol<T>());
        CHECK(relErr(Jx, numericJacobian<T, 3>(g_point, h)) < jacTol<T>());

        typename MonoReprojection<T>::PoseJacobian Jpm;
        typename MonoReprojection<T>::PointJacobian Jxm;
        const auto rm = fm(T_W_B, p_W, &Jpm, &Jxm);
        REQUIRE(rm.has_value());
        CHECK(*rm == r->template head<2>());  // same kernel: the left rows are identical
        CHECK(Jpm == Jp.template topRows<2>());
        CHECK(Jxm == Jx.template topRows<2>());
        auto gm_pose = [&](const Vec6<T>& d) { return *fm(T_W_B.plus(d), p_W); };
        auto gm_point = [&](const Vec3<T>& d) { return *fm(T_W_B, Vec3<T>(p_W + d)); };
        CHECK(relErr(Jpm, numericJacobian<T, 6>(gm_pose, h)) < jacTol<T>());
        CHECK(relErr(Jxm, numericJacobian<T, 3>(gm_point, h)) < jacTol<T>());
      }
    }
  }
}

TEMPLATE_TEST_CASE("Reprojection Jacobian structure", "[reprojection][jacobian]", float, double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-11;
  for (const SE3<T>& T_B_C : testExtrinsics<T>()) {
    for (const SE3<T>& T_W_B : testPoses<T>(12, 10.0)) {
      const Vec3<T> p_W = T_W_B * (T_B_C * Vec3<T>(T(0.5), T(0.2), T(6)));
      const StereoReprojection<T> f(cam, T_B_C, Vec3<T>(T(300), T(200), T(290)));
      typename StereoReprojection<T>::PoseJacobian Jp;
      typename StereoReprojection<T>::PointJacobian Jx;
      REQUIRE(f(T_W_B, p_W, &Jp, &Jx).has_value());
      // moving the point by R δ equals moving the body by -δ: d r/dδt = -d r/dp_W · R_W_B
      const Mat3<T> lhs = Jp.template rightCols<3>();
      const Mat3<T> rhs = -Jx * T_W_B.rotationMatrix();
      CHECK(relErr(lhs, rhs) < tol * std::max(1.0, double(lhs.cwiseAbs().maxCoeff())));
      // a rotation of the body about the line through the point leaves the residual unchanged
      const Vec3<T> p_B = T_W_B.inverse() * p_W;
      const Vec3<T> null_dir = Jp.template leftCols<3>() * p_B.normalized();
      CHECK(double(null_dir.norm()) < tol * 10 * double(Jp.cwiseAbs().maxCoeff()));
    }
  }
}

TEMPLATE_TEST_CASE("Reprojection cost functor equals the typed API", "[reprojection][functor]", float, double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  const SE3<T> T_B_C = testExtrinsics<T>()[2];
  for (const SE3<T>& pose : testPoses<T>(12, 10.0)) {
    T pose_buf[7];
    pose.toData(pose_buf);
    const SE3<T> T_W_B = SE3<T>::fromData(pose_buf);  // what evaluate sees
    const Vec3<T> p_W = T_W_B * (T_B_C * Vec3<T>(T(-0.4), T(0.3), T(7)));
    const T point_buf[3] = {p_W.x(), p_W.y(), p_W.z()};
    const T* params[2] = {pose_buf, point_buf};
    {
      const StereoReprojection<T> f(cam, T_B_C, Vec3<T>(T(310), T(180), T(300)));
      static_assert(solver::CostFunctor<StereoReprojection<T>>);
      typename StereoReprojection<T>::PoseJacobian Jp;
      typename StereoReprojection<T>::PointJacobian Jx;
      const auto r = f(T_W_B, p_W, &Jp, &Jx);
      REQUIRE(r.has_value());
      T res[3], jp[18], jx[9];
      T* jacs[2] = {jp, jx};
      REQUIRE(f.evaluate(params, res, jacs));
      CHECK(Eigen::Map<Vec3<T>>(res) == *r);
      CHECK(Eigen::Map<Mat<T, 3, 6>>(jp) == Jp);  // column-major, 3 x 6
      CHECK(Eigen::Map<Mat<T, 3, 3>>(jx) == Jx);
      CHECK(jp[3] == Jp(0, 1));
      // jacobians == nullptr
      T res2[3];
      REQUIRE(f.evaluate(params, res2, nullptr));
      CHECK(Eigen::Map<Vec3<T>>(res2) == *r);
      // per-block nullptr
      T jp2[18], jx2[9];
      T* only_pose[2] = {jp2, nullptr};
      REQUIRE(f.evaluate(params, res2, only_pose));
      CHECK(Eigen::Map<Mat<T, 3, 6>>(jp2) == Jp);
      T* only_point[2] = {nullptr, jx2};
      REQUIRE(f.evaluate(params, res2, only_point));
      CHECK(Eigen::Map<Mat<T, 3, 3>>(jx2) == Jx);
      T* none[2] = {nullptr, nullptr};
      REQUIRE(f.evaluate(params, res2, none));
      CHECK(Eigen::Map<Vec3<T>>(res2) == *r);
    }
    {
      const MonoReprojection<T> f(cam, T_B_C, Vec2<T>(T(310), T(180)));
      typename MonoReprojection<T>::PoseJacobian Jp;
      typename MonoReprojection<T>::PointJacobian Jx;
      const auto r = f(T_W_B, p_W, &Jp, &Jx);
      REQUIRE(r.has_value());
      T res[2], jp[12], jx[6];
      T* jacs[2] = {jp, jx};
      REQUIRE(f.evaluate(params, res, jacs));
      CHECK(Eigen::Map<Vec2<T>>(res) == *r);
      CHECK(Eigen::Map<Mat<T, 2, 6>>(jp) == Jp);
      CHECK(Eigen::Map<Mat<T, 2, 3>>(jx) == Jx);
      T jx2[6];
      T* only_point[2] = {nullptr, jx2};
      REQUIRE(f.evaluate(params, res, only_point));
      CHECK(Eigen::Map<Mat<T, 2, 3>>(jx2) == Jx);
      REQUIRE(f.evaluate(params, res, nullptr));
      CHECK(Eigen::Map<Vec2<T>>(res) == *r);
    }
  }
}

TEMPLATE_TEST_CASE("Reprojection refuses points behind or too close to the camera", "[reprojection]", float,
                   double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  // Identity pose and extrinsic: p_C == p_W exactly, so the depth test sees the exact value.
  const SE3<T> I = SE3<T>::identity();
  const StereoReprojection<T> f(cam, I, Vec3<T>(T(340), T(200), T(330)));
  const MonoReprojection<T> fm(cam, I, Vec2<T>(T(340), T(200)));
  const T zmin = cam.min_depth_m();
  const T nan = std::numeric_limits<T>::quiet_NaN();
  for (const Vec3<T>& p : {Vec3<T>(T(0), T(0), T(-2)), Vec3<T>(T(1), T(0.5), T(-0.01)), Vec3<T>(T(0), T(0), T(0)),
                           Vec3<T>(T(0.01), T(0), zmin), Vec3<T>(T(0), nan, T(3)), Vec3<T>(T(0), T(0), nan)}) {
    INFO("p = " << p.transpose());
    typename StereoReprojection<T>::PoseJacobian Jp = StereoReprojection<T>::PoseJacobian::Constant(T(7));
    CHECK_FALSE(f(I, p, &Jp).has_value());
    CHECK(Jp == StereoReprojection<T>::PoseJacobian::Constant(T(7)));  // untouched
    CHECK_FALSE(fm(I, p).has_value());
    T pose_buf[7];
    I.toData(pose_buf);
    const T point_buf[3] = {p.x(), p.y(), p.z()};
    const T* params[2] = {pose_buf, point_buf};
    T res[3] = {T(1), T(2), T(3)};
    T jp[18];
    T* jacs[2] = {jp, nullptr};
    CHECK_FALSE(f.evaluate(params, res, jacs));
    CHECK(res[0] == T(1));
    CHECK_FALSE(fm.evaluate(params, res, nullptr));
  }
  // A body rotated by π about its y axis looks backwards: a point in front of the world origin
  // camera is now behind it.
  const SE3<T> turned(SO3<T>::exp(Vec3<T>(T(0), T(M_PI), T(0))), Vec3<T>::Zero());
  CHECK(f(I, Vec3<T>(T(0), T(0), T(4))).has_value());
  CHECK_FALSE(f(turned, Vec3<T>(T(0), T(0), T(4))).has_value());
  // Just above the minimum depth: valid, finite Jacobians.
  typename StereoReprojection<T>::PoseJacobian Jp;
  typename StereoReprojection<T>::PointJacobian Jx;
  const auto r = f(I, Vec3<T>(T(0), T(0), zmin * T(1.001)), &Jp, &Jx);
  REQUIRE(r.has_value());
  CHECK(Jp.allFinite());
  CHECK(Jx.allFinite());
}

TEMPLATE_TEST_CASE("Reprojection rejects bad input at construction", "[reprojection]", float, double) {
  using T = TestType;
  const auto cam = StereoPinhole<T>::rosario();
  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  const SE3<T> I = SE3<T>::identity();
  CHECK_THROWS_AS(StereoReprojection<T>(cam, I, Vec3<T>(T(1), nan, T(1))), InvalidInput);
  CHECK_THROWS_AS(StereoReprojection<T>(cam, I, Vec3<T>(T(1), T(1), inf)), InvalidInput);
  CHECK_THROWS_AS(MonoReprojection<T>(cam, I, Vec2<T>(nan, T(1))), InvalidInput);
  const SE3<T> bad_t(SO3<T>::identity(), Vec3<T>(T(0), inf, T(0)));
  CHECK_THROWS_AS(StereoReprojection<T>(cam, bad_t, Vec3<T>(T(1), T(1), T(1))), InvalidInput);
  CHECK_THROWS_AS(MonoReprojection<T>(cam, bad_t, Vec2<T>(T(1), T(1))), InvalidInput);
  const SE3<T> bad_q(Eigen::Quaternion<T>(nan, T(0), T(0), T(0)), Vec3<T>::Zero());
  CHECK_THROWS_AS(StereoReprojection<T>(cam, bad_q, Vec3<T>(T(1), T(1), T(1))), InvalidInput);
  const SE3<T> zero_q(Eigen::Quaternion<T>(T(0), T(0), T(0), T(0)), Vec3<T>::Zero());
  CHECK_THROWS_AS(MonoReprojection<T>(cam, zero_q, Vec2<T>(T(1), T(1))), InvalidInput);
  CHECK_NOTHROW(StereoReprojection<T>(cam, I, Vec3<T>(T(-50), T(1000), T(-80))));  // outside the image is fine
}

TEMPLATE_TEST_CASE("Reprojection Jacobians drive Gauss-Newton to the true pose and point", "[reprojection][solve]",
                   float, double) {
  using T = TestType;
  // Stereo-only pose estimation from 30 known landmarks (noise-free), starting 0.2 rad and 0.5 m
  // off; then triangulation of one landmark from 4 known poses starting 1 m off.
  const auto cam = StereoPinhole<T>::rosario();
  const SE3<T> T_B_C = testExtrinsics<T>()[1];
  const SE3<T> X_true(SO3<T>::exp(Vec3<T>(T(0.01), T(0.02), T(0.8))), Vec3<T>(T(5), T(-3), T(0.4)));
  std::vector<Vec3<T>> lms;
  std::vector<StereoReprojection<T>> fs;
  for (int i = 0; i < 30; ++i) {
    const Vec3<T> p_C(T(0.15) * T(i % 6 - 3), T(0.1) * T(i % 5 - 2), T(3) + T(0.4) * T(i));
    lms.push_back(X_true * (T_B_C * p_C));
    fs.emplace_back(cam, T_B_C, cam.project(p_C));
  }
  SE3<T> X = X_true.plus((Vec6<T>() << T(0.1), T(-0.05), T(0.15), T(0.3), T(-0.2), T(0.3)).finished());
  for (int it = 0; it < 15; ++it) {
    Mat6<T> H = Mat6<T>::Zero();
    Vec6<T> g = Vec6<T>::Zero();
    for (std::size_t k = 0; k < fs.size(); ++k) {
      Mat<T, 3, 6> J;
      const auto r = fs[k](X, lms[k], &J);
      REQUIRE(r.has_value());
      H += J.transpose() * J;
      g += J.transpose() * *r;
    }
    X = X.plus(Vec6<T>(-H.ldlt().solve(g)));
  }
  CHECK(double(X.minus(X_true).norm()) < (std::is_same_v<T, float> ? 1e-3 : 1e-9));

  const Vec3<T> p_true = X_true * (T_B_C * Vec3<T>(T(0.4), T(-0.2), T(8)));
  std::vector<SE3<T>> poses;
  std::vector<StereoReprojection<T>> obs;
  for (int k = 0; k < 4; ++k) {
    poses.push_back(X_true.plus((Vec6<T>() << T(0), T(0), T(0.02) * T(k), T(0.5) * T(k), T(0), T(0)).finished()));
    obs.emplace_back(cam, T_B_C, cam.project((T_B_C.inverse() * (poses.back().inverse() * p_true)).eval()));
  }
  Vec3<T> p = p_true + Vec3<T>(T(0.6), T(-0.5), T(0.6));
  for (int it = 0; it < 15; ++it) {
    Mat3<T> H = Mat3<T>::Zero();
    Vec3<T> g = Vec3<T>::Zero();
    for (std::size_t k = 0; k < obs.size(); ++k) {
      Mat3<T> J;
      const auto r = obs[k](poses[k], p, nullptr, &J);
      REQUIRE(r.has_value());
      H += J.transpose() * J;
      g += J.transpose() * *r;
    }
    p -= H.ldlt().solve(g);
  }
  CHECK(double((p - p_true).norm()) < (std::is_same_v<T, float> ? 1e-3 : 1e-9));
}
