// No heap allocation inside the Levenberg-Marquardt iteration loop: every global operator new
// is counted, and the count must not change between the end of the first iteration and the
// end of the last (accepted and rejected steps, Huber-corrected and plain residuals, several
// functor groups, landmarks eliminated by the Schur complement).
#include <catch2/catch.hpp>

#include <atomic>
#include <cstdlib>
#include <new>

#include "furrow/solver/levenberg_marquardt.hpp"
#include "test_solver_functors.hpp"

// The replacements below pair malloc/free on purpose; GCC cannot see that they are matched.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

// Under AddressSanitizer, memory that a sanitizer-intercepted allocation function hands out can
// reach the malloc/free replacements above (Catch's registry frees such objects at exit), which
// ASan reports as an alloc-dealloc mismatch. That pairing is this counting harness's own, not
// the solver's; keep ASan's other checks and turn only that one off for this executable.
extern "C" __attribute__((used)) const char* __asan_default_options() { return "alloc_dealloc_mismatch=0"; }

using namespace furrow;
using namespace furrow::solver;
using namespace furrow::test;

TEMPLATE_TEST_CASE("no heap allocation inside the iteration loop", "[solver][alloc]", float, double) {
  using T = TestType;
  StereoScene<T> scene(6, 200, 3u, 0.1, 0.3, 1.0);
  Problem<T> p;
  std::vector<BlockId> c, x;
  for (auto& P : scene.poses) c.push_back(p.addPose(&P));
  for (auto& X : scene.points) x.push_back(p.addLandmark(&X));
  p.setFixed(c[0]);
  for (std::size_t k = 0; k < scene.obs.size(); ++k) {
    StereoObs<T> f;
    f.meas = scene.obs[k].meas;
    if (k % 7 == 0) f.meas[0] += T(30);  // some outliers for the robust path
    p.addResidual(f, {c[scene.obs[k].cam], x[scene.obs[k].pt]}, Mat3<T>::Identity(), Loss<T>::huber(T(1.5)));
  }
  std::vector<Vec3<T>> vel(scene.poses.size(), Vec3<T>::Zero());
  std::vector<BlockId> v;
  for (auto& V : vel) v.push_back(p.addVector3(&V));
  for (std::size_t i = 0; i + 1 < scene.poses.size(); ++i) {
    PosVel<T> pv;
    pv.dp = scene.poses_true[i].so3().inverse() *
            Vec3<T>(scene.poses_true[i + 1].translation() - scene.poses_true[i].translation());
    p.addResidual(pv, {c[i], v[i], c[i + 1]}, Mat3<T>::Identity());
    p.addResidual(RandomWalk<T>{}, {v[i], v[i + 1]}, Mat3<T>::Identity());
  }
  // A prior whose candidates fail beyond vel.x > 0.5 while it pulls towards 1: rejected steps
  // (and failing candidate evaluations) happen inside the loop for sure.
  VecPrior<T> fence;
  fence.x_meas = Vec3<T>(T(1), T(0), T(0));
  fence.fail_above = T(0.5);
  p.addResidual(fence, {v.back()}, Mat3<T>::Identity());
  Options o;
  o.max_iterations = 25;
  o.gradient_tolerance = o.step_tolerance = o.function_tolerance = 0;
  o.initial_lambda = 1e-9;  // aggressive start: rejections happen too
  LevenbergMarquardt<T> lm(o);
  std::vector<long> counts;
  counts.reserve(64);
  lm.callback = [&](const IterationRecord&) { counts.push_back(g_allocations.load()); };
  const long before = g_allocations.load();
  const Summary s = lm.solve(p);
  const long after = g_allocations.load();
  REQUIRE(s.iterations >= 10);
  REQUIRE(counts.size() == static_cast<std::size_t>(s.iterations));
  int accepted = 0, rejected = 0;
  for (const auto& r : s.trace) (r.accepted ? accepted : rejected)++;
  CHECK(accepted >= 3);
  CHECK(rejected >= 1);
  INFO("allocations during the solve: " << (after - before) << " (setup), per-iteration counts checked");
  CHECK(after - before > 0);  // the counter works: setup allocates
  for (std::size_t i = 1; i < counts.size(); ++i) CHECK(counts[i] == counts[0]);
}
