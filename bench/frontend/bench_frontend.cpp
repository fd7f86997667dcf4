// furrow-bench-frontend: cost of ORB extraction (1200 features, 8 levels) and stereo matching
// per stereo frame on real EuRoC V1_01 images, at their size (752x480) and at the Rosario size
// (672x376), with OpenCV's cv::ORB (same budget, 8 levels) as the peer.
// OpenCV runs single-threaded here (cv::setNumThreads(1)) so that both sides use one core.
// The EuRoC pair is not rectified, so few stereo matches survive; the frame benchmark measures
// the cost of the stereo front end, its match count is not a quality figure (the tests check
// matching quality on a rectified pair with ground truth).
//   furrow-bench-frontend [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <filesystem>

#include "furrow/slam/asl_dataset.hpp"
#include "furrow/slam/orb_extractor.hpp"
#include "furrow/slam/stereo_matcher.hpp"

namespace {

struct Pair {
  cv::Mat left, right;
};

const Pair& images(bool rosario_size) {
  static Pair full, small;
  static bool loaded = false;
  if (!loaded) {
    const auto ds = furrow::slam::loadAslDataset(std::filesystem::path(FURROW_SHARED_DATA_DIR) / "euroc_v101_micro");
    full.left = cv::imread(ds.frames[40].left.string(), cv::IMREAD_GRAYSCALE);
    full.right = cv::imread(ds.frames[40].right.string(), cv::IMREAD_GRAYSCALE);
    cv::resize(full.left, small.left, {672, 376}, 0, 0, cv::INTER_AREA);
    cv::resize(full.right, small.right, {672, 376}, 0, 0, cv::INTER_AREA);
    loaded = true;
  }
  return rosario_size ? small : full;
}

void BM_FurrowOrb(benchmark::State& st) {
  const Pair& p = images(st.range(0) == 1);
  furrow::slam::OrbExtractor ex(furrow::slam::OrbParams{});
  std::size_t n = 0;
  for (auto _ : st) {
    auto f = ex.extract(p.left);
    n = f.keypoints.size();
    benchmark::DoNotOptimize(f.descriptors.data);
  }
  st.counters["features"] = double(n);
}

void BM_OpenCvOrb(benchmark::State& st) {
  const Pair& p = images(st.range(0) == 1);
  auto orb = cv::ORB::create(1200, 1.2f, 8, 19, 0, 2, cv::ORB::FAST_SCORE, 31, 20);
  std::size_t n = 0;
  for (auto _ : st) {
    std::vector<cv::KeyPoint> kps;
    cv::Mat d;
    orb->detectAndCompute(p.left, cv::noArray(), kps, d);
    n = kps.size();
    benchmark::DoNotOptimize(d.data);
  }
  st.counters["features"] = double(n);
}

void BM_FurrowStereoFrame(benchmark::State& st) {
  // One stereo frame's front end: two extractions and the stereo matching.
  const Pair& p = images(st.range(0) == 1);
  furrow::slam::OrbExtractor exl(furrow::slam::OrbParams{}), exr(furrow::slam::OrbParams{});
  furrow::slam::StereoMatcherParams sp;
  sp.fx = 435.0;
  sp.baseline_m = 0.11;
  int matched = 0;
  for (auto _ : st) {
    const auto fl = exl.extract(p.left);
    const auto fr = exr.extract(p.right);
    const auto m = furrow::slam::matchStereo(fl, exl.pyramid(), fr, exr.pyramid(), exl.scales(), sp);
    matched = m.matched;
    benchmark::DoNotOptimize(m.depth_m.data());
  }
  st.counters["stereo_matches"] = matched;
}

}  // namespace

BENCHMARK(BM_FurrowOrb)->Arg(0)->Arg(1)->ArgName("rosario_size")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenCvOrb)->Arg(0)->Arg(1)->ArgName("rosario_size")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FurrowStereoFrame)->Arg(0)->Arg(1)->ArgName("rosario_size")->Unit(benchmark::kMillisecond);
int main(int argc, char** argv) {
  cv::setNumThreads(1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
