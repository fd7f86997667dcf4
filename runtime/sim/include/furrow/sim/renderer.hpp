#pragma once
/// @file
/// A small software renderer for the field: a pinhole camera (rectified, no distortion), the
/// ground rendered per pixel by ray-plane intersection with mip-mapped procedural soil
/// textures, and plants, weeds, trees and fences as planar textured primitives rasterised with
/// an exact per-pixel ray-plane intersection and a z-buffer (so that every pixel's depth is
/// the true depth of the surface it shows, and the two cameras of a stereo pair see the same
/// 3-D scene). Sky with clouds and a distant tree line; sun and sky lighting with row shadows;
/// vignetting, exposure, gamma, sensor noise, optional motion blur. Greyscale output.

#include <opencv2/core.hpp>
#include <vector>

#include "furrow/lie/se3.hpp"
#include "furrow/sim/field.hpp"

namespace furrow::sim {

class Renderer {
 public:
  explicit Renderer(const Field& field);

  /// Renders one image. `T_F_C`: camera poses over the exposure in the field frame (one pose:
  /// no motion blur; several: their radiances are averaged), `rig_F`: centre of the stereo rig
  /// (distant billboards face it, identically for both cameras), `t_s`: time (clouds,
  /// exposure), `noise_key`: seeds the sensor noise. `image` becomes CV_8UC1; `depth` (if
  /// given) CV_32FC1 camera z [m] of the first pose, +inf on the sky.
  void render(const std::vector<SE3<double>>& T_F_C, const Vec3<double>& rig_F, double t_s,
              std::uint64_t noise_key, cv::Mat& image, cv::Mat* depth = nullptr);

  /// Relative exposure gain at time t (slow auto-exposure variation).
  double exposureGain(double t_s) const;
  /// Visible fraction of the direct sun at time t (clouds drifting over it).
  double sunVisibility(double t_s) const;

 private:
  void renderRadiance(const SE3<double>& T_F_C, const Vec3<double>& rig_F, double t_s);
  void renderGround(const SE3<double>& T_F_C, double t_s, float sun_light);
  void drawQuad(const Quad& q, const Mat3<float>& R_CF, const Vec3<float>& t_CF, float shade,
                const Vec3<float>& a_override, const Vec3<float>& b_override, bool use_override);
  float cloudiness(double x_m, double y_m, double t_s, float level) const;

  const Field& field_;
  int w_, h_;
  float fx_, fy_, cx_, cy_;
  std::vector<float> rad_, z_, acc_, vignette_, lut_;
  std::vector<float> gauss_;
  Vec3<float> sun_F_;
};

}  // namespace furrow::sim
