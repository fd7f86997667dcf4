// GNSS position residual (Cremona et al. 2023) in its four variants: value against the paper's
// formula, Jacobians (pose, alignment, bias) against central differences through the same ⊕
// and against the closed forms, zero lever arm, consistency on a noise-free trajectory, cost
// functor == typed API bit for bit, nullptr Jacobian handling, bad input at construction.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/residuals/gnss_position.hpp"
#include "lie_samples.hpp"

using namespace furrow;
using furrow::residuals::GnssPosition;
using furrow::residuals::GnssPositionAlignment;
using furrow::residuals::GnssPositionAlignmentBias;
using furrow::residuals::GnssPositionBias;
using namespace furrow::test;

namespace {

template <typename T>
std::vector<SO3<T>> testAlignments() {
  return {SO3<T>::identity(), SO3<T>::exp(Vec3<T>(T(0), T(0), T(1.3))),  // yaw only, the usual case
          SO3<T>::exp(Vec3<T>(T(0.01), T(-0.02), T(-2.9))), SO3<T>::exp(Vec3<T>(T(0), T(0), T(M_PI)))};
}

template <typename T>
std::vector<Vec3<T>> testLeverArms() {
  return {Vec3<T>(T(0.3), T(-0.1), T(1.2)), Vec3<T>::Zero(), Vec3<T>(T(1e-4), T(0), T(0))};
}

// The paper's formula in double with rotation matrices, independent of the implementation.
template <typename T>
Vec3<double> paperResidual(const Vec3<T>& z, const Vec3<T>& b, const SO3<T>& R_A0_W, const Vec3<T>& t_BA,
                           const SE3<T>& T_W_B0, const SE3<T>& T_W_Bi) {
  const Mat3<double> RA = R_A0_W.matrix().template cast<double>();
  const Mat3<double> Ri = T_W_Bi.rotationMatrix().template cast<double>();
  const Mat3<double> R0 = T_W_B0.rotationMatrix().template cast<double>();
  const Vec3<double> l = t_BA.template cast<double>();
  return z.template cast<double>() - b.template cast<double>() -
         RA * (Ri * l + T_W_Bi.translation().template cast<double>() -
               (R0 * l + T_W_B0.translation().template cast<double>()));
}

}  // namespace

TEMPLATE_TEST_CASE("GNSS residual: paper formula and Jacobians", "[gnss][jacobian]", float, double) {
  using T = TestType;
  const double vtol = std::is_same_v<T, float> ? 1e-5 : 1e-13;
  const SE3<T> T_W_B0(SO3<T>::exp(Vec3<T>(T(0.02), T(-0.01), T(0.7))), Vec3<T>(T(1.5), T(-0.5), T(0.2)));
  const Vec3<T> z(T(12.5), T(-30.25), T(0.75));
  const Vec3<T> b(T(0.4), T(-0.2), T(1.1));
  for (const Vec3<T>& lever : testLeverArms<T>()) {
    for (const SO3<T>& R_A0_W : testAlignments<T>()) {
      const GnssPosition<T> fa(z, lever, T_W_B0, R_A0_W);
      const GnssPositionAlignment<T> fb(z, lever, T_W_B0);
      const GnssPositionBias<T> fc(z, lever, T_W_B0, R_A0_W);
      const GnssPositionAlignmentBias<T> fbc(z, lever, T_W_B0);
      for (const SE3<T>& X : testPoses<T>(12, 30.0)) {
        INFO("lever " << lever.transpose() << " pose t " << X.translation().transpose());
        Mat<T, 3, 6> Jp_a, Jp_b, Jp_c, Jp_bc;
        Mat3<T> Ja_b, Jb_c, Ja_bc, Jb_bc;
        const Vec3<T> ra = fa(X, &Jp_a);
        const Vec3<T> rb = fb(X, R_A0_W, &Jp_b, &Ja_b);
        const Vec3<T> rc = fc(X, b, &Jp_c, &Jb_c);
        const Vec3<T> rbc = fbc(X, R_A0_W, b, &Jp_bc, &Ja_bc, &Jb_bc);
        const Vec3<double> ref0 = paperResidual(z, Vec3<T>::Zero().eval(), R_A0_W, lever, T_W_B0, X);
        const Vec3<double> refb = paperResidual(z, b, R_A0_W, lever, T_W_B0, X);
        const double scale = std::max(1.0, X.translation().template cast<double>().norm());
        CHECK(relErr(ra, ref0) < vtol * scale * 10);
        CHECK(relErr(rb, ref0) < vtol * scale * 10);
        CHECK(relErr(rc, refb) < vtol * scale * 10);
        CHECK(relErr(rbc, refb) < vtol * scale * 10);
        CHECK(fa(X) == ra);  // no Jacobian requested: same value

        // closed forms: d r/dδφ = R_A0_W R_W_B [t_BA]×, d r/dδt = -R_A0_W R_W_B
        const Mat3<T> M = R_A0_W.matrix() * X.rotationMatrix();
        const Mat3<T> Jrot = M * SO3<T>::hat(lever);
        const double ctol = std::is_same_v<T, float> ? 1e-5 : 1e-13;
        CHECK(relErr(Jp_a.template leftCols<3>().eval(), Jrot) < ctol);
        CHECK(relErr(Jp_a.template rightCols<3>().eval(), (-M).eval()) < ctol);
        CHECK(Jp_b == Jp_a);
        CHECK(Jp_c == Jp_a);
        CHECK(Jp_bc == Jp_a);
        CHECK(Jb_c == (-Mat3<T>::Identity()).eval());
        CHECK(Jb_bc == Jb_c);
        CHECK(Ja_bc == Ja_b);
        if (lever.isZero()) CHECK(Jp_a.template leftCols<3>().isZero(0));  // attitude unobserved

        // central differences through the same ⊕
        auto g_pose = [&](const Vec6<T>& d) { return fa(X.plus(d)); };
        auto g_align = [&](const Vec3<T>& d) { return fb(X, R_A0_W.plus(d)); };
        auto g_bias = [&](const Vec3<T>& d) { return fc(X, Vec3<T>(b + d)); };
        auto g_pose_bc = [&](const Vec6<T>& d) { return fbc(X.plus(d), R_A0_W, b); };
        CHECK(relErr(Jp_a, numericJacobian<T, 6>(g_pose)) < jacTol<T>());
        CHECK(relErr(Ja_b, numericJacobian<T, 3>(g_align)) < jacTol<T>());
        CHECK(relErr(Jb_c, numericJacobian<T, 3>(g_bias)) < jacTol<T>());
        CHECK(relErr(Jp_bc, numericJacobian<T, 6>(g_pose_bc)) < jacTol<T>());
      }
    }
  }
}

TEMPLATE_TEST_CASE("GNSS residual vanishes on a noise-free trajectory", "[gnss]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-4 : 1e-11;
  // A tractor driving a curved row; antenna 1.2 m above and 0.3 m ahead of the IMU.
  const Vec3<T> lever(T(0.3), T(0), T(1.2));
  const SO3<T> R_A0_W = SO3<T>::exp(Vec3<T>(T(0), T(0), T(-0.8)));
  const Vec3<T> bias(T(0.5), T(-0.3), T(0.9));
  auto pose = [](int i) {
    const T s = T(i) * T(0.5);
    return SE3<T>(SO3<T>::exp(Vec3<T>(T(0.02) * std::sin(s), T(-0.01), T(0.1) * s)),
                  Vec3<T>(T(3) * s, T(0.2) * s * s, T(0.05) * std::sin(s)));
  };
  const SE3<T> T_W_B0 = pose(0);
  const Vec3<T> p_W_A0 = T_W_B0 * lever;
  CHECK(relErr(GnssPosition<T>(Vec3<T>::Zero(), lever, T_W_B0, R_A0_W).antennaOrigin(), p_W_A0) == 0.0);
  for (int i = 0; i < 20; ++i) {
    const SE3<T> X = pose(i);
    // the fix the receiver would report: antenna position in A0 (+ bias for the biased variants)
    const Vec3<T> z = R_A0_W * Vec3<T>(X * lever - p_W_A0);
    const double scale = std::max(1.0, double(z.norm()));
    CHECK(GnssPosition<T>(z, lever, T_W_B0, R_A0_W)(X).norm() < tol * scale);
    CHECK(GnssPositionAlignment<T>(z, lever, T_W_B0)(X, R_A0_W).norm() < tol * scale);
    CHECK(GnssPositionBias<T>(Vec3<T>(z + bias), lever, T_W_B0, R_A0_W)(X, bias).norm() < tol * scale);
    CHECK(GnssPositionAlignmentBias<T>(Vec3<T>(z + bias), lever, T_W_B0)(X, R_A0_W, bias).norm() < tol * scale);
    // a wrong yaw of the alignment shows up in the residual in proportion to the distance
    const SO3<T> wrong = R_A0_W.plus(Vec3<T>(T(0), T(0), T(0.01)));
    if (i > 2) CHECK(GnssPositionAlignment<T>(z, lever, T_W_B0)(X, wrong).norm() > T(0.005) * z.norm());
  }
  // The antenna-origin form is the same factor.
  {
    const SE3<T> X = pose(7);
    const Vec3<T> z = R_A0_W * Vec3<T>(X * lever - p_W_A0) + Vec3<T>(T(0.1), T(-0.2), T(0.3));
    Mat<T, 3, 6> J1, J2;
    Mat3<T> Ja1, Ja2;
    const auto f1 = GnssPosition<T>::withAntennaOrigin(z, lever, p_W_A0, R_A0_W);
    const GnssPosition<T> f2(z, lever, T_W_B0, R_A0_W);
    CHECK(f1.antennaOrigin() == f2.antennaOrigin());
    CHECK(f1(X, &J1) == f2(X, &J2));
    CHECK(J1 == J2);
    const auto g1 = GnssPositionAlignment<T>::withAntennaOrigin(z, lever, p_W_A0);
    const GnssPositionAlignment<T> g2(z, lever, T_W_B0);
    CHECK(g1(X, R_A0_W, &J1, &Ja1) == g2(X, R_A0_W, &J2, &Ja2));
    CHECK(Ja1 == Ja2);
    const T nan = std::numeric_limits<T>::quiet_NaN();
    CHECK_THROWS_AS(GnssPosition<T>::withAntennaOrigin(z, lever, Vec3<T>(nan, T(0), T(0)), R_A0_W), InvalidInput);
    CHECK_THROWS_AS(GnssPositionAlignment<T>::withAntennaOrigin(Vec3<T>(nan, T(0), T(0)), lever, p_W_A0),
                    InvalidInput);
    CHECK_THROWS_AS(GnssPositionBias<T>::withAntennaOrigin(z, Vec3<T>(T(0), nan, T(0)), p_W_A0, R_A0_W), InvalidInput);
  }
  // At the origin pose the antenna displacement is zero and so is the alignment Jacobian.
  Mat3<T> Ja;
  GnssPositionAlignment<T>(Vec3<T>::Zero(), lever, T_W_B0)(T_W_B0, R_A0_W, nullptr, &Ja);
  CHECK(Ja.norm() < T(tol));
}

TEMPLATE_TEST_CASE("GNSS cost functors equal the typed API", "[gnss][functor]", float, double) {
  using T = TestType;
  const SE3<T> T_W_B0(SO3<T>::exp(Vec3<T>(T(0.02), T(-0.01), T(0.7))), Vec3<T>(T(1.5), T(-0.5), T(0.2)));
  const Vec3<T> z(T(12.5), T(-30.25), T(0.75)), lever(T(0.3), T(-0.1), T(1.2)), b(T(0.4), T(-0.2), T(1.1));
  const SO3<T> R_in = SO3<T>::exp(Vec3<T>(T(0.01), T(0.02), T(1.1)));
  T rot_buf[4];
  for (int k = 0; k < 4; ++k) rot_buf[k] = R_in.data()[k];
  const SO3<T> R_A0_W = SO3<T>::fromData(rot_buf);
  const T* bias_buf = b.data();
  for (const SE3<T>& pose : testPoses<T>(12, 30.0)) {
    T pose_buf[7];
    pose.toData(pose_buf);
    const SE3<T> X = SE3<T>::fromData(pose_buf);
    using Map3 = Eigen::Map<Vec3<T>>;
    using MapJp = Eigen::Map<Mat<T, 3, 6>>;
    using MapJ3 = Eigen::Map<Mat3<T>>;
    T res[3], res2[3], jp[18], ja[9], jb[9];
    {
      const GnssPosition<T> f(z, lever, T_W_B0, R_A0_W);
      static_assert(f.kBlocks.size() == 1);
      Mat<T, 3, 6> Jp;
      const Vec3<T> r = f(X, &Jp);
      const T* params[1] = {pose_buf};
      T* jacs[1] = {jp};
      REQUIRE(f.evaluate(params, res, jacs));
      CHECK(Map3(res) == r);
      CHECK(MapJp(jp) == Jp);
      REQUIRE(f.evaluate(params, res2, nullptr));
      CHECK(Map3(res2) == r);
      T* none[1] = {nullptr};
      REQUIRE(f.evaluate(params, res2, none));
      CHECK(Map3(res2) == r);
    }
    {
      const GnssPositionAlignment<T> f(z, lever, T_W_B0);
      static_assert(f.kBlocks.size() == 2 && f.kBlocks[1] == solver::Manifold::kRotation);
      Mat<T, 3, 6> Jp;
      Mat3<T> Ja;
      const Vec3<T> r = f(X, R_A0_W, &Jp, &Ja);
      const T* params[2] = {pose_buf, rot_buf};
      T* jacs[2] = {jp, ja};
      REQUIRE(f.evaluate(params, res, jacs));
      CHECK(Map3(res) == r);
      CHECK(MapJp(jp) == Jp);
      CHECK(MapJ3(ja) == Ja);
      REQUIRE(f.evaluate(params, res2, nullptr));
      CHECK(Map3(res2) == r);
      T ja2[9];
      T* only_align[2] = {nullptr, ja2};
      REQUIRE(f.evaluate(params, res2, only_align));
      CHECK(MapJ3(ja2) == Ja);
    }
    {
      const GnssPositionBias<T> f(z, lever, T_W_B0, R_A0_W);
      static_assert(f.kBlocks.size() == 2 && f.kBlocks[1] == solver::Manifold::kEuclidean3);
      Mat<T, 3, 6> Jp;
      Mat3<T> Jb;
      const Vec3<T> r = f(X, b, &Jp, &Jb);
      const T* params[2] = {pose_buf, bias_buf};
      T* jacs[2] = {jp, jb};
      REQUIRE(f.evaluate(params, res, jacs));
      CHECK(Map3(res) == r);
      CHECK(MapJp(jp) == Jp);
      CHECK(MapJ3(jb) == Jb);
      T jp2[18];
      T* only_pose[2] = {jp2, nullptr};
      REQUIRE(f.evaluate(params, res2, only_pose));
      CHECK(MapJp(jp2) == Jp);
      CHECK(Map3(res2) == r);
    }
    {
      const GnssPositionAlignmentBias<T> f(z, lever, T_W_B0);
      static_assert(f.kBlocks.size() == 3 && f.kBlocks[2] == solver::Manifold::kEuclidean3);
      Mat<T, 3, 6> Jp;
      Mat3<T> Ja, Jb;
      const Vec3<T> r = f(X, R_A0_W, b, &Jp, &Ja, &Jb);
      const T* params[3] = {pose_buf, rot_buf, bias_buf};
      T* jacs[3] = {jp, ja, jb};
      REQUIRE(f.evaluate(params, res, jacs));
      CHECK(Map3(res) == r);
      CHECK(MapJp(jp) == Jp);
      CHECK(MapJ3(ja) == Ja);
      CHECK(MapJ3(jb) == Jb);
      T jb2[9];
      T* only_bias[3] = {nullptr, nullptr, jb2};
      REQUIRE(f.evaluate(params, res2, only_bias));
      CHECK(MapJ3(jb2) == Jb);
      REQUIRE(f.evaluate(params, res2, nullptr));
      CHECK(Map3(res2) == r);
    }
  }
  // a NaN parameter makes evaluate report failure instead of a silent NaN residual
  const GnssPosition<T> f(z, lever, T_W_B0, R_A0_W);
  T bad_pose[7];
  SE3<T>::identity().toData(bad_pose);
  bad_pose[5] = std::numeric_limits<T>::quiet_NaN();
  const T* params[1] = {bad_pose};
  T res[3];
  CHECK_FALSE(f.evaluate(params, res, nullptr));
}

TEMPLATE_TEST_CASE("GNSS residual rejects bad input at construction", "[gnss]", float, double) {
  using T = TestType;
  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  const Vec3<T> ok(T(1), T(2), T(3));
  const SE3<T> I = SE3<T>::identity();
  const SO3<T> R = SO3<T>::identity();
  CHECK_THROWS_AS(GnssPosition<T>(Vec3<T>(nan, T(0), T(0)), ok, I, R), InvalidInput);
  CHECK_THROWS_AS(GnssPosition<T>(ok, Vec3<T>(T(0), inf, T(0)), I, R), InvalidInput);
  CHECK_THROWS_AS(GnssPositionBias<T>(ok, Vec3<T>(T(0), T(0), nan), I, R), InvalidInput);
  CHECK_THROWS_AS(GnssPositionAlignment<T>(Vec3<T>(T(0), T(0), inf), ok, I), InvalidInput);
  CHECK_THROWS_AS(GnssPositionAlignmentBias<T>(ok, Vec3<T>(nan, T(0), T(0)), I), InvalidInput);
  const SE3<T> bad_t(SO3<T>::identity(), Vec3<T>(T(0), nan, T(0)));
  CHECK_THROWS_AS(GnssPosition<T>(ok, ok, bad_t, R), InvalidInput);
  CHECK_THROWS_AS(GnssPositionAlignment<T>(ok, ok, bad_t), InvalidInput);
  const SE3<T> bad_q(Eigen::Quaternion<T>(T(0), T(0), T(0), T(0)), Vec3<T>::Zero());
  CHECK_THROWS_AS(GnssPosition<T>(ok, ok, bad_q, R), InvalidInput);
  const SO3<T> bad_R(Eigen::Quaternion<T>(nan, T(0), T(0), T(1)));
  CHECK_THROWS_AS(GnssPosition<T>(ok, ok, I, bad_R), InvalidInput);
  CHECK_THROWS_AS(GnssPositionBias<T>(ok, ok, I, bad_R), InvalidInput);
  CHECK_NOTHROW(GnssPosition<T>(ok, Vec3<T>::Zero(), I, R));  // a zero lever arm is valid
}

TEMPLATE_TEST_CASE("GNSS residual Jacobians drive Gauss-Newton to the true alignment and pose", "[gnss][solve]",
                   float, double) {
  using T = TestType;
  // Noise-free fixes along a curved path; estimate R_A0_W from a 0.4 rad yaw error and a tilt,
  // then one body pose from fixes of several antennas (three lever arms make the attitude
  // observable from a single epoch).
  const Vec3<T> lever(T(0.3), T(0.1), T(1.2));
  const SO3<T> R_true = SO3<T>::exp(Vec3<T>(T(0.01), T(-0.02), T(1.1)));
  auto pose = [](int i) {
    const T s = T(i) * T(0.4);
    return SE3<T>(SO3<T>::exp(Vec3<T>(T(0.02), T(-0.01), T(0.15) * s)), Vec3<T>(T(4) * s, T(0.3) * s * s, T(0)));
  };
  const SE3<T> T_W_B0 = pose(0);
  std::vector<GnssPositionAlignment<T>> fs;
  for (int i = 1; i < 25; ++i) {
    const Vec3<T> z = R_true * Vec3<T>(pose(i) * lever - T_W_B0 * lever);
    fs.emplace_back(z, lever, T_W_B0);
  }
  SO3<T> R = R_true.plus(Vec3<T>(T(0.05), T(-0.03), T(0.4)));
  for (int it = 0; it < 10; ++it) {
    Mat3<T> H = Mat3<T>::Zero();
    Vec3<T> g = Vec3<T>::Zero();
    for (std::size_t k = 0; k < fs.size(); ++k) {
      Mat3<T> Ja;
      const Vec3<T> r = fs[k](pose(int(k) + 1), R, nullptr, &Ja);
      H += Ja.transpose() * Ja;
      g += Ja.transpose() * r;
    }
    R = R.plus(Vec3<T>(-H.ldlt().solve(g)));
  }
  CHECK(double(R.minus(R_true).norm()) < (std::is_same_v<T, float> ? 1e-4 : 1e-10));

  const std::array<Vec3<T>, 3> levers{Vec3<T>(T(0.3), T(0), T(1.2)), Vec3<T>(T(-0.5), T(0.6), T(1.0)),
                                      Vec3<T>(T(-0.5), T(-0.6), T(0.9))};
  const SE3<T> X_true = pose(9);
  SE3<T> X = X_true.plus((Vec6<T>() << T(0.1), T(-0.1), T(0.3), T(0.5), T(-0.4), T(0.2)).finished());
  for (int it = 0; it < 10; ++it) {
    Mat6<T> H = Mat6<T>::Zero();
    Vec6<T> g = Vec6<T>::Zero();
    for (const Vec3<T>& l : levers) {
      const GnssPosition<T> f(R_true * Vec3<T>(X_true * l - T_W_B0 * l), l, T_W_B0, R_true);
      Mat<T, 3, 6> J;
      const Vec3<T> r = f(X, &J);
      H += J.transpose() * J;
      g += J.transpose() * r;
    }
    X = X.plus(Vec6<T>(-H.ldlt().solve(g)));
  }
  CHECK(double(X.minus(X_true).norm()) < (std::is_same_v<T, float> ? 1e-3 : 1e-9));
}
