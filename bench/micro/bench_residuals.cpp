// Cost of one residual evaluation through the cost-functor entry point (what the solver calls),
// with and without Jacobians, in double and float. Each iteration evaluates one of 256
// precomputed (pose, point / fix) inputs in turn so that nothing is constant-folded and the
// inputs come from L1 like in a solver's linearisation loop.
//
//   build-res/bench/furrow-bench-micro --benchmark_filter='^Residual/'
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "furrow/residuals/gnss_position.hpp"
#include "furrow/residuals/priors.hpp"
#include "furrow/residuals/reprojection.hpp"

namespace {

using namespace furrow;
constexpr int kN = 256;

template <typename T>
struct Inputs {
  std::vector<std::array<T, 7>> pose;
  std::vector<std::array<T, 3>> point;
  std::vector<std::array<T, 4>> rot;
  std::vector<std::array<T, 3>> vec;
};

template <typename T>
const Inputs<T>& inputs() {
  static const Inputs<T> in = [] {
    Inputs<T> out;
    std::mt19937 gen(7u);
    std::normal_distribution<double> nd(0.0, 1.0);
    Mat3<T> R_B_C;
    R_B_C << T(0), T(0), T(1), T(-1), T(0), T(0), T(0), T(-1), T(0);
    const SE3<T> T_B_C(SO3<T>::fromMatrix(R_B_C), Vec3<T>(T(0.2), T(0.06), T(0.35)));
    for (int i = 0; i < kN; ++i) {
      const SE3<T> X(SO3<T>::exp(Vec3<T>(T(0.05 * nd(gen)), T(0.05 * nd(gen)), T(3.0 * nd(gen)))),
                     Vec3<T>(T(20 * nd(gen)), T(20 * nd(gen)), T(0.3 * nd(gen))));
      const Vec3<T> p_C(T(1.5 * nd(gen)), T(0.5 * nd(gen)), T(4.0 + 2.0 * std::abs(nd(gen))));
      const Vec3<T> p_W = X * (T_B_C * p_C);
      std::array<T, 7> pb;
      X.toData(pb.data());
      out.pose.push_back(pb);
      out.point.push_back({p_W.x(), p_W.y(), p_W.z()});
      const SO3<T> R = SO3<T>::exp(Vec3<T>(T(0.01 * nd(gen)), T(0.01 * nd(gen)), T(nd(gen))));
      out.rot.push_back({R.data()[0], R.data()[1], R.data()[2], R.data()[3]});
      out.vec.push_back({T(nd(gen)), T(nd(gen)), T(nd(gen))});
    }
    return out;
  }();
  return in;
}

template <typename T>
SE3<T> benchExtrinsic() {
  Mat3<T> R_B_C;
  R_B_C << T(0), T(0), T(1), T(-1), T(0), T(0), T(0), T(-1), T(0);
  return SE3<T>(SO3<T>::fromMatrix(R_B_C), Vec3<T>(T(0.2), T(0.06), T(0.35)));
}

// Runs functor f over the inputs; `param_of(i, b)` gives block b's storage for input i.
template <typename F, typename ParamOf>
void runEvaluate(benchmark::State& state, const F& f, ParamOf param_of, bool with_jacobians) {
  using T = typename F::Scalar;
  constexpr int nb = int(F::kBlocks.size());
  T residual[F::kResidualDim];
  T jac_storage[nb][F::kResidualDim * 6];
  T* jacs[nb];
  for (int b = 0; b < nb; ++b) jacs[b] = jac_storage[b];
  int i = 0;
  for (auto _ : state) {
    const T* params[nb];
    for (int b = 0; b < nb; ++b) params[b] = param_of(i, b);
    const bool ok = f.evaluate(params, residual, with_jacobians ? jacs : nullptr);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(residual);
    if (with_jacobians) benchmark::DoNotOptimize(jac_storage);
    benchmark::ClobberMemory();
    i = (i + 1) & (kN - 1);
  }
  state.SetItemsProcessed(state.iterations());
}

template <typename T>
const char* scalarName() {
  return std::is_same_v<T, float> ? "float" : "double";
}

template <typename T>
void registerAll() {
  const auto cam = camera::StereoPinhole<T>::rosario();
  const SE3<T> T_B_C = benchExtrinsic<T>();
  const SE3<T> T_W_B0(SO3<T>::exp(Vec3<T>(T(0.01), T(0.0), T(0.4))), Vec3<T>(T(1), T(2), T(0)));
  const Vec3<T> lever(T(0.3), T(0), T(1.2)), z(T(10), T(-5), T(0.5));
  const SO3<T> R_A0_W = SO3<T>::exp(Vec3<T>(T(0), T(0), T(0.8)));

  const auto pose_point = [](int i, int b) -> const T* {
    return b == 0 ? inputs<T>().pose[i].data() : inputs<T>().point[i].data();
  };
  const auto pose_rot_vec = [](int i, int b) -> const T* {
    return b == 0 ? inputs<T>().pose[i].data() : (b == 1 ? inputs<T>().rot[i].data() : inputs<T>().vec[i].data());
  };
  const auto pose_vec = [](int i, int b) -> const T* {
    return b == 0 ? inputs<T>().pose[i].data() : inputs<T>().vec[i].data();
  };
  const auto pose_only = [](int i, int) -> const T* { return inputs<T>().pose[i].data(); };
  const auto rot_only = [](int i, int) -> const T* { return inputs<T>().rot[i].data(); };
  const auto vec_only = [](int i, int) -> const T* { return inputs<T>().vec[i].data(); };

  const auto reg = [](const std::string& name, auto functor, auto param_of) {
    for (const bool jac : {false, true}) {
      const std::string full = "Residual/" + name + "/" + scalarName<T>() + (jac ? "/jac" : "/nojac");
      benchmark::RegisterBenchmark(full.c_str(), [functor, param_of, jac](benchmark::State& s) {
        runEvaluate(s, functor, param_of, jac);
      });
    }
  };
  // Observations: the projection of the input point, so the residuals are realistic.
  reg("StereoReprojection", residuals::StereoReprojection<T>(cam, T_B_C, Vec3<T>(T(330), T(190), T(320))),
      pose_point);
  reg("MonoReprojection", residuals::MonoReprojection<T>(cam, T_B_C, Vec2<T>(T(330), T(190))), pose_point);
  reg("GnssPosition", residuals::GnssPosition<T>(z, lever, T_W_B0, R_A0_W), pose_only);
  reg("GnssPositionAlignment", residuals::GnssPositionAlignment<T>(z, lever, T_W_B0), pose_rot_vec);
  reg("GnssPositionBias", residuals::GnssPositionBias<T>(z, lever, T_W_B0, R_A0_W), pose_vec);
  reg("GnssPositionAlignmentBias", residuals::GnssPositionAlignmentBias<T>(z, lever, T_W_B0), pose_rot_vec);
  reg("PosePrior", residuals::PosePrior<T>(SE3<T>(R_A0_W, z)), pose_only);
  reg("RotationPrior", residuals::RotationPrior<T>(R_A0_W), rot_only);
  reg("Vec3Prior", residuals::Vec3Prior<T>(z), vec_only);
}

const int registered = [] {
  registerAll<double>();
  registerAll<float>();
  return 0;
}();

}  // namespace
