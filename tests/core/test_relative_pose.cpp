// Relative-pose residual r = (T_i⁻¹ T_j) ⊖ T_ij: value, analytic Jacobians against central
// differences through the same ⊕ (float and double; identity, generic poses, rotation errors
// near π, relative rotations near π), cost functor == typed API, nullptr Jacobians, bad input,
// and a Gauss-Newton step with the analytic Jacobians that recovers a perturbed pose.
#include <catch2/catch.hpp>

#include <limits>
#include <vector>

#include "furrow/residuals/relative_pose.hpp"
#include "furrow/solver/levenberg_marquardt.hpp"
#include "lie_samples.hpp"

using namespace furrow;
using furrow::residuals::RelativePose;
using namespace furrow::test;

namespace {

// (T_i, T_j, measurement) triples: identity everywhere, generic, small errors, a rotation error
// near π, a relative rotation near π with a small error, large translations.
template <typename T>
struct Case {
  SE3<T> Ti, Tj, Tm;
  const char* name;
};

template <typename T>
std::vector<Case<T>> cases() {
  std::vector<Case<T>> out;
  const SE3<T> I = SE3<T>::identity();
  out.push_back({I, I, I, "identity"});
  for (int k = 0; k < 8; ++k) {
    const SE3<T> Ti = randomPose<T>(1.2, 20.0);
    const SE3<T> Tj = randomPose<T>(1.2, 20.0);
    const SE3<T> rel = Ti.inverse() * Tj;
    out.push_back({Ti, Tj, rel.plus(randomVec<T, 6>(0.2)), "generic"});
    out.push_back({Ti, Tj, rel, "zero error"});
  }
  // Rotation error near π (still inside the Log chart).
  const T near_pi = T(M_PI) - T(std::is_same_v<T, float> ? 0.05 : 0.01);
  const SE3<T> Ti = randomPose<T>(1.0, 5.0);
  const SE3<T> Tj = randomPose<T>(1.0, 5.0);
  const Vec3<T> axis = Vec3<T>(T(0.3), T(-0.5), T(0.8)).normalized();
  const SE3<T> rel = Ti.inverse() * Tj;
  out.push_back({Ti, Tj, SE3<T>(rel.so3() * SO3<T>::exp(axis * near_pi), rel.translation()), "error near pi"});
  // Relative rotation near π (a U-turn between two poses), small error.
  const SE3<T> Tk = Ti * SE3<T>(SO3<T>::exp(Vec3<T>(T(0), T(0), near_pi)), Vec3<T>(T(2), T(6), T(0.1)));
  out.push_back({Ti, Tk, (Ti.inverse() * Tk).plus(randomVec<T, 6>(0.01)), "U-turn"});
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("Relative pose: value is (T_i^-1 T_j) minus measurement", "[relative_pose]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-4 : 1e-11;
  for (const auto& c : cases<T>()) {
    INFO(c.name);
    const RelativePose<T> f(c.Tm);
    const Vec6<T> r = f(c.Ti, c.Tj);
    const Vec6<T> expected = (c.Ti.inverse() * c.Tj).minus(c.Tm);
    CHECK(relErr(r, expected) < tol);
    // The measurement plus the residual gives back the predicted relative pose.
    CHECK(relErr(c.Tm.plus(r).minus(c.Ti.inverse() * c.Tj), Vec6<T>::Zero()) < tol * 10);
  }
  // Exactly zero at the identity, and when the measurement equals the prediction.
  const RelativePose<T> f(SE3<T>::identity());
  CHECK(f(SE3<T>::identity(), SE3<T>::identity()).isZero(0));
  const SE3<T> Ti = randomPose<T>(1.0, 3.0), Tj = randomPose<T>(1.0, 3.0);
  CHECK(RelativePose<T>(Ti.inverse() * Tj)(Ti, Tj).norm() < T(std::is_same_v<T, float> ? 1e-5 : 1e-13));
  // A pure translation error along x of the measured frame shows up in r_t only.
  const SE3<T> Tm = SE3<T>(Ti.inverse() * Tj).plus((Vec6<T>() << 0, 0, 0, T(0.5), 0, 0).finished());
  const Vec6<T> r = RelativePose<T>(Tm)(Ti, Tj);
  CHECK(r.template head<3>().norm() < T(1e-4));
  CHECK(std::abs(double(r[3]) + 0.5) < 1e-4);
}

TEMPLATE_TEST_CASE("Relative pose: analytic Jacobians match central differences", "[relative_pose][jacobian]", float,
                   double) {
  using T = TestType;
  for (const auto& c : cases<T>()) {
    INFO(c.name);
    const RelativePose<T> f(c.Tm);
    Mat6<T> Ji, Jj;
    const Vec6<T> r0 = f(c.Ti, c.Tj, &Ji, &Jj);
    // Differences of r (a vector, so plain subtraction) through the solver's ⊕ on each block.
    const auto Ji_num = numericJacobian<T, 6>([&](const Vec6<T>& d) { return Vec6<T>(f(c.Ti.plus(d), c.Tj) - r0); });
    const auto Jj_num = numericJacobian<T, 6>([&](const Vec6<T>& d) { return Vec6<T>(f(c.Ti, c.Tj.plus(d)) - r0); });
    // Near π the Log chart is steep: scale the float tolerance with the size of the Jacobian.
    const double tol = jacTol<T>() * std::max(1.0, double(Ji.cwiseAbs().maxCoeff()));
    CHECK(relErr(Ji, Ji_num) < tol);
    CHECK(relErr(Jj, Jj_num) < tol);
    // Block structure.
    CHECK(Ji.template topRightCorner<3, 3>().isZero(0));
    CHECK(Jj.template topRightCorner<3, 3>().isZero(0));
    CHECK(Jj.template bottomLeftCorner<3, 3>().isZero(0));
  }
}

TEMPLATE_TEST_CASE("Relative pose: cost functor equals typed API, nullptr Jacobians", "[relative_pose]", float, double) {
  using T = TestType;
  for (const auto& c : cases<T>()) {
    const RelativePose<T> f(c.Tm);
    T pi[7], pj[7];
    c.Ti.toData(pi);
    c.Tj.toData(pj);
    // The typed API on the poses as the solver stores them (fromData renormalises).
    Mat6<T> Ji, Jj;
    const Vec6<T> r = f(SE3<T>::fromData(pi), SE3<T>::fromData(pj), &Ji, &Jj);
    const T* params[2] = {pi, pj};
    Vec6<T> r2;
    Mat6<T> Ji2, Jj2;
    T* jac[2] = {Ji2.data(), Jj2.data()};
    REQUIRE(f.evaluate(params, r2.data(), jac));
    CHECK(r2 == r);
    CHECK(Ji2 == Ji);
    CHECK(Jj2 == Jj);
    // Only one Jacobian requested, or none.
    Mat6<T> Jj3 = Mat6<T>::Constant(T(7));
    T* jac_j[2] = {nullptr, Jj3.data()};
    REQUIRE(f.evaluate(params, r2.data(), jac_j));
    CHECK(Jj3 == Jj);
    REQUIRE(f.evaluate(params, r2.data(), nullptr));
    CHECK(r2 == r);
  }
}

TEST_CASE("Relative pose: bad measurements throw, non-finite parameters return false", "[relative_pose]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(RelativePose<double>(SE3d(SO3<double>(), Vec3<double>(nan, 0, 0))), InvalidInput);
  SE3d bad;
  bad.so3().data()[0] = 0, bad.so3().data()[3] = 0;  // zero quaternion
  CHECK_THROWS_AS(RelativePose<double>(bad), InvalidInput);
  CHECK_THROWS_AS(RelativePose<float>(SE3f(SO3<float>(), Vec3<float>(0, std::numeric_limits<float>::infinity(), 0))),
                  InvalidInput);
  const RelativePose<double> f(SE3d::identity());
  double pi[7], pj[7];
  SE3d::identity().toData(pi);
  SE3d::identity().toData(pj);
  pj[5] = nan;
  const double* params[2] = {pi, pj};
  Vec6<double> r;
  CHECK_FALSE(f.evaluate(params, r.data(), nullptr));
}

TEST_CASE("Relative pose: a pose graph solve recovers the chain from perturbed poses", "[relative_pose][solver]") {
  // A square loop of 4 poses with exact relative measurements, pose 0 held fixed: LM with the
  // analytic Jacobians must bring the perturbed poses back to the truth.
  std::vector<SE3d> truth;
  for (int k = 0; k < 4; ++k)
    truth.emplace_back(SO3<double>::exp(Vec3<double>(0, 0, k * M_PI / 2)),
                       Vec3<double>(k == 1 || k == 2 ? 10 : 0, k >= 2 ? 10 : 0, 0.1 * k));
  std::vector<SE3d> est = truth;
  for (int k = 1; k < 4; ++k) est[k] = est[k].plus(randomVec<double, 6>(0.2));
  solver::Problem<double> p;
  std::vector<solver::BlockId> ids;
  for (auto& e : est) ids.push_back(p.addPose(&e));
  p.setFixed(ids[0]);
  for (int k = 0; k < 4; ++k) {
    const int j = (k + 1) % 4;
    p.addResidual(RelativePose<double>(truth[k].inverse() * truth[j]), {ids[k], ids[j]}, Mat6<double>::Identity() * 10.0);
  }
  solver::Options opt;
  opt.max_iterations = 50;
  solver::LevenbergMarquardt<double> lm(opt);
  const auto s = lm.solve(p);
  REQUIRE(solver::isUsable(s.status));
  CHECK(s.final_cost < 1e-16);
  for (int k = 1; k < 4; ++k) CHECK(est[k].minus(truth[k]).norm() < 1e-7);
}
