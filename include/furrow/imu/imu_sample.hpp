#pragma once
/// @file
/// IMU measurements and the IMU noise model.
///
/// The noise model is the usual continuous-time one (Forster et al., "On-Manifold Preintegration
/// for Real-Time Visual-Inertial Odometry", T-RO 2017; the Kalibr "IMU Noise Model" and
/// EuRoC `sensor.yaml` convention):
///
///   ω̃(t) = ω(t) + b_g(t) + η_g(t),   ã(t) = R_W_Bᵀ (a_W(t) - g) + b_a(t) + η_a(t),
///   ḃ_g = η_bg,  ḃ_a = η_ba,
///
/// with η_* white Gaussian processes given by their spectral densities σ_* (one-sided, per axis).
/// Over an interval δt the discrete equivalents are
///
///   white noise (average of η over δt):   σ_d = σ_c / √δt
///   random walk (increment over δt):      σ_d = σ_c · √δt
///
/// (the mean of white noise over δt has variance σ_c²/δt; a Wiener process gains σ_c² δt). For
/// a sensor sampled every Δt the per-sample noise is σ_c/√Δt and the bias change per sample
/// is σ_c·√Δt.

#include <cmath>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"

namespace furrow::imu {

/// One IMU reading, both vectors in the IMU (body) frame.
template <typename T>
struct ImuSample {
  TimeNs t_ns = 0;                    ///< time stamp [ns]
  Vec3<T> gyro = Vec3<T>::Zero();     ///< angular rate ω̃ [rad/s]
  Vec3<T> accel = Vec3<T>::Zero();    ///< specific force ã [m/s²]

  bool allFinite() const { return gyro.allFinite() && accel.allFinite(); }

  template <typename U>
  ImuSample<U> cast() const {
    return ImuSample<U>{t_ns, gyro.template cast<U>(), accel.template cast<U>()};
  }
};

using ImuSampled = ImuSample<double>;
using ImuSamplef = ImuSample<float>;

/// Continuous-time noise densities of an IMU (per axis, isotropic).
template <typename T>
struct ImuNoise {
  T gyro_noise_density = T(0);    ///< σ_g  [rad/s/√Hz]  gyro white noise
  T accel_noise_density = T(0);   ///< σ_a  [m/s²/√Hz]   accel white noise
  T gyro_random_walk = T(0);      ///< σ_bg [rad/s²/√Hz] gyro bias diffusion
  T accel_random_walk = T(0);     ///< σ_ba [m/s³/√Hz]   accel bias diffusion

  /// The VI-sensor ADIS16448 of the EuRoC MAV dataset (its `imu0/sensor.yaml`).
  static ImuNoise euroc() { return ImuNoise{T(1.6968e-4), T(2.0e-3), T(1.9393e-5), T(3.0e-3)}; }

  /// Discrete white-noise standard deviation of the gyro over δt: σ_g / √δt [rad/s].
  T gyroStd(T dt_s) const { return gyro_noise_density / std::sqrt(dt_s); }
  /// Discrete white-noise standard deviation of the accel over δt: σ_a / √δt [m/s²].
  T accelStd(T dt_s) const { return accel_noise_density / std::sqrt(dt_s); }
  /// Standard deviation of the gyro-bias change over δt: σ_bg · √δt [rad/s].
  T gyroBiasStepStd(T dt_s) const { return gyro_random_walk * std::sqrt(dt_s); }
  /// Standard deviation of the accel-bias change over δt: σ_ba · √δt [m/s²].
  T accelBiasStepStd(T dt_s) const { return accel_random_walk * std::sqrt(dt_s); }

  /// Throws InvalidInput unless all four densities are finite and ≥ 0.
  void validate() const {
    const T v[4] = {gyro_noise_density, accel_noise_density, gyro_random_walk, accel_random_walk};
    const char* names[4] = {"gyro_noise_density", "accel_noise_density", "gyro_random_walk",
                            "accel_random_walk"};
    for (int i = 0; i < 4; ++i) {
      if (!std::isfinite(double(v[i])) || v[i] < T(0)) {
        throw InvalidInput(std::string("ImuNoise: ") + names[i] + " must be finite and >= 0, got " +
                           std::to_string(double(v[i])));
      }
    }
  }

  bool operator==(const ImuNoise&) const = default;

  template <typename U>
  ImuNoise<U> cast() const {
    return ImuNoise<U>{U(gyro_noise_density), U(accel_noise_density), U(gyro_random_walk),
                       U(accel_random_walk)};
  }
};

/// Gravity in a z-up world frame [m/s²], the default of every inertial function.
template <typename T>
Vec3<T> defaultGravity() {
  return Vec3<T>(T(0), T(0), T(-9.81));
}

}  // namespace furrow::imu
