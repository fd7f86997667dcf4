#pragma once
/// @file
/// The robot's ground-truth motion over an arable field: passes along the furrows joined by
/// headland U-turns, with speed changes, standstills and ground-roughness vibration.
///
/// Construction (everything analytic, so that the IMU is exact):
/// - Path in the field frame F (x along the rows, y across, z up), by arc length s: straight
///   passes and U-turns whose curvature is the bump κ(s) = ±(π/L)·30u²(1-u)², u = (s-s₀)/L, so
///   the heading is θ = θ₀ ± π·S₅(u) with the quintic smoothstep S₅ = 10u³-15u⁴+6u⁵. Curvature
///   and its derivative vanish at the joints: heading C², position C³ in s. The turn length L
///   is chosen so that the lateral offset equals `turn_row_skip` row spacings (the forward
///   offset of a symmetric turn is zero). Turn positions come from 24-point Gauss-Legendre
///   quadrature of (cos θ, sin θ).
/// - Speed v(t) in pieces v₀ + (v₁-v₀)·S₅(τ): acceleration C¹, jerk continuous; s(t) is closed
///   form.
/// - Roughness: roll, pitch and heave are sums of sinusoids of the travelled distance (so they
///   stop when the robot stops; a wavelength λ at speed v vibrates at v/λ Hz).
/// - Attitude R_FB = Rz(ψ)·Ry(β)·Rx(α), ψ = path heading, β pitch, α roll (body x forward,
///   y left, z up); body rates from the ZYX kinematics; specific force f_B = R_WBᵀ(a_W - g_W).
/// The world frame W is the local ENU frame at the GNSS origin; F is W rotated about z so that
/// x points along the row azimuth.

#include <vector>

#include "furrow/lie/se3.hpp"
#include "furrow/sim/scenario.hpp"

namespace furrow::sim {

/// Standard gravity used by the generator [m/s²] (g_W = [0, 0, -kGravity]).
inline constexpr double kGravity = 9.81;

/// The true kinematic state at one instant (world frame W = ENU).
struct MotionSample {
  double t_s = 0;           ///< time since the start [s]
  Vec3<double> p_W;         ///< IMU (body) position [m]
  Vec3<double> v_W;         ///< velocity [m/s]
  Vec3<double> a_W;         ///< acceleration [m/s²]
  SO3<double> R_WB;         ///< body attitude
  Vec3<double> w_B;         ///< angular velocity in the body frame [rad/s]
  Vec3<double> f_B;         ///< specific force in the body frame [m/s²]
  double speed_mps = 0;     ///< path speed
  double s_m = 0;           ///< travelled distance along the path
  SE3<double> T_WB() const { return SE3<double>(R_WB, p_W); }
};

class Trajectory {
 public:
  /// Plans the motion for the scenario (long enough for its duration). Throws InvalidInput
  /// when the geometry cannot be driven (e.g. a headland too short for the U-turn).
  explicit Trajectory(const Scenario& sc);

  MotionSample sample(double t_s) const;
  double duration_s() const { return duration_s_; }

  /// Rotation from the field frame to the world frame (about z).
  const SO3<double>& R_WF() const { return R_WF_; }
  /// Furrow indices driven (one per pass, in order), and the lateral position of furrow k.
  const std::vector<int>& passFurrows() const { return pass_furrows_; }
  double furrowY(int k) const { return (k + start_offset_) * spacing_; }
  int minFurrow() const;
  int maxFurrow() const;
  /// The 2-D path in the field frame at distance s: position, heading.
  void pathAt(double s, double& x, double& y, double& heading, double& curvature) const;
  /// Forward extent of the U-turn beyond the point where it starts [m].
  double turnForwardExtent_m() const { return turn_extent_m_; }

 private:
  struct PathSeg {
    double s0, len;
    double x0, y0, th0;
    int turn;  // 0 straight, ±1 turn direction
  };
  struct SpeedSeg {
    double t0, dur, s0, v0, v1;
  };
  void addRamp(double v1);
  void addHoldDistance(double dist);
  void addHoldTime(double dur);
  void turnOffset(double len_turn, double u, double& dx, double& dy) const;
  void roughness(double s, Vec3<double>& val, Vec3<double>& d1, Vec3<double>& d2) const;

  double spacing_ = 0.52, start_offset_ = 0.5, accel_time_ = 3, imu_height_ = 0.5;
  double turn_len_ = 1, turn_extent_m_ = 0, duration_s_ = 0;
  std::vector<PathSeg> path_;
  std::vector<SpeedSeg> speed_;
  std::vector<int> pass_furrows_;
  SO3<double> R_WF_;
  // roughness terms: for roll, pitch, heave: amplitude, wave number, phase
  struct Wave {
    double amp, k, phase;
  };
  std::vector<Wave> waves_[3];
};

}  // namespace furrow::sim
