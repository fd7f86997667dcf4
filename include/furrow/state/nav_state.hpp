#pragma once
/// @file
/// The navigation state of a keyframe or frame: pose of the IMU body in the world, world
/// velocity and the IMU biases.
///
/// Tangent (15-dof) order, documented once and used everywhere:
///
///   | index | block | meaning                        | ⊕                          |
///   |-------|-------|--------------------------------|----------------------------|
///   | 0-2   | δφ    | body rotation [rad]            | R_W_B ← R_W_B · Exp(δφ)    |
///   | 3-5   | δp    | body position [m], body frame  | t_W_B ← t_W_B + R_W_B · δp |
///   | 6-8   | δv    | velocity in W [m/s]            | v_W ← v_W + δv             |
///   | 9-11  | δb_g  | gyro bias [rad/s]              | b_g ← b_g + δb_g           |
///   | 12-14 | δb_a  | accel bias [m/s²]              | b_a ← b_a + δb_a           |
///
/// The first six are exactly `SE3::plus` (see se3.hpp).

#include "furrow/lie/se3.hpp"

namespace furrow {

template <typename T>
struct NavState {
  using Scalar = T;
  using Tangent = Vec15<T>;
  static constexpr int kTangentDim = 15;
  static constexpr int kRot = 0, kPos = 3, kVel = 6, kBg = 9, kBa = 12;  ///< tangent offsets

  TimeNs t_ns = 0;                     ///< time stamp [ns]
  SE3<T> T_W_B;                        ///< IMU body → world
  Vec3<T> v_W = Vec3<T>::Zero();       ///< body velocity in the world frame [m/s]
  Vec3<T> b_g = Vec3<T>::Zero();       ///< gyro bias [rad/s]
  Vec3<T> b_a = Vec3<T>::Zero();       ///< accel bias [m/s²]

  NavState plus(const Tangent& d) const {
    NavState out = *this;
    out.T_W_B = T_W_B.plus(d.template head<6>());
    out.v_W += d.template segment<3>(kVel);
    out.b_g += d.template segment<3>(kBg);
    out.b_a += d.template segment<3>(kBa);
    return out;
  }
  /// `this ⊖ other`, the exact inverse of plus: `other.plus(this.minus(other)) == this`.
  Tangent minus(const NavState& other) const {
    Tangent d;
    d.template head<6>() = T_W_B.minus(other.T_W_B);
    d.template segment<3>(kVel) = v_W - other.v_W;
    d.template segment<3>(kBg) = b_g - other.b_g;
    d.template segment<3>(kBa) = b_a - other.b_a;
    return d;
  }
  bool allFinite() const {
    return T_W_B.so3().quaternion().coeffs().allFinite() && T_W_B.translation().allFinite() &&
           v_W.allFinite() && b_g.allFinite() && b_a.allFinite();
  }
  template <typename U>
  NavState<U> cast() const {
    NavState<U> o;
    o.t_ns = t_ns;
    o.T_W_B = T_W_B.template cast<U>();
    o.v_W = v_W.template cast<U>();
    o.b_g = b_g.template cast<U>();
    o.b_a = b_a.template cast<U>();
    return o;
  }
};

using NavStated = NavState<double>;
using NavStatef = NavState<float>;

}  // namespace furrow
