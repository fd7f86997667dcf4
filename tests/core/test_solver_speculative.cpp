// The Levenberg-Marquardt's work-saving paths give the same iterates as the plain ones:
// speculative linearisation of candidates (Options::speculative_linearization) on and off give
// bit-identical traces and states (accepted and rejected steps, failing candidates, Huber and
// plain residuals, several groups), and Problem::reserveBlocks / reserveResiduals change nothing.
#include <catch2/catch.hpp>

#include <memory>
#include <vector>

#include "furrow/solver/levenberg_marquardt.hpp"
#include "test_solver_functors.hpp"

using namespace furrow;
using namespace furrow::solver;
using namespace furrow::test;

namespace {

template <typename T>
struct Run {
  std::vector<SE3<T>> poses;
  std::vector<Vec3<T>> points, vel;
  Summary summary;
};

template <typename T>
Run<T> solveScene(bool speculative, bool reserve, double initial_lambda) {
  StereoScene<T> scene(6, 150, 5u, 0.1, 0.3, 1.0);
  Run<T> run;
  run.poses = scene.poses;
  run.points = scene.points;
  run.vel.assign(scene.poses.size(), Vec3<T>::Zero());
  Problem<T> p;
  if (reserve) {
    p.reserveBlocks(static_cast<int>(2 * run.poses.size() + run.points.size()));
    p.template reserveResiduals<StereoObs<T>>(static_cast<int>(scene.obs.size()));
  }
  std::vector<BlockId> c, x, v;
  for (auto& P : run.poses) c.push_back(p.addPose(&P));
  for (auto& X : run.points) x.push_back(p.addLandmark(&X));
  p.setFixed(c[0]);
  for (std::size_t k = 0; k < scene.obs.size(); ++k) {
    StereoObs<T> f;
    f.meas = scene.obs[k].meas;
    if (k % 7 == 0) f.meas[0] += T(30);
    Mat3<T> L = Mat3<T>::Identity() * T(1.3);
    if (k % 5 == 0) L(0, 1) = T(0.2);  // some non-diagonal square-root informations
    p.addResidual(f, {c[scene.obs[k].cam], x[scene.obs[k].pt]}, L, Loss<T>::huber(T(1.5)));
  }
  for (auto& V : run.vel) v.push_back(p.addVector3(&V));
  for (std::size_t i = 0; i + 1 < run.poses.size(); ++i) {
    PosVel<T> pv;
    pv.dp = scene.poses_true[i].so3().inverse() *
            Vec3<T>(scene.poses_true[i + 1].translation() - scene.poses_true[i].translation());
    p.addResidual(pv, {c[i], v[i], c[i + 1]}, Mat3<T>::Identity());
    p.addResidual(RandomWalk<T>{}, {v[i], v[i + 1]}, Mat3<T>::Identity(), Loss<T>::cauchy(T(2)));
  }
  VecPrior<T> fence;  // candidates beyond vel.x > 0.5 fail: rejections for sure
  fence.x_meas = Vec3<T>(T(1), T(0), T(0));
  fence.fail_above = T(0.5);
  p.addResidual(fence, {v.back()}, Mat3<T>::Identity());
  Options o;
  o.max_iterations = 30;
  o.gradient_tolerance = o.step_tolerance = o.function_tolerance = 0;
  o.initial_lambda = initial_lambda;
  o.speculative_linearization = speculative;
  run.summary = solve(p, o);
  return run;
}

template <typename T>
void requireIdentical(const Run<T>& a, const Run<T>& b) {
  REQUIRE(a.summary.status == b.summary.status);
  REQUIRE(a.summary.trace.size() == b.summary.trace.size());
  for (std::size_t i = 0; i < a.summary.trace.size(); ++i) {
    INFO("iteration " << i + 1);
    const auto &ra = a.summary.trace[i], &rb = b.summary.trace[i];
    CHECK(ra.accepted == rb.accepted);
    CHECK(ra.cost == rb.cost);
    CHECK(ra.lambda == rb.lambda);
    CHECK(ra.step_norm == rb.step_norm);
    CHECK(ra.gradient_max_norm == rb.gradient_max_norm);
    CHECK(((std::isnan(ra.candidate_cost) && std::isnan(rb.candidate_cost)) || ra.candidate_cost == rb.candidate_cost));
  }
  CHECK(a.summary.final_cost == b.summary.final_cost);
  for (std::size_t i = 0; i < a.poses.size(); ++i) CHECK(a.poses[i].minus(b.poses[i]).norm() == 0.0);
  for (std::size_t i = 0; i < a.points.size(); ++i) CHECK(a.points[i] == b.points[i]);
  for (std::size_t i = 0; i < a.vel.size(); ++i) CHECK(a.vel[i] == b.vel[i]);
}

}  // namespace

TEMPLATE_TEST_CASE("speculative linearisation gives bit-identical iterates", "[solver]", float, double) {
  using T = TestType;
  for (const double lambda0 : {1e-4, 1e-9}) {
    INFO("initial lambda " << lambda0);
    const Run<T> spec = solveScene<T>(true, false, lambda0);
    const Run<T> plain = solveScene<T>(false, false, lambda0);
    int accepted = 0, rejected = 0;
    for (const auto& r : spec.summary.trace) (r.accepted ? accepted : rejected)++;
    CHECK(accepted >= 3);
    CHECK(rejected >= 1);
    CHECK(spec.summary.final_cost < spec.summary.initial_cost);
    requireIdentical(spec, plain);
  }
}

TEST_CASE("reserving blocks and residuals changes nothing", "[solver]") {
  requireIdentical(solveScene<double>(true, true, 1e-4), solveScene<double>(true, false, 1e-4));
}
