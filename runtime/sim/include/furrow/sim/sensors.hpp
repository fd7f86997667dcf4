#pragma once
/// @file
/// IMU and GNSS measurements generated from the ground-truth trajectory.
///
/// IMU (sample k at true time t_k = k / rate):
///   ω̃ = sat(ω_B + b_g + n_g + vib_g),  ã = sat(f_B + b_a + n_a + vib_a)
/// with discrete white noise n ~ N(0, σ²·rate) from the continuous density σ, biases as random
/// walks b_{k+1} = b_k + σ_w·√Δt·N(0, I) (Forster et al., T-RO 2017, sec. IV; Kalibr's IMU noise
/// model), vibration as a sum of sinusoids near `vibration_freq_hz` scaled with speed, and
/// saturation at the full scale. The stamp is t_k plus Gaussian jitter; gaps drop samples.
///
/// GNSS (fix i at t_i = i / rate): antenna p_A = p_WB + R_WB·t_BA; the conventional receiver
/// reports p_A + white error + a first-order Gauss-Markov bias + rare multipath outliers, with
/// dropouts, degraded (single-point) phases and a reported covariance that can understate the
/// error; the RTK track reports p_A + N(0, σ_rtk²). Geodetic coordinates from the local ENU
/// frame at the configured origin (GeographicLib::LocalCartesian).

#include <vector>

#include "furrow/gnss/fix.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/sim/trajectory.hpp"

namespace furrow::sim {

struct ImuSample {
  TimeNs t_ns = 0;          ///< stamp (with jitter)
  double t_true_s = 0;      ///< true sampling time since the start [s]
  Vec3<double> gyro_radps;  ///< measured angular velocity
  Vec3<double> accel_mps2;  ///< measured specific force
  Vec3<double> bg, ba;      ///< true biases at this sample
};

/// IMU measurements over [0, duration].
std::vector<ImuSample> generateImu(const Scenario& sc, const Trajectory& traj);

struct GnssSample {
  gnss::Fix fix;               ///< what the receiver reports (t_ns is the stamp)
  Vec3<double> true_enu_m;     ///< true antenna position in the local ENU frame
  Vec3<double> reported_enu_m; ///< reported position in the local ENU frame
  bool valid = true;           ///< false during a dropout (quality kNone, no position)
};

/// The conventional receiver's fixes (dropouts included as invalid samples).
std::vector<GnssSample> generateGnss(const Scenario& sc, const Trajectory& traj);
/// The RTK track (ground truth for position-only evaluation).
std::vector<GnssSample> generateRtk(const Scenario& sc, const Trajectory& traj);

/// Sensor time stamp from a true time since the start [s].
TimeNs stampNs(const Scenario& sc, double t_s, TimeNs offset_ns = 0);

}  // namespace furrow::sim
