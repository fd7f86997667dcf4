// ORB extraction with even distribution on real EuRoC images, and sparse stereo matching on the
// real Middlebury "Aloe" pair shipped by Debian's opencv-doc, against its ground-truth disparity.
#include <catch2/catch.hpp>

#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <filesystem>

#include "furrow/common/error.hpp"
#include "furrow/slam/asl_dataset.hpp"
#include "furrow/slam/orb_extractor.hpp"
#include "furrow/slam/stereo_matcher.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {
const fs::path kEuroc = fs::path(FURROW_SHARED_DATA_DIR) / "euroc_v101_micro";
const fs::path kAloe = "/usr/share/doc/opencv-doc/examples/data";

cv::Mat loadGray(const fs::path& p) {
  cv::Mat m = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
  REQUIRE_FALSE(m.empty());
  return m;
}
}  // namespace

TEST_CASE("ORB extractor: budget, even spread, determinism on a real EuRoC image", "[features]") {
  const auto ds = slam::loadAslDataset(kEuroc);
  const cv::Mat img = loadGray(ds.frames[40].left);
  slam::OrbParams params;  // 1200 features, 1.2, 8 levels, FAST 20 / 7
  slam::OrbExtractor ex(params);
  const slam::OrbFeatures f = ex.extract(img);
  INFO("features: " << f.keypoints.size());
  CHECK(f.keypoints.size() >= 1000);
  CHECK(f.keypoints.size() <= 1200);
  CHECK(f.descriptors.rows == int(f.keypoints.size()));
  CHECK(f.descriptors.cols == 32);
  // every pyramid level contributes, and points stay inside the image
  std::vector<int> per_level(8, 0);
  for (const auto& kp : f.keypoints) {
    REQUIRE(kp.octave >= 0);
    REQUIRE(kp.octave < 8);
    ++per_level[std::size_t(kp.octave)];
    CHECK(kp.pt.x >= 0);
    CHECK(kp.pt.y >= 0);
    CHECK(kp.pt.x < img.cols);
    CHECK(kp.pt.y < img.rows);
    CHECK(kp.angle >= 0);
    CHECK(kp.angle < 360);
  }
  for (int n : per_level) CHECK(n > 0);
  // Spread: our level-0 features cover more of a 12x8 grid than OpenCV's plain ORB with the
  // same budget, which clusters on the strongest texture.
  std::vector<cv::KeyPoint> ours0;
  for (const auto& kp : f.keypoints)
    if (kp.octave == 0) ours0.push_back(kp);
  auto plain = cv::ORB::create(int(ours0.size()), 1.2f, 1);
  std::vector<cv::KeyPoint> theirs;
  plain->detect(img, theirs);
  const double cov_ours = slam::gridCoverage(ours0, img.size(), 12, 8);
  const double cov_plain = slam::gridCoverage(theirs, img.size(), 12, 8);
  INFO("coverage ours " << cov_ours << " plain ORB " << cov_plain);
  CHECK(cov_ours > cov_plain);
  CHECK(cov_ours >= 0.75);
  // deterministic
  const slam::OrbFeatures g = ex.extract(img);
  REQUIRE(g.keypoints.size() == f.keypoints.size());
  CHECK(cv::norm(f.descriptors, g.descriptors, cv::NORM_HAMMING) == 0);
  // descriptors are repeatable: the next frame (50 ms later, MAV on the ground) matches well
  const cv::Mat img2 = loadGray(ds.frames[41].left);
  const slam::OrbFeatures h = ex.extract(img2);
  cv::BFMatcher bf(cv::NORM_HAMMING, true);
  std::vector<cv::DMatch> m;
  bf.match(f.descriptors, h.descriptors, m);
  int good = 0;
  for (const auto& d : m)
    if (d.distance < 50 && cv::norm(f.keypoints[std::size_t(d.queryIdx)].pt - h.keypoints[std::size_t(d.trainIdx)].pt) < 3.0)
      ++good;
  INFO("consistent matches " << good);
  CHECK(good > 500);
}

TEST_CASE("ORB extractor: bad and blank images", "[features]") {
  slam::OrbExtractor ex(slam::OrbParams{});
  CHECK_THROWS_AS(ex.extract(cv::Mat()), InvalidInput);
  CHECK_THROWS_AS(ex.extract(cv::Mat(100, 100, CV_8UC3, cv::Scalar::all(0))), InvalidInput);
  // a covered lens: no texture, no features, no error
  const slam::OrbFeatures blank = ex.extract(cv::Mat(376, 672, CV_8UC1, cv::Scalar(40)));
  CHECK(blank.keypoints.empty());
  CHECK(blank.descriptors.rows == 0);
  // tiny image
  CHECK(ex.extract(cv::Mat(20, 20, CV_8UC1, cv::Scalar(0))).keypoints.empty());
  slam::OrbParams bad;
  bad.scale_factor = 1.0;
  CHECK_THROWS_AS(slam::OrbExtractor(bad), InvalidInput);
}

TEST_CASE("stereo matching agrees with the Aloe ground-truth disparity", "[features][stereo]") {
  // Middlebury 2006 Aloe at full size (1282x1110); aloeGT.png holds the left disparity in
  // pixels of this size (0 = unknown).
  const cv::Mat L = loadGray(kAloe / "aloeL.jpg"), R = loadGray(kAloe / "aloeR.jpg");
  const cv::Mat gt = cv::imread((kAloe / "aloeGT.png").string(), cv::IMREAD_UNCHANGED);
  REQUIRE(gt.size() == L.size());
  slam::OrbParams params;
  params.n_features = 2000;
  slam::OrbExtractor exl(params), exr(params);
  const auto fl = exl.extract(L);
  const auto fr = exr.extract(R);
  slam::StereoMatcherParams sp;
  sp.fx = 1000.0;  // any bf: only the disparity range [0, bf / z_min] matters here
  sp.baseline_m = 1.0;
  sp.min_depth_m = 1000.0 / 300.0;  // disparities up to 300 px
  const auto m = slam::matchStereo(fl, exl.pyramid(), fr, exr.pyramid(), exl.scales(), sp);
  int checked = 0, within1 = 0, within3 = 0;
  for (std::size_t i = 0; i < fl.keypoints.size(); ++i) {
    if (m.depth_m[i] <= 0) continue;
    const cv::Point p(int(std::lround(fl.keypoints[i].pt.x)), int(std::lround(fl.keypoints[i].pt.y)));
    const int g = gt.at<uchar>(p);
    if (g == 0) continue;
    const double d = fl.keypoints[i].pt.x - m.u_right[i];
    ++checked;
    within1 += std::abs(d - g) <= 1.0;
    within3 += std::abs(d - g) <= 3.0;
  }
  INFO("matched " << m.matched << " of " << fl.keypoints.size() << ", checked " << checked << ", within 1 px "
                  << within1 << ", within 3 px " << within3);
  CHECK(m.matched > 500);
  CHECK(checked > 400);
  CHECK(double(within1) / checked > 0.9);
  CHECK(double(within3) / checked > 0.95);
}
