// Inertial residual (Forster eq. 45) and bias random-walk residual: analytic Jacobians of every
// block against central differences through the solver's ⊕ (float and double; random states,
// identity, small angles, relative rotations close to π), the cost-functor API against the typed
// API, the information matrix, and bad input.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "furrow/residuals/bias_random_walk.hpp"
#include "furrow/residuals/inertial.hpp"
#include "numdiff.hpp"

using namespace furrow;
using furrow::imu::ImuNoise;
using furrow::imu::ImuPreintegration;
using furrow::imu::ImuSample;
using furrow::residuals::BiasRandomWalkResidual;
using furrow::residuals::InertialResidual;
using namespace furrow::test;

namespace {

constexpr TimeNs kPeriod = 5'000'000;  // 200 Hz

// 0.5 s of IMU readings with a body rotation of `angle` rad about a fixed axis (plus wobble).
template <typename T>
ImuPreintegration<T> makePreintegration(double angle, const Vec3<T>& bg, const Vec3<T>& ba) {
  std::vector<ImuSample<T>> s;
  const Vec3<double> axis = Vec3<double>(0.48, -0.6, 0.64).normalized();
  for (int k = 0; k <= 100; ++k) {
    const double t = k * kPeriod * 1e-9;
    ImuSample<double> x;
    x.t_ns = k * kPeriod;
    x.gyro = axis * (angle / 0.5) + 0.05 * Vec3<double>(std::sin(7 * t), std::cos(5 * t), 0.0) * (angle > 0 ? 1 : 0);
    x.accel = Vec3<double>(0.5 * std::sin(3 * t), -0.3, 9.81 + 0.2 * std::cos(2 * t));
    s.push_back(x.cast<T>());
  }
  return ImuPreintegration<T>::fromSamples(s, 0, 500'000'000, ImuNoise<T>::euroc(), bg, ba);
}

template <typename T>
struct Point {
  SE3<T> pose_i, pose_j;
  Vec3<T> v_i, v_j, bg_i, ba_i;
};

template <typename T>
SE3<T> randomPose(double angle_scale) {
  return SE3<T>(SO3<T>::exp(randomVec<T, 3>(angle_scale)), randomVec<T, 3>(3.0));
}

// Checks all six analytic Jacobians (typed and cost-functor APIs) against central differences.
template <typename T>
void checkJacobians(const InertialResidual<T>& res, const Point<T>& x) {
  using R = InertialResidual<T>;
  typename R::Mat96 Jpi, Jpj;
  typename R::Mat93 Jvi, Jbg, Jba, Jvj;
  Vec9<T> r0;
  REQUIRE(res.evaluate(x.pose_i, x.v_i, x.bg_i, x.ba_i, x.pose_j, x.v_j, &r0, &Jpi, &Jvi, &Jbg, &Jba, &Jpj, &Jvj));
  INFO("|r_R| = " << r0.template head<3>().norm());
  auto eval = [&](const Point<T>& p) {
    Vec9<T> r;
    res.evaluate(p.pose_i, p.v_i, p.bg_i, p.ba_i, p.pose_j, p.v_j, &r);
    return r;
  };
  auto g_pose_i = [&](const Vec6<T>& d) { Point<T> p = x; p.pose_i = x.pose_i.plus(d); return eval(p); };
  auto g_pose_j = [&](const Vec6<T>& d) { Point<T> p = x; p.pose_j = x.pose_j.plus(d); return eval(p); };
  auto g_v_i = [&](const Vec3<T>& d) { Point<T> p = x; p.v_i += d; return eval(p); };
  auto g_v_j = [&](const Vec3<T>& d) { Point<T> p = x; p.v_j += d; return eval(p); };
  auto g_bg = [&](const Vec3<T>& d) { Point<T> p = x; p.bg_i += d; return eval(p); };
  auto g_ba = [&](const Vec3<T>& d) { Point<T> p = x; p.ba_i += d; return eval(p); };
  // Relative to max(1, |J|); the bias Jacobians are large (∂Δv/∂b_a ≈ Δt), rotation ones O(1).
  CHECK(relErr(Jpi, numericJacobian<T, 6>(g_pose_i)) < jacTol<T>());
  CHECK(relErr(Jpj, numericJacobian<T, 6>(g_pose_j)) < jacTol<T>());
  CHECK(relErr(Jvi, numericJacobian<T, 3>(g_v_i)) < jacTol<T>());
  CHECK(relErr(Jvj, numericJacobian<T, 3>(g_v_j)) < jacTol<T>());
  CHECK(relErr(Jbg, numericJacobian<T, 3>(g_bg)) < jacTol<T>());
  CHECK(relErr(Jba, numericJacobian<T, 3>(g_ba)) < jacTol<T>());

  // Cost-functor API: same residual and Jacobians (column-major), any subset of Jacobians.
  T pi[7], pj[7];
  x.pose_i.toData(pi);
  x.pose_j.toData(pj);
  const T* params[6] = {pi, x.v_i.data(), x.bg_i.data(), x.ba_i.data(), pj, x.v_j.data()};
  T r[9], j0[54], j1[27], j2[27], j3[27], j4[54], j5[27];
  T* jac[6] = {j0, j1, j2, j3, j4, j5};
  REQUIRE(res.evaluate(params, r, jac));
  CHECK(relErr(Eigen::Map<Vec9<T>>(r), r0) < 1e-6);
  CHECK(relErr(Eigen::Map<typename R::Mat96>(j0), Jpi) < 1e-5);
  CHECK(relErr(Eigen::Map<typename R::Mat93>(j1), Jvi) < 1e-5);
  CHECK(relErr(Eigen::Map<typename R::Mat93>(j2), Jbg) < 1e-5);
  CHECK(relErr(Eigen::Map<typename R::Mat93>(j3), Jba) < 1e-5);
  CHECK(relErr(Eigen::Map<typename R::Mat96>(j4), Jpj) < 1e-5);
  CHECK(relErr(Eigen::Map<typename R::Mat93>(j5), Jvj) < 1e-5);
  T* some[6] = {nullptr, j1, nullptr, nullptr, j4, nullptr};
  REQUIRE(res.evaluate(params, r, some));
  CHECK(relErr(Eigen::Map<typename R::Mat96>(j4), Jpj) < 1e-5);
  REQUIRE(res.evaluate(params, r, nullptr));
  CHECK(relErr(Eigen::Map<Vec9<T>>(r), r0) < 1e-6);
}

}  // namespace

TEMPLATE_TEST_CASE("Inertial residual Jacobians match central differences", "[residual][inertial][jacobian]",
                   float, double) {
  using T = TestType;
  const Vec3<T> bg(T(0.002), T(-0.001), T(0.003)), ba(T(0.03), T(-0.02), T(0.05));
  const Vec3<T> gravity = imu::defaultGravity<T>();

  SECTION("identity: stationary IMU, identity poses, biases at the linearisation point") {
    const auto pre = makePreintegration<T>(0.0, Vec3<T>::Zero(), Vec3<T>::Zero());
    const InertialResidual<T> res(pre, gravity);
    Point<T> x{SE3<T>(), SE3<T>(), Vec3<T>::Zero(), Vec3<T>::Zero(), Vec3<T>::Zero(), Vec3<T>::Zero()};
    checkJacobians(res, x);
  }
  SECTION("small angles") {
    const auto pre = makePreintegration<T>(1e-4, bg, ba);
    const InertialResidual<T> res(pre, gravity);
    for (int k = 0; k < 5; ++k) {
      Point<T> x;
      x.pose_i = SE3<T>(SO3<T>::exp(randomVec<T, 3>(1e-4)), randomVec<T, 3>(1.0));
      x.pose_j = SE3<T>(x.pose_i.so3() * SO3<T>::exp(randomVec<T, 3>(1e-4)), randomVec<T, 3>(1.0));
      x.v_i = randomVec<T, 3>(0.5);
      x.v_j = randomVec<T, 3>(0.5);
      x.bg_i = bg + randomVec<T, 3>(1e-4);
      x.ba_i = ba + randomVec<T, 3>(1e-3);
      checkJacobians(res, x);
    }
  }
  SECTION("random states and bias offsets") {
    const auto pre = makePreintegration<T>(1.2, bg, ba);
    const InertialResidual<T> res(pre, gravity);
    for (int k = 0; k < 10; ++k) {
      Point<T> x{randomPose<T>(1.5), randomPose<T>(1.5), randomVec<T, 3>(2.0), randomVec<T, 3>(2.0),
                 Vec3<T>(bg + randomVec<T, 3>(0.01)), Vec3<T>(ba + randomVec<T, 3>(0.1))};
      if (x.pose_j.so3().minus(x.pose_i.so3() * pre.deltaR()).norm() > T(2.8)) continue;  // r_R chart edge
      checkJacobians(res, x);
    }
  }
  SECTION("relative rotation close to pi") {
    const auto pre = makePreintegration<T>(M_PI - 0.03, bg, ba);
    REQUIRE(double(pre.deltaR().log().norm()) > M_PI - 0.1);
    const InertialResidual<T> res(pre, gravity);
    for (int k = 0; k < 5; ++k) {
      Point<T> x;
      x.pose_i = randomPose<T>(1.0);
      // consistent with the measurement (small r_R), then a large mismatch (|r_R| ≈ 2)
      const T mismatch = k < 3 ? T(0.02) : T(2.0);
      x.pose_j = SE3<T>(x.pose_i.so3() * pre.deltaR() * SO3<T>::exp(mismatch * Vec3<T>(T(0.6), T(0), T(0.8))),
                        randomVec<T, 3>(3.0));
      REQUIRE(double(x.pose_i.so3().inverse().operator*(x.pose_j.so3()).log().norm()) > (k < 3 ? 3.0 : 0.5));
      x.v_i = randomVec<T, 3>(1.0);
      x.v_j = randomVec<T, 3>(1.0);
      x.bg_i = bg + randomVec<T, 3>(0.005);
      x.ba_i = ba + randomVec<T, 3>(0.05);
      checkJacobians(res, x);
    }
  }
}

TEMPLATE_TEST_CASE("Inertial residual information and bad input", "[residual][inertial]", float, double) {
  using T = TestType;
  const auto pre = makePreintegration<T>(0.8, Vec3<T>::Zero(), Vec3<T>::Zero());
  const InertialResidual<T> res(pre);
  CHECK(res.dtSeconds() == pre.dtSeconds());
  CHECK(res.gravity() == imu::defaultGravity<T>());
  // Λ Σ = I and SᵀS = Λ, in double precision (the float cast only rounds).
  const Mat9<double> C = res.covariance().template cast<double>();
  const Mat9<double> L = res.information().template cast<double>();
  const Mat9<double> S = res.sqrtInformation().template cast<double>();
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-8;
  CHECK(relErr((L * C).eval(), Mat9<double>::Identity().eval()) < tol);
  CHECK(double((S.transpose() * S - L).cwiseAbs().maxCoeff()) < tol * L.cwiseAbs().maxCoeff());
  CHECK(double(S.template triangularView<Eigen::StrictlyUpper>().toDenseMatrix().cwiseAbs().maxCoeff()) == 0.0);

  // Degenerate covariances are refused: without gyro noise the rotation block is exactly zero.
  ImuNoise<T> no_gyro = ImuNoise<T>::euroc();
  no_gyro.gyro_noise_density = T(0);
  std::vector<ImuSample<T>> s;
  for (int k = 0; k <= 10; ++k) s.push_back(ImuSample<T>{k * kPeriod, Vec3<T>(T(0.1), T(0), T(0)), Vec3<T>(T(0), T(0), T(9.81))});
  const auto singular = ImuPreintegration<T>::fromSamples(s, 0, 50'000'000, no_gyro, Vec3<T>::Zero(), Vec3<T>::Zero());
  CHECK_THROWS_AS(InertialResidual<T>(singular), NotPositiveDefinite);
  const Vec3<T> nan_g(T(0), T(0), std::numeric_limits<T>::quiet_NaN());
  CHECK_THROWS_AS(InertialResidual<T>(pre, nan_g), InvalidInput);

  // Non-finite states make evaluate return false (the solver rejects that step).
  NavState<T> a, b;
  b.t_ns = pre.tEndNs();
  Vec9<T> r;
  CHECK(res.evaluate(a, b, &r));
  b.v_W[1] = std::numeric_limits<T>::quiet_NaN();
  CHECK_FALSE(res.evaluate(a, b, &r));
  T pose[7];
  SE3<T>().toData(pose);
  const Vec3<T> z = Vec3<T>::Zero();
  const T* params[6] = {pose, b.v_W.data(), z.data(), z.data(), pose, z.data()};
  T out[9];
  CHECK_FALSE(res.evaluate(params, out, nullptr));
}

TEMPLATE_TEST_CASE("Bias random-walk residual", "[residual][bias]", float, double) {
  using T = TestType;
  const ImuNoise<T> noise = ImuNoise<T>::euroc();
  const T dt = T(0.5);
  const BiasRandomWalkResidual<T> res(noise, dt);
  // Covariance from the densities: σ² Δt.
  const Mat6<T> C = res.covariance();
  CHECK(double(C(0, 0)) == Approx(double(noise.gyro_random_walk) * double(noise.gyro_random_walk) * 0.5).epsilon(1e-6));
  CHECK(double(C(4, 4)) == Approx(double(noise.accel_random_walk) * double(noise.accel_random_walk) * 0.5).epsilon(1e-6));
  CHECK(C(1, 0) == T(0));
  CHECK(relErr((res.information().template cast<double>() * C.template cast<double>()).eval(),
               Mat6<double>::Identity().eval()) < 1e-5);
  CHECK(relErr((res.sqrtInformation().transpose() * res.sqrtInformation()).eval(), res.information()) < 1e-5);
  CHECK(C == BiasRandomWalkResidual<T>::covariance(noise, dt));

  const Vec3<T> bg_i = randomVec<T, 3>(0.01), ba_i = randomVec<T, 3>(0.1);
  const Vec3<T> bg_j = randomVec<T, 3>(0.01), ba_j = randomVec<T, 3>(0.1);
  Vec6<T> r;
  typename BiasRandomWalkResidual<T>::Mat63 J[4];
  REQUIRE(res.evaluate(bg_i, ba_i, bg_j, ba_j, &r, &J[0], &J[1], &J[2], &J[3]));
  CHECK(relErr(r.template head<3>(), (bg_j - bg_i).eval()) < 1e-7);
  CHECK(relErr(r.template tail<3>(), (ba_j - ba_i).eval()) < 1e-7);
  auto eval = [&](int block, const Vec3<T>& d) {
    Vec3<T> x[4] = {bg_i, ba_i, bg_j, ba_j};
    x[block] += d;
    Vec6<T> out;
    res.evaluate(x[0], x[1], x[2], x[3], &out);
    return out;
  };
  for (int b = 0; b < 4; ++b) {
    auto g = [&](const Vec3<T>& d) { return eval(b, d); };
    CHECK(relErr(J[b], numericJacobian<T, 3>(g)) < jacTol<T>());
  }
  // Cost-functor API.
  const T* params[4] = {bg_i.data(), ba_i.data(), bg_j.data(), ba_j.data()};
  T rr[6], j0[18], j3[18];
  T* jac[4] = {j0, nullptr, nullptr, j3};
  REQUIRE(res.evaluate(params, rr, jac));
  CHECK(relErr(Eigen::Map<Vec6<T>>(rr), r) == 0.0);
  CHECK(relErr(Eigen::Map<typename BiasRandomWalkResidual<T>::Mat63>(j0), J[0]) == 0.0);
  CHECK(relErr(Eigen::Map<typename BiasRandomWalkResidual<T>::Mat63>(j3), J[3]) == 0.0);

  // From a preintegration: its noise and Δt.
  const auto pre = makePreintegration<T>(0.3, Vec3<T>::Zero(), Vec3<T>::Zero());
  const BiasRandomWalkResidual<T> from_pre(pre);
  CHECK(relErr(from_pre.covariance(), pre.biasWalkCovariance()) < 1e-7);

  // Bad input.
  CHECK_THROWS_AS(BiasRandomWalkResidual<T>(noise, T(0)), InvalidInput);
  CHECK_THROWS_AS(BiasRandomWalkResidual<T>(noise, T(-1)), InvalidInput);
  CHECK_THROWS_AS(BiasRandomWalkResidual<T>(noise, std::numeric_limits<T>::quiet_NaN()), InvalidInput);
  ImuNoise<T> no_walk = noise;
  no_walk.gyro_random_walk = T(0);
  CHECK_THROWS_AS(BiasRandomWalkResidual<T>(no_walk, dt), NotPositiveDefinite);
  const Vec3<T> nan(std::numeric_limits<T>::quiet_NaN(), T(0), T(0));
  CHECK_FALSE(res.evaluate(nan, ba_i, bg_j, ba_j, &r));
}
