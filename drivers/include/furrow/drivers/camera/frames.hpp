#pragma once
/// @file
/// Camera frames and the pure processing around them: pixel-format conversion to greyscale,
/// dropped-frame accounting from sequence numbers, side-by-side stereo splitting, pairing of two
/// streams by time stamp, and stereo rectification from a calibration (OpenCV stereoRectify +
/// initUndistortRectifyMap).

#include <opencv2/core.hpp>

#include <cstdint>
#include <deque>
#include <optional>
#include <span>

#include "furrow/common/types.hpp"

namespace furrow::drivers::camera {

/// Pixel formats furrow reads (V4L2 fourcc values).
enum class PixelFormat : std::uint32_t {
  kYuyv = 0x56595559,   ///< 'YUYV' 4:2:2, Y0 U Y1 V
  kMjpeg = 0x47504A4D,  ///< 'MJPG'
  kGrey = 0x59455247,   ///< 'GREY' 8-bit luminance
};

/// A frame as the source delivers it (the bytes stay valid until the next `next()` call).
struct RawFrame {
  std::span<const std::uint8_t> data;
  PixelFormat format = PixelFormat::kGrey;
  int width = 0, height = 0;
  int stride_bytes = 0;       ///< bytes per line (uncompressed formats)
  TimeNs t_ns = 0;            ///< CLOCK_MONOTONIC time of the frame [ns] (V4L2: start of exposure or end of readout, driver-dependent)
  std::uint32_t sequence = 0;  ///< driver frame counter
};

/// A greyscale image with its time.
struct GreyFrame {
  cv::Mat image;  ///< CV_8UC1, owns its pixels
  TimeNs t_ns = 0;
  std::uint32_t sequence = 0;
};

/// A stereo pair (left = reference camera).
struct StereoFrame {
  GreyFrame left, right;
};

/// Source of raw frames (a V4L2 device or a test double).
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// The next frame, or nullopt after `timeout_ms` [ms] without one.
  virtual std::optional<RawFrame> next(int timeout_ms) = 0;
};

/// Convert to an owned greyscale image: YUYV takes the luma bytes, MJPEG is decoded as
/// greyscale, GREY is copied. Throws furrow::InvalidInput for a short buffer or undecodable JPEG.
GreyFrame toGrey(const RawFrame& f);

/// Counts frames lost by the driver from gaps in the sequence numbers.
class DropCounter {
 public:
  /// Account one frame; returns how many frames were lost just before it.
  std::uint32_t update(std::uint32_t sequence);
  std::uint64_t dropped() const { return dropped_; }
  std::uint64_t frames() const { return frames_; }

 private:
  std::optional<std::uint32_t> last_;
  std::uint64_t dropped_ = 0, frames_ = 0;
};

/// Split one side-by-side stereo image (e.g. ZED 2560x720) into left and right halves.
/// Throws furrow::InvalidInput for an odd width.
StereoFrame splitSideBySide(const GreyFrame& sbs);

/// Pairs frames of two free-running cameras by time stamp: a pair is emitted when the left and
/// right time stamps differ by at most `tolerance_ns`; older unmatched frames are discarded.
class StereoPairer {
 public:
  explicit StereoPairer(TimeNs tolerance_ns) : tol_(tolerance_ns) {}
  void pushLeft(GreyFrame f);
  void pushRight(GreyFrame f);
  /// The next matched pair, if any.
  std::optional<StereoFrame> pop();
  std::uint64_t unmatched() const { return unmatched_; }

 private:
  TimeNs tol_;
  std::deque<GreyFrame> l_, r_;
  std::uint64_t unmatched_ = 0;
};

/// Calibration of a stereo rig: intrinsics, radial-tangential distortion (k1 k2 p1 p2 [k3]),
/// and the pose of the left camera in the right one (x_right = R x_left + T), as OpenCV's
/// stereoCalibrate returns it [m].
struct StereoCalibration {
  cv::Size size;
  cv::Matx33d K1, K2;
  cv::Mat D1, D2;
  cv::Matx33d R;
  cv::Vec3d T;
};

/// Undistorts and rectifies stereo pairs so that epipolar lines are image rows.
class StereoRectifier {
 public:
  /// `alpha` as in cv::stereoRectify (0: only valid pixels, 1: all source pixels).
  explicit StereoRectifier(const StereoCalibration& c, double alpha = 0.0);
  StereoFrame rectify(const StereoFrame& in) const;
  /// Rectified projection matrices (3x4) and the disparity-to-depth matrix Q (4x4).
  const cv::Mat& P1() const { return P1_; }
  const cv::Mat& P2() const { return P2_; }
  const cv::Mat& Q() const { return Q_; }
  /// Baseline of the rectified pair [m].
  double baselineM() const;

 private:
  cv::Size size_;
  cv::Mat R1_, R2_, P1_, P2_, Q_;
  cv::Mat map1x_, map1y_, map2x_, map2y_;
};

}  // namespace furrow::drivers::camera
