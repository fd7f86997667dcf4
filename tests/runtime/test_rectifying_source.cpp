// Rectification of the unrectified EuRoC rig: the rectified rig (baseline, intrinsics, T_B_C of
// the rectified left camera), row alignment of real stereo matches, and the RectifyingSource.
#include <catch2/catch.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>

#include <algorithm>
#include <deque>
#include <filesystem>

#include "furrow/common/error.hpp"
#include "furrow/slam/asl_source.hpp"
#include "furrow/slam/config.hpp"
#include "furrow/slam/orb_extractor.hpp"
#include "furrow/slam/rectifying_source.hpp"
#include "furrow/slam/stereo_matcher.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {
const fs::path kEuroc = fs::path(FURROW_SHARED_DATA_DIR) / "euroc_v101_micro";
const fs::path kEurocRig = fs::path(FURROW_SOURCE_DIR) / "configs/euroc.yaml";

/// Row offsets |v_l - v_r| [px] of ORB matches between a pair found without any row constraint
/// (brute-force Hamming, cross-checked, distance <= 50), positions in level-0 pixels.
std::vector<double> rowOffsets(const cv::Mat& left, const cv::Mat& right) {
  slam::OrbExtractor ex{slam::OrbParams{}};
  const slam::OrbFeatures fl = ex.extract(left);
  const slam::OrbFeatures fr = ex.extract(right);
  cv::BFMatcher bf(cv::NORM_HAMMING, true);
  std::vector<cv::DMatch> m;
  bf.match(fl.descriptors, fr.descriptors, m);
  std::vector<double> dv;
  for (const auto& x : m) {
    if (x.distance > 50) continue;
    const auto& a = fl.keypoints[x.queryIdx];
    const auto& b = fr.keypoints[x.trainIdx];
    if (a.octave > 2 || b.octave > 2) continue;  // precise positions only
    const double du = a.pt.x - b.pt.x;
    if (du < 0 || du > 120) continue;  // plausible disparities
    dv.push_back(std::abs(a.pt.y - b.pt.y));
  }
  return dv;
}
double median(std::vector<double> v) {
  REQUIRE(!v.empty());
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// A source replaying a list of events.
class ListSource : public slam::SensorSource {
 public:
  explicit ListSource(std::deque<slam::SensorEvent> e) : e_(std::move(e)) {}
  std::optional<slam::SensorEvent> next() override {
    if (e_.empty()) return std::nullopt;
    slam::SensorEvent x = std::move(e_.front());
    e_.pop_front();
    return x;
  }
  std::int64_t expectedFrames() const override { return 42; }

 private:
  std::deque<slam::SensorEvent> e_;
};
}  // namespace

TEST_CASE("rectified EuRoC rig: baseline, intrinsics, rectified left camera pose", "[rectify]") {
  const slam::RigConfig rig = slam::loadRigConfig(kEurocRig);
  REQUIRE_FALSE(rig.rectified());
  const slam::StereoRectification rect(rig);
  const slam::RigConfig& r = rect.rectifiedRig();
  CHECK(r.rectified());
  CHECK(r.baseline_m == Approx(0.110).margin(0.001));
  CHECK(r.baseline_m == Approx(rig.T_c1_c2->translation().norm()).epsilon(1e-9));
  CHECK(r.left.fx == r.left.fy);
  CHECK(r.right.fx == r.left.fx);
  CHECK(r.right.cx == r.left.cx);
  CHECK(r.left.fx > 300);
  CHECK(r.left.fx < 600);
  CHECK(r.width == 752);
  CHECK(r.imu_rate_hz == rig.imu_rate_hz);
  CHECK(slam::rectifiedRig(rig).baseline_m == r.baseline_m);
  CHECK(slam::rectifiedRig(r).left.fx == r.left.fx);  // a rectified rig is returned as it is

  // T_B_Crect = T_B_C1 (R1ᵀ, 0): same centre, rotated by the (small) rectification rotation
  CHECK((r.T_B_C.translation() - rig.T_B_C.translation()).norm() < 1e-12);
  const double angle_deg = (rig.T_B_C.so3().inverse() * r.T_B_C.so3()).log().norm() * 180 / M_PI;
  CHECK(angle_deg > 0.05);
  CHECK(angle_deg < 3.0);
  // the rectified right camera, b along the rectified x axis, is where cam1 is (its sensor.yaml)
  const auto ds = slam::loadAslDataset(kEuroc, {.max_pair_dt_ns = 1'000'000, .load_ground_truth = false});
  const Vec3<double> c2 = r.T_B_C * Vec3<double>(r.baseline_m, 0, 0);
  CHECK((c2 - ds.cam1.T_B_C.translation()).norm() < 1e-5);

  // a body point seen by the distorted left camera lands, after undistortion + R1 + P1, on the
  // pixel the rectified rig predicts from T_B_Crect
  std::vector<cv::Point3d> pc1;
  std::vector<Vec3<double>> pb;
  for (double x : {-1.5, 0.0, 1.2})
    for (double y : {-1.0, 0.3, 0.9})
      for (double z : {2.0, 6.0}) {
        const Vec3<double> p_c1(x, y, z);
        pc1.emplace_back(x, y, z);
        pb.push_back(rig.T_B_C * p_c1);
      }
  const cv::Matx33d K1(rig.left.fx, 0, rig.left.cx, 0, rig.left.fy, rig.left.cy, 0, 0, 1);
  const cv::Mat D1 = (cv::Mat_<double>(1, 4) << rig.left.k1, rig.left.k2, rig.left.p1, rig.left.p2);
  std::vector<cv::Point2d> distorted, rectified;
  cv::projectPoints(pc1, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K1, D1, distorted);
  cv::Matx33d R1;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R1(i, j) = rect.R_rect_c1()(i, j);
  const cv::Matx34d P1(r.left.fx, 0, r.left.cx, 0, 0, r.left.fy, r.left.cy, 0, 0, 0, 1, 0);
  cv::undistortPoints(distorted, rectified, K1, D1, R1, P1,
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  double worst_px = 0;
  for (std::size_t i = 0; i < pb.size(); ++i) {
    const Vec3<double> p = r.T_B_C.inverse() * pb[i];
    const double u = r.left.fx * p.x() / p.z() + r.left.cx, v = r.left.fy * p.y() / p.z() + r.left.cy;
    worst_px = std::max(worst_px, std::hypot(u - rectified[i].x, v - rectified[i].y));
  }
  INFO("worst reprojection difference " << worst_px << " px");
  CHECK(worst_px < 0.05);
}

TEST_CASE("rectified EuRoC pairs are row-aligned; stereo matching finds more matches", "[rectify]") {
  const slam::RigConfig rig = slam::loadRigConfig(kEurocRig);
  const slam::StereoRectification rect(rig);
  const slam::RigConfig& r = rect.rectifiedRig();
  slam::AslSourceOptions opt;
  opt.max_frames = 41;
  slam::AslSource src(kEuroc, opt);
  std::optional<slam::StereoImages> raw;
  while (auto e = src.next())
    if (auto* s = std::get_if<slam::StereoImages>(&*e)) raw = std::move(*s);
  REQUIRE(raw.has_value());
  const slam::StereoImages rc = rect.rectify(*raw);
  CHECK(rc.t_ns == raw->t_ns);
  CHECK(rc.left.size() == raw->left.size());
  CHECK(rc.left.type() == CV_8UC1);

  const std::vector<double> dv_raw = rowOffsets(raw->left, raw->right);
  const std::vector<double> dv_rect = rowOffsets(rc.left, rc.right);
  const double med_raw = median(dv_raw), med_rect = median(dv_rect);
  std::size_t within1 = 0;
  for (double d : dv_rect) within1 += d <= 1.0;
  INFO("matches raw " << dv_raw.size() << " median |dv| " << med_raw << " px; rectified " << dv_rect.size()
                      << " median |dv| " << med_rect << " px, within 1 px " << within1);
  CHECK(dv_rect.size() > 100);
  CHECK(med_rect < 0.6);
  CHECK(med_raw > 2.0);  // EuRoC's raw rows differ by several pixels (cy 248 vs 255, distortion)
  CHECK(double(within1) > 0.7 * double(dv_rect.size()));  // the rest: wrong matches on repeated texture

  // the row-band stereo matcher on the rectified pair
  slam::OrbExtractor exl{r.orb}, exr{r.orb};
  const auto fl = exl.extract(rc.left);
  const auto fr = exr.extract(rc.right);
  slam::StereoMatcherParams mp;
  mp.fx = r.left.fx;
  mp.baseline_m = r.baseline_m;
  const slam::StereoMatches m = slam::matchStereo(fl, exl.pyramid(), fr, exr.pyramid(), exl.scales(), mp);
  const auto fl_raw = exl.extract(raw->left);
  const auto fr_raw = exr.extract(raw->right);
  const slam::StereoMatches m_raw = slam::matchStereo(fl_raw, exl.pyramid(), fr_raw, exr.pyramid(), exl.scales(), mp);
  INFO("matchStereo: rectified " << m.matched << ", raw " << m_raw.matched);
  CHECK(m.matched > 200);
  CHECK(m.matched > m_raw.matched);
  // V1_01's room: depths of a few metres
  std::vector<double> depth;
  for (float z : m.depth_m)
    if (z > 0) depth.push_back(z);
  const double med_depth = median(depth);
  CHECK(med_depth > 1.0);
  CHECK(med_depth < 10.0);
}

TEST_CASE("RectifyingSource rectifies pairs and passes the other events through", "[rectify]") {
  const slam::RigConfig rig = slam::loadRigConfig(kEurocRig);
  slam::AslSourceOptions opt;
  opt.max_frames = 3;
  auto inner = std::make_unique<slam::AslSource>(kEuroc, opt);
  slam::AslSource reference(kEuroc, opt);
  const slam::StereoRectification rect(rig);
  auto src = slam::rectifiedSource(std::move(inner), rig);
  CHECK(src->expectedFrames() == 3);
  int frames = 0, imu = 0;
  while (auto e = src->next()) {
    auto want = reference.next();
    REQUIRE(want.has_value());
    REQUIRE(e->index() == want->index());
    CHECK(slam::eventTime(*e) == slam::eventTime(*want));
    if (const auto* s = std::get_if<slam::StereoImages>(&*e)) {
      ++frames;
      const slam::StereoImages expect = rect.rectify(std::get<slam::StereoImages>(*want));
      CHECK(cv::norm(s->left, expect.left, cv::NORM_INF) == 0);
      CHECK(cv::norm(s->right, expect.right, cv::NORM_INF) == 0);
      CHECK(cv::norm(s->left, std::get<slam::StereoImages>(*want).left, cv::NORM_L1) > 0);
    }
    imu += std::holds_alternative<imu::ImuSampled>(*e);
  }
  CHECK(frames == 3);
  CHECK(imu > 0);
  CHECK_FALSE(reference.next().has_value());

  // a pair of the wrong size becomes a SourceProblem; the stream goes on
  std::deque<slam::SensorEvent> list;
  list.emplace_back(slam::StereoImages{5, cv::Mat(10, 10, CV_8UC1), cv::Mat(10, 10, CV_8UC1)});
  list.emplace_back(imu::ImuSampled{6, Vec3<double>::Zero(), Vec3<double>(0, 0, 9.81)});
  slam::RectifyingSource rs(std::make_unique<ListSource>(std::move(list)), rig);
  CHECK(rs.expectedFrames() == 42);
  auto e1 = rs.next();
  REQUIRE(e1.has_value());
  REQUIRE(std::holds_alternative<slam::SourceProblem>(*e1));
  CHECK(std::get<slam::SourceProblem>(*e1).t_ns == 5);
  CHECK_THAT(std::get<slam::SourceProblem>(*e1).message, Catch::Contains("752x480"));
  auto e2 = rs.next();
  REQUIRE(e2.has_value());
  CHECK(std::holds_alternative<imu::ImuSampled>(*e2));
  CHECK_FALSE(rs.next().has_value());

  // a rectified rig needs no wrapper
  slam::AslSource plain(kEuroc, opt);
  const slam::SensorSource* before = &plain;
  auto same = slam::rectifiedSource(std::make_unique<slam::AslSource>(kEuroc, opt), rect.rectifiedRig());
  CHECK(dynamic_cast<slam::RectifyingSource*>(same.get()) == nullptr);
  CHECK(before != same.get());
}

TEST_CASE("rectification rejects impossible rigs with a clear message", "[rectify]") {
  slam::RigConfig rig = slam::loadRigConfig(kEurocRig);
  SECTION("zero baseline") {
    rig.T_c1_c2 = SE3d(rig.T_c1_c2->so3(), Vec3<double>::Zero());
    CHECK_THROWS_WITH(slam::StereoRectification(rig), Catch::Contains("euroc.yaml") && Catch::Contains("baseline"));
  }
  SECTION("right camera on the left") {
    rig.T_c1_c2 = SE3d(rig.T_c1_c2->so3(), Vec3<double>(-0.11, 0, 0));
    CHECK_THROWS_WITH(slam::StereoRectification(rig), Catch::Contains("+x side"));
  }
  SECTION("no image size") {
    rig.width = 0;
    CHECK_THROWS_WITH(slam::StereoRectification(rig), Catch::Contains("Camera.width"));
  }
  SECTION("bad focal length") {
    rig.right.fx = -1;
    CHECK_THROWS_AS(slam::StereoRectification(rig), InvalidInput);
  }
  SECTION("alpha") {
    CHECK_THROWS_AS(slam::StereoRectification(rig, 1.5), InvalidInput);
  }
  SECTION("distortion only, no T_c1_c2: the baseline comes from Stereo.b") {
    rig.T_c1_c2.reset();
    const slam::StereoRectification r(rig);
    CHECK(r.rectifiedRig().baseline_m == Approx(rig.baseline_m).epsilon(1e-9));
  }
}
