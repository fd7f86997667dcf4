#pragma once
/// @file
/// Rectified pinhole stereo camera (the left camera is the reference frame C).
///
/// After rectification both cameras share fx, fy, cx, cy and the right camera sits at
/// +baseline along the left camera's x axis. A point p_C = (x, y, z) [m] in the left camera
/// frame (x right, y down, z forward) projects to
///
///     u_l = fx·x/z + cx,   v_l = fy·y/z + cy,   u_r = u_l - bf/z,   bf = fx·baseline   [px]
///
/// (Hartley & Zisserman, "Multiple View Geometry", 2nd ed., sec. 6.1 and 9.3; the (u_l, v_l, u_r)
/// stereo observation is ORB-SLAM's, Mur-Artal & Tardós, T-RO 2017). Disparity d = u_l - u_r =
/// bf/z, so the back-projection is z = bf/d, x = (u - cx)·z/fx, y = (v - cy)·z/fy.
///
/// The pixel convention is the OpenCV one: (0, 0) is the centre of the top-left pixel, a point
/// is inside a width x height image when u ∈ [-0.5, width - 0.5) and v ∈ [-0.5, height - 0.5).

#include <cmath>
#include <optional>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"

namespace furrow::camera {

/// Rectified stereo pinhole model, templated on the scalar (float or double).
template <typename T>
class StereoPinhole {
 public:
  using Scalar = T;

  /// @param fx_px, fy_px   focal lengths [px], > 0
  /// @param cx_px, cy_px   principal point [px], finite
  /// @param baseline_m     distance between the optical centres [m], > 0
  /// @param width_px, height_px  image size [px], > 0
  /// @param min_depth_m    smallest depth z [m] at which a point counts as in front of the
  ///                       camera (projection and residuals are refused at z <= min_depth_m); > 0
  /// @throws InvalidInput on a non-finite or out-of-range parameter.
  StereoPinhole(T fx_px, T fy_px, T cx_px, T cy_px, T baseline_m, int width_px, int height_px,
                T min_depth_m = T(0.1))
      : fx_(fx_px), fy_(fy_px), cx_(cx_px), cy_(cy_px), baseline_(baseline_m), bf_(fx_px * baseline_m),
        width_(width_px), height_(height_px), min_depth_(min_depth_m) {
    auto bad = [](const char* what, T v) {
      throw InvalidInput(std::string("StereoPinhole: ") + what + " = " + std::to_string(double(v)));
    };
    if (!(std::isfinite(fx_) && fx_ > T(0))) bad("fx must be finite and > 0, got", fx_);
    if (!(std::isfinite(fy_) && fy_ > T(0))) bad("fy must be finite and > 0, got", fy_);
    if (!std::isfinite(cx_)) bad("cx must be finite, got", cx_);
    if (!std::isfinite(cy_)) bad("cy must be finite, got", cy_);
    if (!(std::isfinite(baseline_) && baseline_ > T(0))) bad("baseline must be finite and > 0 m, got", baseline_);
    if (width_ <= 0) bad("width must be > 0 px, got", T(width_));
    if (height_ <= 0) bad("height must be > 0 px, got", T(height_));
    if (!(std::isfinite(min_depth_) && min_depth_ > T(0))) bad("min depth must be finite and > 0 m, got", min_depth_);
  }

  /// Same model from bf = fx·baseline [px·m], the form ORB-SLAM settings files use.
  static StereoPinhole fromBf(T fx_px, T fy_px, T cx_px, T cy_px, T bf_px_m, int width_px, int height_px,
                              T min_depth_m = T(0.1)) {
    if (!(std::isfinite(fx_px) && fx_px > T(0)))
      throw InvalidInput("StereoPinhole::fromBf: fx must be finite and > 0, got " + std::to_string(double(fx_px)));
    return StereoPinhole(fx_px, fy_px, cx_px, cy_px, bf_px_m / fx_px, width_px, height_px, min_depth_m);
  }

  /// furrow's reference rectified camera for the Rosario dataset's ZED (Pire et al., IJRR 2019):
  /// 672x376, fx = fy = 347.6564, cx = 339.3758, cy = 198.5897, bf = 41.2733 (baseline ≈
  /// 0.1187 m), min depth 0.1 m. Calibrations of other sequences should be loaded, not assumed.
  static StereoPinhole rosario() {
    return fromBf(T(347.6564), T(347.6564), T(339.3758), T(198.5897), T(41.2733), 672, 376);
  }

  T fx() const { return fx_; }
  T fy() const { return fy_; }
  T cx() const { return cx_; }
  T cy() const { return cy_; }
  T baseline_m() const { return baseline_; }
  /// bf = fx·baseline [px·m]: disparity [px] = bf / depth [m].
  T bf() const { return bf_; }
  int width_px() const { return width_; }
  int height_px() const { return height_; }
  T min_depth_m() const { return min_depth_; }

  /// True when the depth is finite and > min_depth_m.
  bool isDepthValid(T z_m) const { return std::isfinite(z_m) && z_m > min_depth_; }

  /// True when pixel (u, v) lies inside the image shrunk by `border_px` on every side.
  bool isInImage(T u_px, T v_px, T border_px = T(0)) const {
    return u_px >= T(-0.5) + border_px && u_px < T(width_) - T(0.5) - border_px &&
           v_px >= T(-0.5) + border_px && v_px < T(height_) - T(0.5) - border_px;
  }

  /// Stereo projection of p_C [m] to (u_l, v_l, u_r) [px]; optional Jacobian d(u_l, v_l, u_r)/dp_C.
  ///
  ///     d/dp = [[fx/z, 0,    -fx·x/z²     ],
  ///             [0,    fy/z, -fy·y/z²     ],
  ///             [fx/z, 0,    (bf - fx·x)/z²]]
  ///
  /// No validity check here (z must be nonzero): use isDepthValid / projectIfVisible.
  Vec3<T> project(const Vec3<T>& p_C, Mat3<T>* d_uvr_d_p = nullptr) const {
    const T iz = T(1) / p_C.z();
    const T xz = p_C.x() * iz, yz = p_C.y() * iz;
    const T u = fx_ * xz + cx_;
    const Vec3<T> out(u, fy_ * yz + cy_, u - bf_ * iz);
    if (d_uvr_d_p) {
      const T fxz = fx_ * iz, fyz = fy_ * iz;
      Mat3<T>& J = *d_uvr_d_p;
      J(0, 0) = fxz, J(0, 1) = T(0), J(0, 2) = -fxz * xz;
      J(1, 0) = T(0), J(1, 1) = fyz, J(1, 2) = -fyz * yz;
      J(2, 0) = fxz, J(2, 1) = T(0), J(2, 2) = (bf_ * iz - fx_ * xz) * iz;
    }
    return out;
  }

  /// Left-camera projection of p_C [m] to (u, v) [px]; optional Jacobian d(u, v)/dp_C (the
  /// first two rows of project's). No validity check (z must be nonzero).
  Vec2<T> projectLeft(const Vec3<T>& p_C, Mat<T, 2, 3>* d_uv_d_p = nullptr) const {
    const T iz = T(1) / p_C.z();
    const T xz = p_C.x() * iz, yz = p_C.y() * iz;
    if (d_uv_d_p) {
      const T fxz = fx_ * iz, fyz = fy_ * iz;
      Mat<T, 2, 3>& J = *d_uv_d_p;
      J(0, 0) = fxz, J(0, 1) = T(0), J(0, 2) = -fxz * xz;
      J(1, 0) = T(0), J(1, 1) = fyz, J(1, 2) = -fyz * yz;
    }
    return Vec2<T>(fx_ * xz + cx_, fy_ * yz + cy_);
  }

  /// Stereo projection when the point is visible: depth valid, the left pixel inside the image
  /// and the right pixel u_r inside [-0.5, width - 0.5) (shrunk by `border_px`); else nullopt.
  std::optional<Vec3<T>> projectIfVisible(const Vec3<T>& p_C, T border_px = T(0)) const {
    if (!p_C.allFinite() || !isDepthValid(p_C.z())) return std::nullopt;
    const Vec3<T> uvr = project(p_C);
    if (!isInImage(uvr.x(), uvr.y(), border_px) || !isInImage(uvr.z(), uvr.y(), border_px)) return std::nullopt;
    return uvr;
  }

  /// Back-projection of the left pixel (u, v) [px] with disparity d = u_l - u_r [px] to
  /// p_C = ((u - cx)·z/fx, (v - cy)·z/fy, z), z = bf/d. Optional Jacobian d p_C / d(u, v, d).
  /// Returns nullopt (status, no exception: it runs per feature) when an input is not finite,
  /// d <= 0 or the depth bf/d is not above min_depth_m.
  std::optional<Vec3<T>> backProject(T u_px, T v_px, T disparity_px, Mat3<T>* d_p_d_uvd = nullptr) const {
    if (!(std::isfinite(u_px) && std::isfinite(v_px) && std::isfinite(disparity_px)) || !(disparity_px > T(0)))
      return std::nullopt;
    const T z = bf_ / disparity_px;
    if (!isDepthValid(z)) return std::nullopt;
    const T xn = (u_px - cx_) / fx_, yn = (v_px - cy_) / fy_;
    if (d_p_d_uvd) {
      // x = xn·bf/d, y = yn·bf/d, z = bf/d;  dz/dd = -z/d.
      const T dz_dd = -z / disparity_px;
      Mat3<T>& J = *d_p_d_uvd;
      J(0, 0) = z / fx_, J(0, 1) = T(0), J(0, 2) = xn * dz_dd;
      J(1, 0) = T(0), J(1, 1) = z / fy_, J(1, 2) = yn * dz_dd;
      J(2, 0) = T(0), J(2, 1) = T(0), J(2, 2) = dz_dd;
    }
    return Vec3<T>(xn * z, yn * z, z);
  }

  /// Back-projection of a stereo observation (u_l, v_l, u_r) [px]; see backProject.
  std::optional<Vec3<T>> backProjectStereo(const Vec3<T>& uvr) const {
    return backProject(uvr.x(), uvr.y(), uvr.x() - uvr.z());
  }

  /// Unit bearing of the left pixel (u, v) in C (for monocular points).
  Vec3<T> bearing(T u_px, T v_px) const {
    return Vec3<T>((u_px - cx_) / fx_, (v_px - cy_) / fy_, T(1)).normalized();
  }

  template <typename U>
  StereoPinhole<U> cast() const {
    return StereoPinhole<U>(U(fx_), U(fy_), U(cx_), U(cy_), U(baseline_), width_, height_, U(min_depth_));
  }

 private:
  T fx_, fy_, cx_, cy_, baseline_, bf_;
  int width_, height_;
  T min_depth_;
};

using StereoPinholed = StereoPinhole<double>;
using StereoPinholef = StereoPinhole<float>;

}  // namespace furrow::camera
