// Camera processing with a fake frame source: format conversion, drops, side-by-side stereo,
// pairing by time, rectification of a synthetic distorted rig; V4L2 errors without hardware.
#include <catch2/catch.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "furrow/common/error.hpp"
#include "furrow/drivers/camera/frames.hpp"
#include "furrow/drivers/camera/v4l2_camera.hpp"

using namespace furrow::drivers::camera;

namespace {

/// A YUYV camera: a known luma pattern, random chroma, padded lines, a few dropped sequences.
class FakeYuyvSource final : public FrameSource {
 public:
  FakeYuyvSource(int w, int h, int pad) : w_(w), h_(h), stride_(2 * w + pad), buf_(static_cast<std::size_t>(stride_) * h) {}
  std::vector<std::uint32_t> drop_after = {3, 7, 10};  // sequences skipped after these
  static std::uint8_t luma(int x, int y, std::uint32_t seq) { return static_cast<std::uint8_t>((x * 3 + y * 7 + seq * 11) & 0xFF); }
  std::optional<RawFrame> next(int) override {
    if (count_ >= 12) return std::nullopt;
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x) {
        buf_[static_cast<std::size_t>(y) * stride_ + 2 * x] = luma(x, y, seq_);
        buf_[static_cast<std::size_t>(y) * stride_ + 2 * x + 1] = static_cast<std::uint8_t>(rng_());
      }
    RawFrame f{buf_, PixelFormat::kYuyv, w_, h_, stride_, 1'000'000'000LL + seq_ * 33'333'333LL, seq_};
    ++count_;
    seq_ += 1;
    for (auto d : drop_after)
      if (f.sequence == d) seq_ += 1;
    return f;
  }

 private:
  int w_, h_, stride_;
  std::vector<std::uint8_t> buf_;
  std::uint32_t seq_ = 0, count_ = 0;
  std::mt19937 rng_{3};
};

}  // namespace

TEST_CASE("fake YUYV side-by-side stream: luma, split, drops", "[camera]") {
  FakeYuyvSource src(64, 24, 16);
  DropCounter drops;
  std::size_t frames = 0;
  while (auto raw = src.next(10)) {
    drops.update(raw->sequence);
    const GreyFrame g = toGrey(*raw);
    REQUIRE(g.image.type() == CV_8UC1);
    REQUIRE(g.image.cols == 64);
    bool exact = true;
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 64; ++x) exact &= g.image.at<std::uint8_t>(y, x) == FakeYuyvSource::luma(x, y, raw->sequence);
    CHECK(exact);
    const StereoFrame s = splitSideBySide(g);
    CHECK(s.left.image.cols == 32);
    CHECK(s.right.image.cols == 32);
    CHECK(s.right.image.at<std::uint8_t>(5, 0) == FakeYuyvSource::luma(32, 5, raw->sequence));
    CHECK(s.left.t_ns == raw->t_ns);
    ++frames;
  }
  CHECK(frames == 12);
  CHECK(drops.dropped() == 3);
  RawFrame shortf{std::span<const std::uint8_t>(), PixelFormat::kYuyv, 64, 24, 128, 0, 0};
  CHECK_THROWS_AS(toGrey(shortf), furrow::InvalidInput);
  GreyFrame odd{cv::Mat(4, 5, CV_8UC1, cv::Scalar(0)), 0, 0};
  CHECK_THROWS_AS(splitSideBySide(odd), furrow::InvalidInput);
}

TEST_CASE("ZED-size side-by-side split", "[camera]") {
  cv::Mat sbs(720, 2560, CV_8UC1);
  cv::randu(sbs, 0, 255);
  const auto s = splitSideBySide(GreyFrame{sbs, 5, 9});
  CHECK(s.left.image.size() == cv::Size(1280, 720));
  CHECK(cv::norm(s.left.image, sbs(cv::Rect(0, 0, 1280, 720)), cv::NORM_INF) == 0.0);
  CHECK(cv::norm(s.right.image, sbs(cv::Rect(1280, 0, 1280, 720)), cv::NORM_INF) == 0.0);
}

TEST_CASE("MJPEG frames decode to greyscale; bad data is rejected", "[camera]") {
  const std::string path = "/usr/share/doc/opencv-doc/examples/data/aloeL.jpg";
  const cv::Mat colour = cv::imread(path, cv::IMREAD_COLOR);
  REQUIRE_FALSE(colour.empty());
  std::vector<std::uint8_t> jpeg;
  REQUIRE(cv::imencode(".jpg", colour, jpeg));
  RawFrame f{jpeg, PixelFormat::kMjpeg, colour.cols, colour.rows, 0, 42, 1};
  const GreyFrame g = toGrey(f);
  const cv::Mat expected = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
  CHECK(cv::norm(g.image, expected, cv::NORM_INF) == 0.0);
  f.width += 2;
  CHECK_THROWS_AS(toGrey(f), furrow::InvalidInput);
  std::vector<std::uint8_t> junk(1000, 0x5A);
  RawFrame bad{junk, PixelFormat::kMjpeg, 10, 10, 0, 0, 0};
  CHECK_THROWS_AS(toGrey(bad), furrow::InvalidInput);
}

TEST_CASE("drop counter: gaps, 32-bit wrap, restarts", "[camera]") {
  DropCounter d;
  for (std::uint32_t s : {0u, 1u, 2u, 5u, 6u}) d.update(s);
  CHECK(d.dropped() == 2);
  DropCounter w;
  for (std::uint32_t s : {0xFFFFFFFEu, 0xFFFFFFFFu, 0u, 2u}) w.update(s);
  CHECK(w.dropped() == 1);
  DropCounter r;
  for (std::uint32_t s : {100u, 101u, 0u, 1u}) r.update(s);  // driver restarted its counter
  CHECK(r.dropped() == 0);
}

TEST_CASE("two free-running cameras are paired by time stamp", "[camera]") {
  StereoPairer p(5'000'000);  // ±5 ms
  const std::int64_t period = 33'333'333;
  for (int i = 0; i < 10; ++i) {
    p.pushLeft(GreyFrame{cv::Mat(), i * period, static_cast<std::uint32_t>(i)});
    if (i != 4) p.pushRight(GreyFrame{cv::Mat(), i * period + 2'000'000, static_cast<std::uint32_t>(i)});
  }
  std::vector<std::uint32_t> paired;
  while (auto s = p.pop()) {
    CHECK(std::abs(s->left.t_ns - s->right.t_ns) <= 5'000'000);
    CHECK(s->left.sequence == s->right.sequence);
    paired.push_back(s->left.sequence);
  }
  CHECK(paired.size() == 9);
  CHECK(p.unmatched() == 1);
}

TEST_CASE("rectification of a synthetic distorted, rotated rig puts matches on one row", "[camera]") {
  StereoCalibration c;
  c.size = cv::Size(1280, 720);
  c.K1 = cv::Matx33d(700, 0, 640, 0, 700, 360, 0, 0, 1);
  c.K2 = cv::Matx33d(705, 0, 630, 0, 703, 365, 0, 0, 1);
  c.D1 = (cv::Mat_<double>(1, 5) << -0.12, 0.03, 0.0008, -0.0005, 0.0);
  c.D2 = (cv::Mat_<double>(1, 5) << -0.10, 0.02, -0.0006, 0.0004, 0.0);
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.008, -0.017, 0.004), Rm;
  cv::Rodrigues(rvec, Rm);
  c.R = cv::Matx33d(Rm);
  c.T = cv::Vec3d(-0.12, 0.002, 0.001);  // right camera 12 cm to the right of the left one
  const StereoRectifier rect(c);
  CHECK(rect.baselineM() == Approx(cv::norm(c.T)).epsilon(1e-6));

  // a grid of points 3-6 m in front of the left camera, drawn as blobs in both images
  std::vector<cv::Point3d> pts;
  for (int i = -4; i <= 4; ++i)
    for (int j = -2; j <= 2; ++j) pts.emplace_back(0.45 * i, 0.35 * j, 3.0 + 0.3 * ((i + j + 10) % 10));
  std::vector<cv::Point2d> pl, pr;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), c.K1, c.D1, pl);
  cv::projectPoints(pts, rvec, c.T, c.K2, c.D2, pr);
  auto draw = [&](const std::vector<cv::Point2d>& p) {
    cv::Mat img(c.size, CV_8UC1, cv::Scalar(0));
    for (const auto& q : p) cv::circle(img, cv::Point(cvRound(q.x * 16), cvRound(q.y * 16)), 4 * 16, 255, cv::FILLED, cv::LINE_AA, 4);
    return img;
  };
  StereoFrame in{GreyFrame{draw(pl), 1, 1}, GreyFrame{draw(pr), 1, 1}};
  const StereoFrame out = rect.rectify(in);
  auto centroids = [](const cv::Mat& img) {
    cv::Mat bin, labels, stats, cents;
    cv::threshold(img, bin, 60, 255, cv::THRESH_BINARY);
    const int n = cv::connectedComponentsWithStats(bin, labels, stats, cents);
    std::vector<cv::Point2d> c;
    for (int k = 1; k < n; ++k) {  // intensity-weighted centroids
      double sw = 0, sx = 0, sy = 0;
      const cv::Rect box(stats.at<int>(k, 0), stats.at<int>(k, 1), stats.at<int>(k, 2), stats.at<int>(k, 3));
      for (int y = box.y; y < box.y + box.height; ++y)
        for (int x = box.x; x < box.x + box.width; ++x) {
          const double w = img.at<std::uint8_t>(y, x);
          sw += w, sx += w * x, sy += w * y;
        }
      c.emplace_back(sx / sw, sy / sw);
    }
    return c;
  };
  const auto cl = centroids(out.left.image), cr = centroids(out.right.image);
  const double f = rect.P1().at<double>(0, 0);
  const double B = rect.baselineM();
  // reference rectified positions from OpenCV's own point rectification with the same rig
  cv::Mat R1r, R2r, P1r, P2r, Qr;
  cv::stereoRectify(cv::Mat(c.K1), c.D1, cv::Mat(c.K2), c.D2, c.size, cv::Mat(c.R), cv::Mat(c.T), R1r, R2r, P1r, P2r, Qr,
                    cv::CALIB_ZERO_DISPARITY, 0.0);
  std::size_t checked = 0;
  double worst_row = 0, worst_disp = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    std::vector<cv::Point2d> ql;
    cv::undistortPoints(std::vector<cv::Point2d>{pl[k]}, ql, cv::Mat(c.K1), c.D1, R1r, P1r);
    auto nearest = [](const std::vector<cv::Point2d>& v, cv::Point2d q) {
      double best = 1e9;
      cv::Point2d b;
      for (const auto& p : v)
        if (cv::norm(p - q) < best) best = cv::norm(p - q), b = p;
      return std::pair{b, best};
    };
    const auto [bl, dl] = nearest(cl, ql[0]);
    if (dl > 2.0 || ql[0].x < 10 || ql[0].x > 1270 || ql[0].y < 10 || ql[0].y > 710) continue;  // off the valid area
    const double disparity = f * B / pts[k].z;
    const auto [br, dr] = nearest(cr, cv::Point2d(bl.x - disparity, bl.y));
    REQUIRE(dr < 3.0);
    worst_row = std::max(worst_row, std::abs(bl.y - br.y));
    worst_disp = std::max(worst_disp, std::abs((bl.x - br.x) - disparity));
    ++checked;
  }
  CHECK(checked > 30);
  CHECK(worst_row < 0.25);   // epipolar lines are rows
  CHECK(worst_disp < 0.35);  // disparity = f B / Z
  // unrectified, the same blobs are several pixels off the row
  double raw_row = 0;
  for (std::size_t k = 0; k < pts.size(); ++k) raw_row = std::max(raw_row, std::abs(pl[k].y - pr[k].y));
  CHECK(raw_row > 2.0);
}

TEST_CASE("V4L2 without hardware: clear errors", "[camera][linux]") {
  V4l2Config cfg;
  cfg.device = "/dev/video-furrow-missing";
  CHECK_THROWS_WITH(V4l2Camera(cfg), Catch::Contains("cannot open /dev/video-furrow-missing"));
  cfg.device = "/dev/null";
  CHECK_THROWS_WITH(V4l2Camera(cfg), Catch::Contains("is not a V4L2 device"));
  cfg.buffers = 1;
  CHECK_THROWS_AS(V4l2Camera(cfg), furrow::InvalidInput);
}
