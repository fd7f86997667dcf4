#pragma once
// Small analytic cost functors and synthetic problems for the solver tests (independent of
// furrow's real residuals, so the solver is tested on its own).

#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "furrow/lie/se3.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::test {

using solver::Manifold;

/// Rectified stereo observation of a world point by a camera with pose T_W_C:
/// p_C = R_W_Cᵀ (p_W - t_W_C), r = [fx X/Z + cx - uL, fy Y/Z + cy - v, fx (X - b)/Z + cx - uR].
template <typename T>
struct StereoObs {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 2> kBlocks{Manifold::kPose, Manifold::kEuclidean3};
  Vec3<T> meas;  // uL, v, uR [px]
  T fx = T(400), fy = T(400), cx = T(320), cy = T(240), b = T(0.2);
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const SE3<T> T_W_C = SE3<T>::fromData(params[0]);
    const Eigen::Map<const Vec3<T>> p_W(params[1]);
    const Mat3<T> Rt = T_W_C.rotationMatrix().transpose();
    const Vec3<T> pc = Rt * (p_W - T_W_C.translation());
    if (!(pc.z() > T(0.05))) return false;
    const T iz = T(1) / pc.z();
    Eigen::Map<Vec3<T>> r(residual);
    r << fx * pc.x() * iz + cx - meas[0], fy * pc.y() * iz + cy - meas[1], fx * (pc.x() - b) * iz + cx - meas[2];
    if (jac) {
      Mat3<T> dr_dpc;
      dr_dpc << fx * iz, T(0), -fx * pc.x() * iz * iz, T(0), fy * iz, -fy * pc.y() * iz * iz, fx * iz, T(0),
          -fx * (pc.x() - b) * iz * iz;
      if (jac[0]) {
        Eigen::Map<Mat<T, 3, 6>> J(jac[0]);
        J.template leftCols<3>() = dr_dpc * SO3<T>::hat(pc);
        J.template rightCols<3>() = -dr_dpc;
      }
      if (jac[1]) Eigen::Map<Mat3<T>>{jac[1]} = dr_dpc * Rt;
    }
    return true;
  }
};

/// Position prior on a pose: r = t - t_meas (d/dδφ = 0, d/dδt = R).
template <typename T>
struct PositionPrior {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 1> kBlocks{Manifold::kPose};
  Vec3<T> t_meas;
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const SE3<T> P = SE3<T>::fromData(params[0]);
    Eigen::Map<Vec3<T>>{residual} = P.translation() - t_meas;
    if (jac && jac[0]) {
      Eigen::Map<Mat<T, 3, 6>> J(jac[0]);
      J.template leftCols<3>().setZero();
      J.template rightCols<3>() = P.rotationMatrix();
    }
    return true;
  }
};

/// Relative pose between two poses: r = [Log(ΔR̃ᵀ R_iᵀ R_j); R_iᵀ (t_j - t_i) - Δt̃].
template <typename T>
struct RelativePose {
  using Scalar = T;
  static constexpr int kResidualDim = 6;
  static constexpr std::array<Manifold, 2> kBlocks{Manifold::kPose, Manifold::kPose};
  SO3<T> dR;
  Vec3<T> dt;
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const SE3<T> Pi = SE3<T>::fromData(params[0]), Pj = SE3<T>::fromData(params[1]);
    const SO3<T> E = dR.inverse() * Pi.so3().inverse() * Pj.so3();
    const Vec3<T> phi = E.log();
    const Mat3<T> Rit = Pi.rotationMatrix().transpose();
    const Vec3<T> dtij = Rit * (Pj.translation() - Pi.translation());
    Eigen::Map<Vec6<T>> r(residual);
    r.template head<3>() = phi;
    r.template tail<3>() = dtij - dt;
    if (jac) {
      const Mat3<T> Jri = SO3<T>::rightJacobianInverse(phi);
      const Mat3<T> Rji = Pj.rotationMatrix().transpose() * Pi.rotationMatrix();
      if (jac[0]) {
        Eigen::Map<Mat<T, 6, 6>> J(jac[0]);
        J.setZero();
        J.template block<3, 3>(0, 0) = -Jri * Rji;
        J.template block<3, 3>(3, 0) = SO3<T>::hat(dtij);
        J.template block<3, 3>(3, 3) = -Mat3<T>::Identity();
      }
      if (jac[1]) {
        Eigen::Map<Mat<T, 6, 6>> J(jac[1]);
        J.setZero();
        J.template block<3, 3>(0, 0) = Jri;
        J.template block<3, 3>(3, 3) = Rji.transpose();
      }
    }
    return true;
  }
};

/// Velocity-position coupling: r = R_iᵀ (t_j - t_i - v_i Δt) - Δp̃.
template <typename T>
struct PosVel {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 3> kBlocks{Manifold::kPose, Manifold::kEuclidean3, Manifold::kPose};
  Vec3<T> dp;
  T dt_s = T(0.1);
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const SE3<T> Pi = SE3<T>::fromData(params[0]), Pj = SE3<T>::fromData(params[2]);
    const Eigen::Map<const Vec3<T>> vi(params[1]);
    const Mat3<T> Rit = Pi.rotationMatrix().transpose();
    const Vec3<T> e = Rit * (Pj.translation() - Pi.translation() - vi * dt_s);
    Eigen::Map<Vec3<T>>{residual} = e - dp;
    if (jac) {
      if (jac[0]) {
        Eigen::Map<Mat<T, 3, 6>> J(jac[0]);
        J.template leftCols<3>() = SO3<T>::hat(e);
        J.template rightCols<3>() = -Mat3<T>::Identity();
      }
      if (jac[1]) Eigen::Map<Mat3<T>>{jac[1]} = -Rit * dt_s;
      if (jac[2]) Eigen::Map<Mat<T, 3, 6>>{jac[2]} << Mat3<T>::Zero(), Rit * Pj.rotationMatrix();
    }
    return true;
  }
};

/// Accelerometer-like: r = (v_j - v_i)/Δt - (a_m - b_i) (Euclidean blocks v_i, v_j, b_i).
template <typename T>
struct AccelLike {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 3> kBlocks{Manifold::kEuclidean3, Manifold::kEuclidean3,
                                                   Manifold::kEuclidean3};
  Vec3<T> a_m;
  T dt_s = T(0.1);
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const Eigen::Map<const Vec3<T>> vi(params[0]), vj(params[1]), b(params[2]);
    Eigen::Map<Vec3<T>>{residual} = (vj - vi) / dt_s - (a_m - b);
    if (jac) {
      if (jac[0]) Eigen::Map<Mat3<T>>{jac[0]} = -Mat3<T>::Identity() / dt_s;
      if (jac[1]) Eigen::Map<Mat3<T>>{jac[1]} = Mat3<T>::Identity() / dt_s;
      if (jac[2]) Eigen::Map<Mat3<T>>{jac[2]} = Mat3<T>::Identity();
    }
    return true;
  }
};

/// Random walk between two Euclidean blocks: r = b_j - b_i.
template <typename T>
struct RandomWalk {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 2> kBlocks{Manifold::kEuclidean3, Manifold::kEuclidean3};
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    Eigen::Map<Vec3<T>>{residual} = Eigen::Map<const Vec3<T>>(params[1]) - Eigen::Map<const Vec3<T>>(params[0]);
    if (jac) {
      if (jac[0]) Eigen::Map<Mat3<T>>{jac[0]} = -Mat3<T>::Identity();
      if (jac[1]) Eigen::Map<Mat3<T>>{jac[1]} = Mat3<T>::Identity();
    }
    return true;
  }
};

/// Prior on a rotation block: r = Log(R_meas⁻¹ R).
template <typename T>
struct RotationPrior {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 1> kBlocks{Manifold::kRotation};
  SO3<T> R_meas;
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const Vec3<T> phi = SO3<T>::fromData(params[0]).minus(R_meas);
    Eigen::Map<Vec3<T>>{residual} = phi;
    if (jac && jac[0]) Eigen::Map<Mat3<T>>{jac[0]} = SO3<T>::rightJacobianInverse(phi);
    return true;
  }
};

/// Euclidean prior r = x - x_meas, with optional failure modes for the robustness tests:
/// `fail_above`: evaluate returns false when x[0] > fail_above;
/// `nan_above`: the residual is NaN when x[0] > nan_above;
/// `nan_jacobian_above`: the Jacobian (only) is NaN when x[0] > nan_jacobian_above.
template <typename T>
struct VecPrior {
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr std::array<Manifold, 1> kBlocks{Manifold::kEuclidean3};
  Vec3<T> x_meas = Vec3<T>::Zero();
  T fail_above = std::numeric_limits<T>::infinity();
  T nan_above = std::numeric_limits<T>::infinity();
  T nan_jacobian_above = std::numeric_limits<T>::infinity();
  bool evaluate(const T* const* params, T* residual, T** jac) const {
    const Eigen::Map<const Vec3<T>> x(params[0]);
    if (x[0] > fail_above) return false;
    Eigen::Map<Vec3<T>> r(residual);
    r = x - x_meas;
    if (x[0] > nan_above) r[1] = std::numeric_limits<T>::quiet_NaN();
    if (jac && jac[0]) {
      Eigen::Map<Mat3<T>> J(jac[0]);
      J.setIdentity();
      if (x[0] > nan_jacobian_above) J(0, 0) = std::numeric_limits<T>::quiet_NaN();
    }
    return true;
  }
};

/// A synthetic stereo BA scene: cameras along a line looking +z, points in front.
template <typename T>
struct StereoScene {
  std::vector<SE3<T>> poses_true, poses;
  std::vector<Vec3<T>> points_true, points;
  struct Obs {
    int cam, pt;
    Vec3<T> meas;
  };
  std::vector<Obs> obs;

  StereoScene(int n_cams, int n_pts, unsigned seed, double pose_noise, double point_noise, double pixel_noise = 0.0) {
    std::mt19937 gen(seed);
    std::normal_distribution<double> nd(0.0, 1.0);
    std::uniform_real_distribution<double> ud(-1.0, 1.0);
    for (int c = 0; c < n_cams; ++c) {
      const Vec3<T> phi(T(0.02 * ud(gen)), T(0.05 * ud(gen)), T(0.02 * ud(gen)));
      poses_true.emplace_back(SO3<T>::exp(phi), Vec3<T>(T(0.5 * c), T(0.05 * ud(gen)), T(0.1 * ud(gen))));
    }
    for (int i = 0; i < n_pts; ++i)
      points_true.emplace_back(T(-2 + 0.5 * n_cams * (ud(gen) + 1)), T(2 * ud(gen)), T(6 + 3 * ud(gen)));
    StereoObs<T> proj;
    for (int i = 0; i < n_pts; ++i) {
      for (int c = 0; c < n_cams; ++c) {
        const Vec3<T> pc = poses_true[c].inverse() * points_true[i];
        if (pc.z() < T(1)) continue;
        Vec3<T> m(proj.fx * pc.x() / pc.z() + proj.cx, proj.fy * pc.y() / pc.z() + proj.cy,
                  proj.fx * (pc.x() - proj.b) / pc.z() + proj.cx);
        if (pixel_noise > 0) {
          const T du = T(pixel_noise * nd(gen)), dv = T(pixel_noise * nd(gen)), dd = T(pixel_noise * 0.3 * nd(gen));
          m += Vec3<T>(du, dv, du + dd);
        }
        obs.push_back({c, i, m});
      }
    }
    poses = poses_true;
    points = points_true;
    for (int c = 1; c < n_cams; ++c) {
      Vec6<T> d;
      for (int k = 0; k < 6; ++k) d[k] = T(pose_noise * nd(gen) * (k < 3 ? 0.3 : 1.0));
      poses[c] = poses[c].plus(d);
    }
    for (auto& p : points) p += Vec3<T>(T(point_noise * nd(gen)), T(point_noise * nd(gen)), T(point_noise * nd(gen)));
  }
};

}  // namespace furrow::test
