#pragma once
/// @file
/// GNSS position residual of Cremona, Civera, Kofman & Pire, "GNSS-Stereo-Inertial SLAM for
/// Arable Farming", J. Field Robotics 2023 (the tightly-coupled factor of their local BA):
///
///     r_i = z_i - b - R_A0_W · (R_W_Bi · t_B_A + t_W_Bi - (R_W_B0 · t_B_A + t_W_B0))     [m]
///
/// - z_i: the fix i in the local ENU frame A0 whose origin is the antenna at the first fix [m];
/// - t_B_A: antenna lever arm in the IMU body frame [m] (constant);
/// - T_W_B0: body pose at the first fix (constant): p_W_A0 = R_W_B0 t_B_A + t_W_B0 is the
///   antenna origin in the world (VIO) frame W;
/// - R_A0_W: rotation from W to ENU (constant, or estimated for the alignment refinement);
/// - b: an optional slowly varying GNSS position bias in A0 [m] (b = 0 in the paper; the
///   bias variant is for receiver faults / multipath episodes).
///
/// `withAntennaOrigin` builds the same factor from p_W_A0 directly (e.g. the translation of an
/// estimated T_W_A0) when the origin is not the antenna at a keyframe pose.
///
/// Residual order is observed - predicted, unwhitened (the solver applies the fix covariance).
///
/// **Jacobians** for the ⊕ of se3.hpp (`R Exp(δφ), t + R δt`), `R_A0_W ⊕ δ = R_A0_W Exp(δ)`
/// and `b ⊕ δ = b + δ`, with a_W = R_W_Bi t_B_A + t_W_Bi - p_W_A0 (antenna displacement in W):
///
///     d r/dδφ = R_A0_W R_W_Bi [t_B_A]×      d r/dδt = -R_A0_W R_W_Bi
///     d r/dδ(R_A0_W) = R_A0_W [a_W]×         d r/db = -I
///
/// (R Exp(δ) v ≈ R v - R [v]× δ). With a zero lever arm d r/dδφ is exactly zero: one fix does
/// not observe the attitude; with the origin at the current antenna position (a_W = 0) the
/// alignment Jacobian is zero.
///
/// Four cost functors (solver/cost.hpp), all with 3 residuals:
///
///   | type                         | blocks                                   |
///   |------------------------------|------------------------------------------|
///   | GnssPosition<T>              | T_W_Bi kPose          (R_A0_W constant)  |
///   | GnssPositionAlignment<T>     | T_W_Bi kPose, R_A0_W kRotation           |
///   | GnssPositionBias<T>          | T_W_Bi kPose, b kEuclidean3 (R_A0_W const)|
///   | GnssPositionAlignmentBias<T> | T_W_Bi kPose, R_A0_W kRotation, b kEuclidean3 |
///
/// The residual is always valid (evaluate returns true) for finite parameters; it returns false
/// when the predicted residual is not finite. NaN/Inf in z, t_B_A, T_W_B0 or R_A0_W throws
/// InvalidInput at construction.

#include <array>
#include <cmath>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::residuals {

namespace gnss_detail {

// Finite and a unit quaternion (the SO3 constructor normalises, but a zero quaternion stays zero).
template <typename T>
bool validRotation(const SO3<T>& R) {
  const auto& q = R.quaternion();
  return q.coeffs().allFinite() && std::abs(q.squaredNorm() - T(1)) < T(1e-3);
}
template <typename T>
bool finitePose(const SE3<T>& X) {
  return validRotation(X.so3()) && X.translation().allFinite();
}

template <bool kAlign, bool kBias>
constexpr auto gnssBlocks() {
  using solver::Manifold;
  if constexpr (kAlign && kBias) {
    return std::array<Manifold, 3>{Manifold::kPose, Manifold::kRotation, Manifold::kEuclidean3};
  } else if constexpr (kAlign) {
    return std::array<Manifold, 2>{Manifold::kPose, Manifold::kRotation};
  } else if constexpr (kBias) {
    return std::array<Manifold, 2>{Manifold::kPose, Manifold::kEuclidean3};
  } else {
    return std::array<Manifold, 1>{Manifold::kPose};
  }
}

}  // namespace gnss_detail

/// The GNSS position factor; use the aliases below. kAlign: R_A0_W is a parameter block;
/// kBias: a GNSS bias b [m] in A0 is a parameter block.
template <typename T, bool kAlign, bool kBias>
class GnssPositionFactor {
 public:
  using Scalar = T;
  static constexpr int kResidualDim = 3;
  static constexpr auto kBlocks = gnss_detail::gnssBlocks<kAlign, kBias>();
  static constexpr int kAlignBlock = kAlign ? 1 : -1;           ///< index of R_A0_W, or -1
  static constexpr int kBiasBlock = kBias ? (kAlign ? 2 : 1) : -1;  ///< index of b, or -1
  using Residual = Vec3<T>;
  using PoseJacobian = Mat<T, 3, 6>;
  using Jacobian3 = Mat3<T>;

  /// Constant alignment (kAlign = false).
  /// @param z_A0_m     the fix in the local ENU frame A0 [m]
  /// @param t_B_A_m    antenna lever arm in the body frame [m]
  /// @param T_W_B0     body pose at the first fix (the origin of A0)
  /// @param R_A0_W     world → ENU rotation
  /// @throws InvalidInput on NaN/Inf in any of them.
  GnssPositionFactor(const Vec3<T>& z_A0_m, const Vec3<T>& t_B_A_m, const SE3<T>& T_W_B0, const SO3<T>& R_A0_W)
    requires(!kAlign)
      : z_(z_A0_m), t_B_A_(t_B_A_m), R_A0_W_(R_A0_W.matrix()) {
    if (!gnss_detail::validRotation(R_A0_W))
      throw InvalidInput("GnssPosition: R_A0_W is not finite (or has a zero quaternion)");
    init(T_W_B0);
  }
  /// Estimated alignment (kAlign = true): R_A0_W is parameter block 1.
  GnssPositionFactor(const Vec3<T>& z_A0_m, const Vec3<T>& t_B_A_m, const SE3<T>& T_W_B0)
    requires(kAlign)
      : z_(z_A0_m), t_B_A_(t_B_A_m), R_A0_W_(Mat3<T>::Identity()) {
    init(T_W_B0);
  }

  /// The same factor from the antenna origin p_W_A0 [m] in W instead of the body pose T_W_B0
  /// (e.g. t_W_A0 of an Umeyama alignment T_W_A0, gnss/alignment.hpp); constant alignment.
  static GnssPositionFactor withAntennaOrigin(const Vec3<T>& z_A0_m, const Vec3<T>& t_B_A_m, const Vec3<T>& p_W_A0_m,
                                              const SO3<T>& R_A0_W)
    requires(!kAlign)
  {
    if (!gnss_detail::validRotation(R_A0_W))
      throw InvalidInput("GnssPosition: R_A0_W is not finite (or has a zero quaternion)");
    return GnssPositionFactor(z_A0_m, t_B_A_m, p_W_A0_m, R_A0_W.matrix(), OriginTag{});
  }
  /// Antenna-origin form with the alignment R_A0_W estimated (parameter block 1).
  static GnssPositionFactor withAntennaOrigin(const Vec3<T>& z_A0_m, const Vec3<T>& t_B_A_m, const Vec3<T>& p_W_A0_m)
    requires(kAlign)
  {
    return GnssPositionFactor(z_A0_m, t_B_A_m, p_W_A0_m, Mat3<T>::Identity(), OriginTag{});
  }

  /// Typed API, (a): r(T_W_Bi) with the constant R_A0_W.
  Residual operator()(const SE3<T>& T_W_Bi, PoseJacobian* d_r_d_pose = nullptr) const
    requires(!kAlign && !kBias)
  {
    Residual r;
    compute(T_W_Bi, R_A0_W_, nullptr, r, d_r_d_pose, static_cast<Jacobian3*>(nullptr), static_cast<Jacobian3*>(nullptr));
    return r;
  }
  /// Typed API, (b): r(T_W_Bi, R_A0_W).
  Residual operator()(const SE3<T>& T_W_Bi, const SO3<T>& R_A0_W, PoseJacobian* d_r_d_pose = nullptr,
                      Jacobian3* d_r_d_alignment = nullptr) const
    requires(kAlign && !kBias)
  {
    Residual r;
    compute(T_W_Bi, R_A0_W.matrix(), nullptr, r, d_r_d_pose, d_r_d_alignment, static_cast<Jacobian3*>(nullptr));
    return r;
  }
  /// Typed API, (c): r(T_W_Bi, b) with the constant R_A0_W.
  Residual operator()(const SE3<T>& T_W_Bi, const Vec3<T>& b_A0_m, PoseJacobian* d_r_d_pose = nullptr,
                      Jacobian3* d_r_d_bias = nullptr) const
    requires(!kAlign && kBias)
  {
    Residual r;
    compute(T_W_Bi, R_A0_W_, b_A0_m.data(), r, d_r_d_pose, static_cast<Jacobian3*>(nullptr), d_r_d_bias);
    return r;
  }
  /// Typed API, (b) + (c): r(T_W_Bi, R_A0_W, b).
  Residual operator()(const SE3<T>& T_W_Bi, const SO3<T>& R_A0_W, const Vec3<T>& b_A0_m,
                      PoseJacobian* d_r_d_pose = nullptr, Jacobian3* d_r_d_alignment = nullptr,
                      Jacobian3* d_r_d_bias = nullptr) const
    requires(kAlign && kBias)
  {
    Residual r;
    compute(T_W_Bi, R_A0_W.matrix(), b_A0_m.data(), r, d_r_d_pose, d_r_d_alignment, d_r_d_bias);
    return r;
  }

  /// Cost functor entry point (see solver/cost.hpp for the storage and Jacobian layout).
  bool evaluate(const T* const* params, T* residual, T** jacobians) const {
    const SE3<T> T_W_Bi = SE3<T>::fromData(params[0]);
    Eigen::Map<Residual> r(residual);
    auto jac = [&](int i) { return jacobians && i >= 0 ? jacobians[i] : nullptr; };
    Eigen::Map<PoseJacobian> Jp(jac(0));
    Eigen::Map<Jacobian3> Ja(jac(kAlignBlock));
    Eigen::Map<Jacobian3> Jb(jac(kBiasBlock));
    const T* b = nullptr;
    if constexpr (kBias) b = params[kBiasBlock];
    if constexpr (kAlign) {
      const Mat3<T> R_A0_W = SO3<T>::fromData(params[kAlignBlock]).matrix();
      compute(T_W_Bi, R_A0_W, b, r, Jp.data() ? &Jp : nullptr, Ja.data() ? &Ja : nullptr, Jb.data() ? &Jb : nullptr);
    } else {
      compute(T_W_Bi, R_A0_W_, b, r, Jp.data() ? &Jp : nullptr, static_cast<decltype(&Ja)>(nullptr),
              Jb.data() ? &Jb : nullptr);
    }
    return r.allFinite();
  }

  const Vec3<T>& measurement() const { return z_; }
  const Vec3<T>& leverArm() const { return t_B_A_; }
  /// Antenna position at the first fix in W, p_W_A0 = R_W_B0 t_B_A + t_W_B0 [m].
  const Vec3<T>& antennaOrigin() const { return p_W_A0_; }
  /// The constant R_A0_W (identity when it is estimated).
  const Mat3<T>& alignment() const { return R_A0_W_; }

 private:
  struct OriginTag {};
  GnssPositionFactor(const Vec3<T>& z, const Vec3<T>& t_B_A, const Vec3<T>& p_W_A0, const Mat3<T>& R_A0_W, OriginTag)
      : z_(z), t_B_A_(t_B_A), R_A0_W_(R_A0_W), p_W_A0_(p_W_A0) {
    checkMeasurement();
    if (!p_W_A0_.allFinite()) throw InvalidInput("GnssPosition: antenna origin p_W_A0 is not finite");
  }
  void checkMeasurement() const {
    if (!z_.allFinite()) throw InvalidInput("GnssPosition: fix z_A0 is not finite");
    if (!t_B_A_.allFinite()) throw InvalidInput("GnssPosition: lever arm t_B_A is not finite");
  }
  void init(const SE3<T>& T_W_B0) {
    checkMeasurement();
    if (!gnss_detail::finitePose(T_W_B0)) throw InvalidInput("GnssPosition: origin pose T_W_B0 is not finite");
    p_W_A0_ = T_W_B0 * t_B_A_;
  }

  template <typename RVec, typename JP, typename JA, typename JB>
  void compute(const SE3<T>& T_W_Bi, const Mat3<T>& R_A0_W, const T* b, RVec& r, JP* d_r_d_pose, JA* d_r_d_align,
               JB* d_r_d_bias) const {
    const Mat3<T> R_W_B = T_W_Bi.rotationMatrix();
    const Vec3<T> a_W = R_W_B * t_B_A_ + (T_W_Bi.translation() - p_W_A0_);
    r = z_ - R_A0_W * a_W;
    if (b) r -= Vec3<T>(b[0], b[1], b[2]);
    if (d_r_d_pose) {
      const Mat3<T> M = R_A0_W * R_W_B;
      // M [t_B_A]×: row i is (m_i × t_B_A)ᵀ since mᵀ [v]× = (m × v)ᵀ.
      for (int i = 0; i < 3; ++i) {
        const Vec3<T> m = M.row(i).transpose();
        d_r_d_pose->template block<1, 3>(i, 0) = m.cross(t_B_A_).transpose();
      }
      d_r_d_pose->template rightCols<3>() = -M;
    }
    if constexpr (kAlign) {
      if (d_r_d_align) {
        for (int i = 0; i < 3; ++i) {
          const Vec3<T> m = R_A0_W.row(i).transpose();
          d_r_d_align->row(i) = m.cross(a_W).transpose();
        }
      }
    }
    if constexpr (kBias) {
      if (d_r_d_bias) *d_r_d_bias = -Mat3<T>::Identity();
    }
  }

  Vec3<T> z_;
  Vec3<T> t_B_A_;
  Mat3<T> R_A0_W_;
  Vec3<T> p_W_A0_;
};

/// (a) blocks (T_W_Bi kPose), R_A0_W constant.
template <typename T>
using GnssPosition = GnssPositionFactor<T, false, false>;
/// (b) blocks (T_W_Bi kPose, R_A0_W kRotation): alignment refinement.
template <typename T>
using GnssPositionAlignment = GnssPositionFactor<T, true, false>;
/// (c) blocks (T_W_Bi kPose, b kEuclidean3), R_A0_W constant: GNSS bias for receiver faults.
template <typename T>
using GnssPositionBias = GnssPositionFactor<T, false, true>;
/// (b) + (c): blocks (T_W_Bi kPose, R_A0_W kRotation, b kEuclidean3).
template <typename T>
using GnssPositionAlignmentBias = GnssPositionFactor<T, true, true>;

static_assert(solver::CostFunctor<GnssPosition<double>>);
static_assert(solver::CostFunctor<GnssPositionAlignment<float>>);
static_assert(solver::CostFunctor<GnssPositionBias<double>>);
static_assert(solver::CostFunctor<GnssPositionAlignmentBias<float>>);

}  // namespace furrow::residuals
