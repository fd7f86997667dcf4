#pragma once
/// @file
/// The IMU implementation of `PoseAtTime` for `associatePropagated`: keyframe k's navigation
/// state is carried forward to a fix's stamp by preintegrating the IMU from the keyframe
/// (furrow/imu/preintegration.hpp) and predicting with the keyframe's biases:
///
///   R(t) = R_k ΔR,  p(t) = p_k + v_k Δt + ½ g Δt² + R_k Δp       (Forster et al. 2017, eq. 33)
///
/// so a fix taken between keyframes is used at its own time instead of being discarded by the
/// nearest-keyframe threshold. The GNSS factor then constrains the antenna position
/// p(t) + R(t) t_BA.

#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "furrow/gnss/association.hpp"
#include "furrow/imu/preintegration.hpp"

namespace furrow::gnss {

/// A PoseAtTime over `keyframes` (their `t_ns` must match the keyframe stamps given to
/// associatePropagated, same order) and the IMU `samples` (strictly increasing stamps).
/// Inputs are copied, so the callable may outlive them. It returns nullopt for t before the
/// keyframe (no backward propagation), an unknown keyframe index, or IMU samples that do not
/// cover [t_k, t]; it never throws for those. `gravity_W` [m/s²] in the world frame.
inline PoseAtTime makeImuPoseAtTime(std::span<const NavState<double>> keyframes,
                                    std::span<const imu::ImuSample<double>> samples,
                                    const imu::ImuNoise<double>& noise,
                                    const Vec3<double>& gravity_W = imu::defaultGravity<double>()) {
  auto kf = std::make_shared<const std::vector<NavState<double>>>(keyframes.begin(), keyframes.end());
  auto imu_samples = std::make_shared<const std::vector<imu::ImuSample<double>>>(samples.begin(), samples.end());
  noise.validate();
  return [kf, imu_samples, noise, gravity_W](std::size_t k, TimeNs t_ns) -> std::optional<SE3<double>> {
    if (k >= kf->size()) return std::nullopt;
    const NavState<double>& s = (*kf)[k];
    if (t_ns < s.t_ns) return std::nullopt;
    if (t_ns == s.t_ns) return s.T_W_B;
    const auto& v = *imu_samples;
    if (v.empty() || v.front().t_ns > s.t_ns || v.back().t_ns < t_ns) return std::nullopt;
    // Only the samples around [t_k, t] are needed.
    auto lo = std::upper_bound(v.begin(), v.end(), s.t_ns,
                               [](TimeNs t, const imu::ImuSample<double>& x) { return t < x.t_ns; });
    if (lo != v.begin()) --lo;
    auto hi = std::lower_bound(v.begin(), v.end(), t_ns,
                               [](const imu::ImuSample<double>& x, TimeNs t) { return x.t_ns < t; });
    if (hi != v.end()) ++hi;
    const std::span<const imu::ImuSample<double>> window(&*lo, std::size_t(hi - lo));
    const auto pre = imu::ImuPreintegration<double>::fromSamples(window, s.t_ns, t_ns, noise, s.b_g, s.b_a);
    return pre.predict(s, gravity_W).T_W_B;
  };
}

}  // namespace furrow::gnss
