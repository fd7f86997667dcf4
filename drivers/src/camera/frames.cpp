#include "furrow/drivers/camera/frames.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "furrow/common/error.hpp"

namespace furrow::drivers::camera {

GreyFrame toGrey(const RawFrame& f) {
  GreyFrame g;
  g.t_ns = f.t_ns;
  g.sequence = f.sequence;
  if (f.width <= 0 || f.height <= 0) throw InvalidInput("camera: frame without a size");
  switch (f.format) {
    case PixelFormat::kYuyv: {
      const int stride = f.stride_bytes > 0 ? f.stride_bytes : 2 * f.width;
      if (stride < 2 * f.width || f.data.size() < static_cast<std::size_t>(stride) * (f.height - 1) + 2 * f.width)
        throw InvalidInput("camera: YUYV buffer too short");
      const cv::Mat yuyv(f.height, f.width, CV_8UC2, const_cast<std::uint8_t*>(f.data.data()), stride);
      cv::cvtColor(yuyv, g.image, cv::COLOR_YUV2GRAY_YUYV);
      break;
    }
    case PixelFormat::kGrey: {
      const int stride = f.stride_bytes > 0 ? f.stride_bytes : f.width;
      if (stride < f.width || f.data.size() < static_cast<std::size_t>(stride) * (f.height - 1) + f.width)
        throw InvalidInput("camera: GREY buffer too short");
      g.image = cv::Mat(f.height, f.width, CV_8UC1, const_cast<std::uint8_t*>(f.data.data()), stride).clone();
      break;
    }
    case PixelFormat::kMjpeg: {
      if (f.data.empty()) throw InvalidInput("camera: empty MJPEG frame");
      const cv::Mat buf(1, static_cast<int>(f.data.size()), CV_8UC1, const_cast<std::uint8_t*>(f.data.data()));
      g.image = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
      if (g.image.empty()) throw InvalidInput("camera: undecodable MJPEG frame");
      if (g.image.cols != f.width || g.image.rows != f.height)
        throw InvalidInput("camera: MJPEG frame size differs from the negotiated format");
      break;
    }
    default:
      throw InvalidInput("camera: unsupported pixel format");
  }
  return g;
}

std::uint32_t DropCounter::update(std::uint32_t seq) {
  std::uint32_t lost = 0;
  if (last_) lost = seq - *last_ - 1;  // unsigned arithmetic handles the 32-bit wrap
  if (last_ && (seq == *last_ || lost > 0x7FFFFFFFu)) lost = 0;  // repeated / restarted counter
  last_ = seq;
  ++frames_;
  dropped_ += lost;
  return lost;
}

StereoFrame splitSideBySide(const GreyFrame& sbs) {
  if (sbs.image.empty() || sbs.image.cols % 2 != 0) throw InvalidInput("camera: side-by-side width must be even");
  const int w = sbs.image.cols / 2;
  StereoFrame s;
  s.left.image = sbs.image(cv::Rect(0, 0, w, sbs.image.rows)).clone();
  s.right.image = sbs.image(cv::Rect(w, 0, w, sbs.image.rows)).clone();
  s.left.t_ns = s.right.t_ns = sbs.t_ns;
  s.left.sequence = s.right.sequence = sbs.sequence;
  return s;
}

void StereoPairer::pushLeft(GreyFrame f) { l_.push_back(std::move(f)); }
void StereoPairer::pushRight(GreyFrame f) { r_.push_back(std::move(f)); }

std::optional<StereoFrame> StereoPairer::pop() {
  while (!l_.empty() && !r_.empty()) {
    const TimeNs d = l_.front().t_ns - r_.front().t_ns;
    if (d > tol_) {  // right is too old for any later left
      r_.pop_front();
      ++unmatched_;
    } else if (d < -tol_) {
      l_.pop_front();
      ++unmatched_;
    } else {
      StereoFrame s{std::move(l_.front()), std::move(r_.front())};
      l_.pop_front();
      r_.pop_front();
      return s;
    }
  }
  return std::nullopt;
}

StereoRectifier::StereoRectifier(const StereoCalibration& c, double alpha) : size_(c.size) {
  if (c.size.width <= 0 || c.size.height <= 0) throw InvalidInput("rectifier: calibration without image size");
  if (cv::norm(c.T) <= 0.0 || !std::isfinite(cv::norm(c.T))) throw InvalidInput("rectifier: zero or invalid baseline");
  cv::Mat K1(c.K1), K2(c.K2), R(c.R), T(c.T);
  cv::stereoRectify(K1, c.D1, K2, c.D2, c.size, R, T, R1_, R2_, P1_, P2_, Q_, cv::CALIB_ZERO_DISPARITY, alpha);
  cv::initUndistortRectifyMap(K1, c.D1, R1_, P1_, c.size, CV_32FC1, map1x_, map1y_);
  cv::initUndistortRectifyMap(K2, c.D2, R2_, P2_, c.size, CV_32FC1, map2x_, map2y_);
}

StereoFrame StereoRectifier::rectify(const StereoFrame& in) const {
  if (in.left.image.size() != size_ || in.right.image.size() != size_)
    throw InvalidInput("rectifier: image size differs from the calibration");
  StereoFrame out;
  out.left.t_ns = in.left.t_ns;
  out.right.t_ns = in.right.t_ns;
  out.left.sequence = in.left.sequence;
  out.right.sequence = in.right.sequence;
  cv::remap(in.left.image, out.left.image, map1x_, map1y_, cv::INTER_LINEAR);
  cv::remap(in.right.image, out.right.image, map2x_, map2y_, cv::INTER_LINEAR);
  return out;
}

double StereoRectifier::baselineM() const { return -P2_.at<double>(0, 3) / P2_.at<double>(0, 0); }

}  // namespace furrow::drivers::camera
