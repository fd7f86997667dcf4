#pragma once
/// @file
/// Stereo rectification of an unrectified rig (radial-tangential distortion and/or a general
/// right-to-left transform `Stereo.T_c1_c2`, as EuRoC has), so that `System` always receives
/// row-aligned pairs of an ideal rectified pinhole rig.
///
/// The rectification is OpenCV's (Bouguet's method, `cv::stereoRectify` with
/// `CALIB_ZERO_DISPARITY`, then `cv::initUndistortRectifyMap` + `cv::remap`, bilinear). It
/// rotates both cameras by R1 and R2 about their centres so that the baseline lies along the
/// new x axis, and gives both the same projection
///
///     P1 = [f 0 cx 0; 0 f cy 0; 0 0 1 0],   P2 = [f 0 cx -f·b; 0 f cy 0; 0 0 1 0],
///
/// with b the baseline [m]. With x_rect = R1 · x_c1 (left camera frame before → after), the
/// rectified left camera's pose in the body frame is T_B_Crect = T_B_C1 · (R1ᵀ, 0).
///
/// Input of OpenCV: the pose of the left camera in the right one, x_c2 = R · x_c1 + T, i.e.
/// T_c2_c1 = T_c1_c2⁻¹; without `T_c1_c2` the right camera is at (baseline_m, 0, 0) in the left
/// frame with the same orientation.

#include <memory>

#include <opencv2/core.hpp>

#include "furrow/slam/config.hpp"
#include "furrow/slam/sensor_source.hpp"

namespace furrow::slam {

/// Undistortion + rectification maps of one rig and the rectified rig they produce.
class StereoRectification {
 public:
  /// Computes the rectification of `rig`. `alpha` as in `cv::stereoRectify`: 0 keeps only valid
  /// pixels (the rectified focal length grows), 1 keeps every source pixel. Throws
  /// `furrow::InvalidInput` naming the config file for an image size or focal length ≤ 0, a
  /// zero or non-finite baseline, a right camera not on the +x side of the left one, or an
  /// alpha outside [0, 1].
  explicit StereoRectification(const RigConfig& rig, double alpha = 0.0);

  /// The rig after rectification: left = right = {f, f, cx, cy}, no distortion, no `T_c1_c2`,
  /// `baseline_m` = b, `T_B_C` = T_B_Crect; everything else as the input.
  const RigConfig& rectifiedRig() const { return rectified_; }
  /// R1: rotation of the left camera frame into the rectified left camera frame.
  const Mat3<double>& R_rect_c1() const { return R_rect_c1_; }

  /// Rectifies one pair (the stamp is kept). Throws `furrow::InvalidInput` when an image is
  /// empty, not CV_8UC1, or not of the calibrated size.
  StereoImages rectify(const StereoImages& in) const;

 private:
  RigConfig rectified_;
  Mat3<double> R_rect_c1_ = Mat3<double>::Identity();
  cv::Size size_;
  cv::Mat map_l1_, map_l2_, map_r1_, map_r2_;
};

/// The rig the SLAM must use after rectifying `rig` (`StereoRectification(rig).rectifiedRig()`),
/// or `rig` itself when it is already rectified (`rig.rectified()`).
RigConfig rectifiedRig(const RigConfig& rig);

/// A `SensorSource` that rectifies the stereo pairs of another one; other events pass through.
/// A pair that cannot be rectified (wrong size or type) becomes a `SourceProblem`.
class RectifyingSource : public SensorSource {
 public:
  /// `rig` is the rig of `inner`'s images (unrectified). Throws like `StereoRectification`.
  RectifyingSource(std::unique_ptr<SensorSource> inner, const RigConfig& rig, double alpha = 0.0);

  std::optional<SensorEvent> next() override;
  std::int64_t expectedFrames() const override { return inner_->expectedFrames(); }

  const StereoRectification& rectification() const { return rect_; }

 private:
  std::unique_ptr<SensorSource> inner_;
  StereoRectification rect_;
};

/// `source` wrapped in a `RectifyingSource` when `rig` is not rectified, else `source` itself.
std::unique_ptr<SensorSource> rectifiedSource(std::unique_ptr<SensorSource> source, const RigConfig& rig);

}  // namespace furrow::slam
