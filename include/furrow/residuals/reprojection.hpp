#pragma once
/// @file
/// Reprojection residuals of a world landmark into a keyframe: stereo (u_l, v_l, u_r) and
/// monocular (u, v), both through the constant camera–IMU extrinsic T_B_C.
///
/// Model: the landmark p_W [m] is seen by the left camera of the keyframe whose IMU body pose
/// is T_W_B,
///
///     p_B = R_W_B⁻¹ (p_W - t_W_B),   p_C = T_C_B · p_B,   T_C_B = T_B_C⁻¹,
///
/// and projected with the rectified stereo pinhole model (camera/stereo_pinhole.hpp).
///
/// **Sign convention: r = observed - predicted** [px], as ORB-SLAM3 (Campos et al., T-RO 2021).
/// The residual is unwhitened (the solver applies the pixel noise model and robust loss).
///
/// **Jacobians** for the estimation ⊕ of se3.hpp, `T_W_B ⊕ [δφ; δt] = (R Exp(δφ), t + R δt)`,
/// and `p_W ⊕ δ = p_W + δ`. With A = d proj/d p_C · R_C_B (the projection Jacobian seen from
/// the body frame):
///
///     p_B(δ) = Exp(-δφ)(p_B - δt)  ⇒  d p_B/dδφ = [p_B]×,  d p_B/dδt = -I,  d p_B/dp_W = R_W_Bᵀ
///     d r/dδφ = -A [p_B]×,   d r/dδt = A,   d r/dp_W = -A R_W_Bᵀ
///
/// **Validity**: the residual is refused (typed API: nullopt; cost functor: false) when
/// p_C is not finite or its depth z <= camera.min_depth_m() (behind or too close to the
/// camera); outputs are then left untouched. Image bounds are *not* checked: an observed
/// landmark may be predicted slightly outside the image during the optimisation.
///
/// Bad input at construction (NaN/Inf in the observation or T_B_C) throws InvalidInput.

#include <array>
#include <cmath>
#include <optional>
#include <string>

#include "furrow/camera/stereo_pinhole.hpp"
#include "furrow/common/error.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::residuals {

namespace reprojection_detail {

template <typename T>
void requireFiniteExtrinsic(const SE3<T>& T_B_C, const char* who) {
  // The SO3 constructor normalises; a zero quaternion stays zero, so check the norm as well.
  const auto& q = T_B_C.so3().quaternion();
  if (!q.coeffs().allFinite() || !(std::abs(q.squaredNorm() - T(1)) < T(1e-3)) || !T_B_C.translation().allFinite())
    throw InvalidInput(std::string(who) + ": T_B_C is not finite (or has a zero quaternion)");
}

// Shared by the stereo (N = 3) and monocular (N = 2) residuals. JPose/JPoint are fixed-size
// Eigen matrices or maps of them; nullptr skips that Jacobian (no Jacobian work when both are).
template <int N, typename T, typename RVec, typename JPose, typename JPoint>
bool reproject(const camera::StereoPinhole<T>& cam, const Mat3<T>& R_C_B, const Vec3<T>& t_C_B,
               const Mat<T, N, 1>& obs, const SE3<T>& T_W_B, const Vec3<T>& p_W, RVec& r, JPose* d_r_d_pose,
               JPoint* d_r_d_point) {
  const Mat3<T> R_W_B = T_W_B.rotationMatrix();
  const Vec3<T> p_B = R_W_B.transpose() * (p_W - T_W_B.translation());
  const Vec3<T> p_C = R_C_B * p_B + t_C_B;
  if (!p_C.allFinite() || !(p_C.z() > cam.min_depth_m())) return false;
  const auto project = [&](Mat<T, N, 3>* P) {
    if constexpr (N == 3) {
      return cam.project(p_C, P);
    } else {
      return cam.projectLeft(p_C, P);
    }
  };
  if (d_r_d_pose == nullptr && d_r_d_point == nullptr) {
    r = obs - project(nullptr);
    return true;
  }
  Mat<T, N, 3> P;  // d proj / d p_C
  r = obs - project(&P);
  const Mat<T, N, 3> A = P * R_C_B;
  if (d_r_d_pose) {
    // -A [p_B]×: row i is -(a_i × p_B)ᵀ since aᵀ [p]× = (a × p)ᵀ.
    for (int i = 0; i < N; ++i) {
      const Vec3<T> a = A.row(i).transpose();
      d_r_d_pose->template block<1, 3>(i, 0) = -a.cross(p_B).transpose();
    }
    d_r_d_pose->template rightCols<3>() = A;
  }
  if (d_r_d_point) *d_r_d_point = -A * R_W_B.transpose();
  return true;
}

}  // namespace reprojection_detail

/// Stereo reprojection residual r = (u_l, v_l, u_r)_observed - project(T_C_B T_W_B⁻¹ p_W) [px].
/// Cost functor (solver/cost.hpp): blocks (T_W_B kPose, p_W kEuclidean3), 3 residuals.
template <typename T>
class StereoReprojection {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<solver::Manifold, 2> kBlocks{solver::Manifold::kPose, solver::Manifold::kEuclidean3};
  using Residual = Vec3<T>;
  using PoseJacobian = Mat<T, 3, 6>;
  using PointJacobian = Mat<T, 3, 3>;

  /// @param cam        rectified stereo camera (left camera = frame C)
  /// @param T_B_C      camera → IMU body extrinsic (held constant)
  /// @param uvr_obs_px observed (u_left, v_left, u_right) [px]
  /// @throws InvalidInput when the observation or T_B_C is not finite.
  StereoReprojection(const camera::StereoPinhole<T>& cam, const SE3<T>& T_B_C, const Vec3<T>& uvr_obs_px)
      : cam_(cam), obs_(uvr_obs_px) {
    reprojection_detail::requireFiniteExtrinsic(T_B_C, "StereoReprojection");
    if (!obs_.allFinite()) throw InvalidInput("StereoReprojection: observation (u_l, v_l, u_r) is not finite");
    const SE3<T> T_C_B = T_B_C.inverse();
    R_C_B_ = T_C_B.rotationMatrix();
    t_C_B_ = T_C_B.translation();
  }

  /// Typed API: the residual [px], or nullopt when the point is behind / too close to the
  /// camera. Optional Jacobians w.r.t. the pose (3x6, [δφ, δt]) and the point (3x3).
  std::optional<Residual> operator()(const SE3<T>& T_W_B, const Vec3<T>& p_W, PoseJacobian* d_r_d_pose = nullptr,
                                     PointJacobian* d_r_d_point = nullptr) const {
    Residual r;
    if (!reprojection_detail::reproject<3>(cam_, R_C_B_, t_C_B_, obs_, T_W_B, p_W, r, d_r_d_pose, d_r_d_point))
      return std::nullopt;
    return r;
  }

  /// Cost functor entry point (see solver/cost.hpp for the storage and Jacobian layout).
  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    const SE3<T> T_W_B = SE3<T>::fromData(params[0]);
    const Vec3<T> p_W(params[1][0], params[1][1], params[1][2]);
    Eigen::Map<Residual> r(residual);
    Eigen::Map<PoseJacobian> Jp(jacobians && jacobians[0] ? jacobians[0] : nullptr);
    Eigen::Map<PointJacobian> Jx(jacobians && jacobians[1] ? jacobians[1] : nullptr);
    return reprojection_detail::reproject<3>(cam_, R_C_B_, t_C_B_, obs_, T_W_B, p_W, r,
                                             Jp.data() ? &Jp : nullptr, Jx.data() ? &Jx : nullptr);
  }

  const Vec3<T>& observation() const { return obs_; }
  const camera::StereoPinhole<T>& camera() const { return cam_; }

 private:
  camera::StereoPinhole<T> cam_;
  Vec3<T> obs_;
  Mat3<T> R_C_B_;
  Vec3<T> t_C_B_;
};

/// Monocular reprojection residual r = (u, v)_observed - projectLeft(T_C_B T_W_B⁻¹ p_W) [px],
/// for points without a right match. Blocks (T_W_B kPose, p_W kEuclidean3), 2 residuals.
template <typename T>
class MonoReprojection {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 2;
  static constexpr std::array<solver::Manifold, 2> kBlocks{solver::Manifold::kPose, solver::Manifold::kEuclidean3};
  using Residual = Vec2<T>;
  using PoseJacobian = Mat<T, 2, 6>;
  using PointJacobian = Mat<T, 2, 3>;

  /// @param cam       camera (only the left intrinsics and min depth are used)
  /// @param T_B_C     camera → IMU body extrinsic (held constant)
  /// @param uv_obs_px observed left pixel (u, v) [px]
  /// @throws InvalidInput when the observation or T_B_C is not finite.
  MonoReprojection(const camera::StereoPinhole<T>& cam, const SE3<T>& T_B_C, const Vec2<T>& uv_obs_px)
      : cam_(cam), obs_(uv_obs_px) {
    reprojection_detail::requireFiniteExtrinsic(T_B_C, "MonoReprojection");
    if (!obs_.allFinite()) throw InvalidInput("MonoReprojection: observation (u, v) is not finite");
    const SE3<T> T_C_B = T_B_C.inverse();
    R_C_B_ = T_C_B.rotationMatrix();
    t_C_B_ = T_C_B.translation();
  }

  /// Typed API: the residual [px], or nullopt when the point is behind / too close to the camera.
  std::optional<Residual> operator()(const SE3<T>& T_W_B, const Vec3<T>& p_W, PoseJacobian* d_r_d_pose = nullptr,
                                     PointJacobian* d_r_d_point = nullptr) const {
    Residual r;
    if (!reprojection_detail::reproject<2>(cam_, R_C_B_, t_C_B_, obs_, T_W_B, p_W, r, d_r_d_pose, d_r_d_point))
      return std::nullopt;
    return r;
  }

  /// Cost functor entry point (see solver/cost.hpp).
  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    const SE3<T> T_W_B = SE3<T>::fromData(params[0]);
    const Vec3<T> p_W(params[1][0], params[1][1], params[1][2]);
    Eigen::Map<Residual> r(residual);
    Eigen::Map<PoseJacobian> Jp(jacobians && jacobians[0] ? jacobians[0] : nullptr);
    Eigen::Map<PointJacobian> Jx(jacobians && jacobians[1] ? jacobians[1] : nullptr);
    return reprojection_detail::reproject<2>(cam_, R_C_B_, t_C_B_, obs_, T_W_B, p_W, r,
                                             Jp.data() ? &Jp : nullptr, Jx.data() ? &Jx : nullptr);
  }

  const Vec2<T>& observation() const { return obs_; }
  const camera::StereoPinhole<T>& camera() const { return cam_; }

 private:
  camera::StereoPinhole<T> cam_;
  Vec2<T> obs_;
  Mat3<T> R_C_B_;
  Vec3<T> t_C_B_;
};

static_assert(solver::CostFunctor<StereoReprojection<double>>);
static_assert(solver::CostFunctor<StereoReprojection<float>>);
static_assert(solver::CostFunctor<MonoReprojection<double>>);
static_assert(solver::CostFunctor<MonoReprojection<float>>);

}  // namespace furrow::residuals
