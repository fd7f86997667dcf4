// Rendering speed of furrow-sim at the Rosario resolution (672x376): one iteration renders a
// rectified stereo pair (left and right, noise included) at a pose along the sequence, single
// threaded (BM_StereoPair) and with the left/right images on two threads as furrow-sim does
// (BM_StereoPairTwoThreads); plus PNG encoding of a pair (BM_EncodePair/level; furrow-sim's
// default level 1 uses the Huffman-only strategy). The counter
// `pairs_per_s` is the rate; the issue asks for at least 30 pairs/s.
#include <benchmark/benchmark.h>

#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "furrow/sim/field.hpp"
#include "furrow/sim/renderer.hpp"
#include "furrow/sim/trajectory.hpp"
#include "furrow/sim/writers.hpp"

using namespace furrow;
using namespace furrow::sim;

namespace {

struct World {
  Scenario sc;
  Trajectory traj;
  Field field;
  StereoRig rig;
  World() : sc(makeScenario()), traj(sc), field(sc, traj.minFurrow(), traj.maxFurrow()), rig(stereoRig(sc)) {}
  static Scenario makeScenario() {
    Scenario s;
    s.duration_s = 120.0;
    return s;
  }
  // poses of frame i of a 120 s sequence at 15 Hz (visits rows and a headland turn)
  void poses(int i, SE3<double>& T0, SE3<double>& T1, Vec3<double>& rig_F, double& t) const {
    t = (i % 1800) / 15.0;
    const SE3<double> T_F_W(traj.R_WF().inverse(), Vec3<double>::Zero());
    const SE3<double> T_F_B = T_F_W * traj.sample(t).T_WB();
    T0 = T_F_B * rig.T_B_C0;
    T1 = T_F_B * rig.T_B_C1;
    rig_F = T_F_B * Vec3<double>(0.5 * (rig.T_B_C0.translation() + rig.T_B_C1.translation()));
  }
};

World& world() {
  static World w;
  return w;
}

void BM_StereoPair(benchmark::State& state) {
  World& w = world();
  Renderer left(w.field), right(w.field);
  cv::Mat a, b;
  int i = 0;
  for (auto _ : state) {
    SE3<double> T0, T1;
    Vec3<double> rig;
    double t;
    w.poses(i * 7, T0, T1, rig, t);
    left.render({T0}, rig, t, 2 * i, a);
    right.render({T1}, rig, t, 2 * i + 1, b);
    benchmark::DoNotOptimize(a.data);
    benchmark::DoNotOptimize(b.data);
    ++i;
  }
  state.counters["pairs_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_StereoPair)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(5.0);

void BM_StereoPairTwoThreads(benchmark::State& state) {
  World& w = world();
  Renderer left(w.field), right(w.field);
  cv::Mat a, b;
  int i = 0;
  for (auto _ : state) {
    SE3<double> T0, T1;
    Vec3<double> rig;
    double t;
    w.poses(i * 7, T0, T1, rig, t);
    std::thread th([&] { right.render({T1}, rig, t, 2 * i + 1, b); });
    left.render({T0}, rig, t, 2 * i, a);
    th.join();
    benchmark::DoNotOptimize(a.data);
    ++i;
  }
  state.counters["pairs_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_StereoPairTwoThreads)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(5.0);

void BM_EncodePair(benchmark::State& state) {
  World& w = world();
  Renderer left(w.field);
  cv::Mat a;
  SE3<double> T0, T1;
  Vec3<double> rig;
  double t;
  w.poses(100, T0, T1, rig, t);
  left.render({T0}, rig, t, 1, a);
  std::vector<uchar> buf;
  const int level = static_cast<int>(state.range(0));
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY,
                                   level <= 1 ? cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY : cv::IMWRITE_PNG_STRATEGY_DEFAULT};
  for (auto _ : state) {
    cv::imencode(".png", a, buf, params);
    cv::imencode(".png", a, buf, params);
    benchmark::DoNotOptimize(buf.data());
  }
  state.counters["pairs_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["bytes_per_image"] = static_cast<double>(buf.size());
}
BENCHMARK(BM_EncodePair)->Arg(1)->Arg(6)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
