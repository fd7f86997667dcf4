// IMU preintegration and inertial residuals: cost per IMU sample (float, double), per residual
// evaluation with and without Jacobians, bias random-walk residual, merge.
//   furrow-bench-micro --benchmark_filter='Imu|Inertial|BiasRandomWalk'
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "furrow/residuals/bias_random_walk.hpp"
#include "furrow/residuals/inertial.hpp"

using namespace furrow;
using furrow::imu::ImuNoise;
using furrow::imu::ImuPreintegration;
using furrow::imu::ImuSample;

namespace {

constexpr TimeNs kPeriod = 5'000'000;  // 200 Hz

template <typename T>
std::vector<ImuSample<T>> makeSamples(int n) {
  std::vector<ImuSample<T>> s;
  for (int k = 0; k <= n; ++k) {
    const double t = k * kPeriod * 1e-9;
    ImuSample<double> x;
    x.t_ns = k * kPeriod;
    x.gyro = Vec3<double>(0.5 * std::sin(2 * t), 0.8 * std::cos(1.5 * t), 0.3);
    x.accel = Vec3<double>(1.0 + std::sin(3 * t), -0.5 * std::cos(t), 9.81);
    s.push_back(x.cast<T>());
  }
  return s;
}

// Preintegrating 200 samples (1 s at 200 Hz) between two keyframes; the counter is per sample.
template <typename T>
void BM_ImuPreintegrate(benchmark::State& state) {
  const int n = 200;
  const auto samples = makeSamples<T>(n);
  const Vec3<T> bg(T(0.01), T(0), T(-0.01)), ba(T(0.1), T(0.05), T(0));
  for (auto _ : state) {
    auto pre = ImuPreintegration<T>::fromSamples(samples, 0, n * kPeriod, ImuNoise<T>::euroc(), bg, ba);
    benchmark::DoNotOptimize(pre.covariance().data());
  }
  state.counters["per_sample"] =
      benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK_TEMPLATE(BM_ImuPreintegrate, float);
BENCHMARK_TEMPLATE(BM_ImuPreintegrate, double);

// Re-integration at a new bias (same work as integrating, no sample search).
template <typename T>
void BM_ImuReintegrate(benchmark::State& state) {
  const int n = 200;
  auto pre = ImuPreintegration<T>::fromSamples(makeSamples<T>(n), 0, n * kPeriod, ImuNoise<T>::euroc(),
                                               Vec3<T>::Zero(), Vec3<T>::Zero());
  T b = T(0);
  for (auto _ : state) {
    b += T(1e-6);
    pre.reintegrate(Vec3<T>(b, T(0), T(0)), Vec3<T>::Zero());
    benchmark::DoNotOptimize(pre.covariance().data());
  }
  state.counters["per_sample"] =
      benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK_TEMPLATE(BM_ImuReintegrate, double);

// Merging two 0.5 s preintegrations (includes copying the first and its stored intervals).
void BM_ImuMerge(benchmark::State& state) {
  const auto samples = makeSamples<double>(200);
  const auto a = ImuPreintegration<double>::fromSamples(samples, 0, 100 * kPeriod, ImuNoise<double>::euroc(),
                                                        Vec3<double>::Zero(), Vec3<double>::Zero());
  const auto b = ImuPreintegration<double>::fromSamples(samples, 100 * kPeriod, 200 * kPeriod,
                                                        ImuNoise<double>::euroc(), Vec3<double>::Zero(),
                                                        Vec3<double>::Zero());
  for (auto _ : state) {
    auto m = ImuPreintegration<double>::merge(a, b);
    benchmark::DoNotOptimize(m.covariance().data());
  }
}
BENCHMARK(BM_ImuMerge);

// One inertial residual evaluation through the cost-functor API, with all six Jacobians or none.
template <typename T, bool kJacobians>
void BM_InertialResidual(benchmark::State& state) {
  const auto pre = ImuPreintegration<T>::fromSamples(makeSamples<T>(100), 0, 100 * kPeriod, ImuNoise<T>::euroc(),
                                                     Vec3<T>::Zero(), Vec3<T>::Zero());
  const residuals::InertialResidual<T> res(pre);
  T pi[7], pj[7];
  SE3<T>(SO3<T>::exp(Vec3<T>(T(0.1), T(0.2), T(0.3))), Vec3<T>(T(1), T(2), T(3))).toData(pi);
  SE3<T>(SO3<T>::exp(Vec3<T>(T(0.2), T(0.1), T(0.5))), Vec3<T>(T(1.5), T(2), T(2.5))).toData(pj);
  const Vec3<T> vi(T(1), T(0), T(0)), vj(T(1.2), T(0.1), T(0)), bg(T(1e-3), T(0), T(0)), ba(T(0), T(1e-2), T(0));
  const T* params[6] = {pi, vi.data(), bg.data(), ba.data(), pj, vj.data()};
  T r[9], j0[54], j1[27], j2[27], j3[27], j4[54], j5[27];
  T* jac[6] = {j0, j1, j2, j3, j4, j5};
  for (auto _ : state) {
    const bool ok = res.evaluate(params, r, kJacobians ? jac : nullptr);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(j0);
    benchmark::ClobberMemory();
  }
}
BENCHMARK_TEMPLATE(BM_InertialResidual, double, false);
BENCHMARK_TEMPLATE(BM_InertialResidual, double, true);
BENCHMARK_TEMPLATE(BM_InertialResidual, float, false);
BENCHMARK_TEMPLATE(BM_InertialResidual, float, true);

template <bool kJacobians>
void BM_BiasRandomWalkResidual(benchmark::State& state) {
  const residuals::BiasRandomWalkResidual<double> res(ImuNoise<double>::euroc(), 0.5);
  const Vec3<double> a(1e-3, 2e-3, 3e-3), b(1e-2, 2e-2, 3e-2), c(2e-3, 1e-3, 0), d(0, 1e-2, 2e-2);
  const double* params[4] = {a.data(), b.data(), c.data(), d.data()};
  double r[6], j0[18], j1[18], j2[18], j3[18];
  double* jac[4] = {j0, j1, j2, j3};
  for (auto _ : state) {
    const bool ok = res.evaluate(params, r, kJacobians ? jac : nullptr);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(j0);
    benchmark::ClobberMemory();
  }
}
BENCHMARK_TEMPLATE(BM_BiasRandomWalkResidual, false);
BENCHMARK_TEMPLATE(BM_BiasRandomWalkResidual, true);

}  // namespace
