#include "furrow/sim/sensors.hpp"

#include <GeographicLib/LocalCartesian.hpp>

#include <algorithm>
#include <cmath>

#include "furrow/sim/random.hpp"

namespace furrow::sim {

TimeNs stampNs(const Scenario& sc, double t_s, TimeNs offset_ns) {
  return sc.clock.start_ns + static_cast<TimeNs>(std::llround(t_s * 1e9)) + offset_ns;
}

namespace {

bool inPeriodicWindow(double t, double every, double length, double first) {
  if (every <= 0 || length <= 0 || t < first) return false;
  return std::fmod(t - first, every) < length;
}

Vec3<double> normal3(Rng& r) { return Vec3<double>(r.normal(), r.normal(), r.normal()); }

}  // namespace

std::vector<ImuSample> generateImu(const Scenario& sc, const Trajectory& traj) {
  const auto& p = sc.imu;
  Rng rng(sc.seed, "imu");
  const double dt = 1.0 / p.rate_hz;
  const std::int64_t n = static_cast<std::int64_t>(std::floor(sc.duration_s * p.rate_hz)) + 1;
  std::vector<ImuSample> out;
  out.reserve(static_cast<std::size_t>(n));
  Vec3<double> bg = p.noise ? Vec3<double>(normal3(rng) * p.gyro_bias_init) : Vec3<double>::Zero();
  Vec3<double> ba = p.noise ? Vec3<double>(normal3(rng) * p.accel_bias_init) : Vec3<double>::Zero();
  // vibration: three tones per axis with random phases
  Vec3<double> ph_a[3], ph_g[3];
  for (int k = 0; k < 3; ++k) {
    ph_a[k] = Vec3<double>(rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI));
    ph_g[k] = Vec3<double>(rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI), rng.uniform(0, 2 * M_PI));
  }
  const double tone[3] = {1.0, 1.63, 2.71}, rel[3] = {1.0, 0.5, 0.3};
  const double sd_g = p.gyro_noise * std::sqrt(p.rate_hz), sd_a = p.accel_noise * std::sqrt(p.rate_hz);
  const double sw_g = p.gyro_walk * std::sqrt(dt), sw_a = p.accel_walk * std::sqrt(dt);
  const double fs_g = p.gyro_full_scale_dps * M_PI / 180, fs_a = p.accel_full_scale_g * kGravity;
  TimeNs last_stamp = std::numeric_limits<TimeNs>::min();
  for (std::int64_t k = 0; k < n; ++k) {
    // exact sample time on the nanosecond grid
    const TimeNs t_rel_ns = static_cast<TimeNs>(std::llround(static_cast<double>(k) * 1e9 / p.rate_hz));
    const double t = static_cast<double>(t_rel_ns) * 1e-9;
    const MotionSample ms = traj.sample(t);
    ImuSample s;
    s.t_true_s = t;
    s.bg = bg;
    s.ba = ba;
    Vec3<double> w = ms.w_B, a = ms.f_B;
    if (p.noise) {
      const double gain = 0.4 + 0.6 * std::min(1.0, ms.speed_mps / sc.motion.speed_mps);
      for (int j = 0; j < 3; ++j) {
        const double om = 2 * M_PI * p.vibration_freq_hz * tone[j] * t;
        for (int ax = 0; ax < 3; ++ax) {
          a[ax] += gain * p.vibration_accel_mps2 * rel[j] * std::sin(om + ph_a[j][ax]);
          w[ax] += gain * p.vibration_gyro_radps * rel[j] * std::sin(om + ph_g[j][ax]);
        }
      }
      w += bg + normal3(rng) * sd_g;
      a += ba + normal3(rng) * sd_a;
      bg += normal3(rng) * sw_g;
      ba += normal3(rng) * sw_a;
    }
    for (int ax = 0; ax < 3; ++ax) {
      w[ax] = std::clamp(w[ax], -fs_g, fs_g);
      a[ax] = std::clamp(a[ax], -fs_a, fs_a);
    }
    s.gyro_radps = w;
    s.accel_mps2 = a;
    TimeNs jitter = 0;
    if (p.jitter_ns > 0) jitter = static_cast<TimeNs>(std::llround(rng.normal(p.jitter_ns)));
    const double lim = 0.4e9 / p.rate_hz;
    jitter = std::clamp<TimeNs>(jitter, static_cast<TimeNs>(-lim), static_cast<TimeNs>(lim));
    s.t_ns = sc.clock.start_ns + t_rel_ns + jitter;
    if (inPeriodicWindow(t, p.gap_every_s, p.gap_length_s, p.gap_every_s)) continue;
    if (s.t_ns <= last_stamp) continue;  // cannot happen with |jitter| < period/2.5
    last_stamp = s.t_ns;
    out.push_back(s);
  }
  return out;
}

namespace {

void toGeodetic(const Scenario& sc, const Vec3<double>& enu, gnss::Fix& fix) {
  const GeographicLib::LocalCartesian lc(sc.gnss.origin_lat_deg, sc.gnss.origin_lon_deg,
                                         sc.gnss.origin_h_m);
  lc.Reverse(enu.x(), enu.y(), enu.z(), fix.lat_deg, fix.lon_deg, fix.h_ellipsoid_m);
  fix.h_msl_m = fix.h_ellipsoid_m - sc.gnss.geoid_separation_m;
}

Vec3<double> antenna(const Scenario& sc, const MotionSample& ms) {
  const Vec3<double> t_BA(sc.gnss.lever_arm_m[0], sc.gnss.lever_arm_m[1], sc.gnss.lever_arm_m[2]);
  return ms.p_W + ms.R_WB * t_BA;
}

}  // namespace

std::vector<GnssSample> generateGnss(const Scenario& sc, const Trajectory& traj) {
  const auto& g = sc.gnss;
  Rng rng(sc.seed, "gnss");
  const std::int64_t n = static_cast<std::int64_t>(std::floor(sc.duration_s * g.rate_hz)) + 1;
  std::vector<GnssSample> out;
  const double dt = 1.0 / g.rate_hz;
  const double phi = std::exp(-dt / g.bias_tau_s);
  Vec3<double> bias(rng.normal(g.bias_sigma_h_m), rng.normal(g.bias_sigma_h_m),
                    rng.normal(g.bias_sigma_v_m));
  int sats = g.satellites;
  for (std::int64_t i = 0; i < n; ++i) {
    const TimeNs t_rel_ns = static_cast<TimeNs>(std::llround(static_cast<double>(i) * 1e9 / g.rate_hz));
    const double t = static_cast<double>(t_rel_ns) * 1e-9;
    const MotionSample ms = traj.sample(t);
    GnssSample s;
    s.true_enu_m = antenna(sc, ms);
    // Gauss-Markov bias: stationary σ preserved with b ← φ b + √(1-φ²) σ n
    const double q = std::sqrt(1.0 - phi * phi);
    if (i > 0)
      bias = phi * bias + q * Vec3<double>(rng.normal(g.bias_sigma_h_m), rng.normal(g.bias_sigma_h_m),
                                           rng.normal(g.bias_sigma_v_m));
    if (rng.uniform() < 0.01) sats = std::clamp(sats + (rng.uniform() < 0.5 ? -1 : 1), std::max(4, g.satellites - 3), g.satellites + 3);
    const bool degraded = inPeriodicWindow(t, g.degraded_every_s, g.degraded_length_s, 0.5 * g.degraded_every_s);
    const double sh = g.sigma_m * (degraded ? g.degraded_sigma_scale : 1.0);
    const double sv = sh * g.sigma_up_scale;
    Vec3<double> err(rng.normal(sh), rng.normal(sh), rng.normal(sv));
    err += bias;
    const bool outlier = rng.uniform() < g.outlier_probability;
    const Vec3<double> out_err(rng.normal(g.outlier_sigma_m), rng.normal(g.outlier_sigma_m),
                               rng.normal(g.outlier_sigma_m * 1.5));
    if (outlier) err += out_err;
    s.reported_enu_m = s.true_enu_m + err;
    s.fix.t_ns = stampNs(sc, t, sc.clock.gnss_offset_ns);
    s.fix.t_utc_ns = stampNs(sc, t);
    const double rh = g.reported_sigma_scale * std::hypot(sh, g.bias_sigma_h_m);
    const double rv = g.reported_sigma_scale * std::hypot(sv, g.bias_sigma_v_m);
    s.fix.cov_enu_m2 = Vec3<double>(rh * rh, rh * rh, rv * rv).asDiagonal();
    s.fix.cov_source = gnss::CovarianceSource::kReceiver;
    s.fix.quality = degraded ? gnss::FixQuality::kSingle : gnss::FixQuality::kDgps;
    s.fix.satellites = degraded ? std::max(4, sats - 4) : sats;
    s.fix.hdop = std::max(0.5, rh);
    s.valid = !inPeriodicWindow(t, g.dropout_every_s, g.dropout_length_s, 0.5 * g.dropout_every_s);
    if (!s.valid) {
      s.fix.quality = gnss::FixQuality::kNone;
      s.fix.satellites = std::min(3, sats);
    }
    toGeodetic(sc, s.reported_enu_m, s.fix);
    out.push_back(s);
  }
  return out;
}

std::vector<GnssSample> generateRtk(const Scenario& sc, const Trajectory& traj) {
  const auto& g = sc.gnss;
  Rng rng(sc.seed, "rtk");
  const std::int64_t n = static_cast<std::int64_t>(std::floor(sc.duration_s * g.rate_hz)) + 1;
  std::vector<GnssSample> out;
  for (std::int64_t i = 0; i < n; ++i) {
    const TimeNs t_rel_ns = static_cast<TimeNs>(std::llround(static_cast<double>(i) * 1e9 / g.rate_hz));
    const double t = static_cast<double>(t_rel_ns) * 1e-9;
    GnssSample s;
    s.true_enu_m = antenna(sc, traj.sample(t));
    s.reported_enu_m = s.true_enu_m + Vec3<double>(rng.normal(g.rtk_sigma_m), rng.normal(g.rtk_sigma_m),
                                                   rng.normal(2 * g.rtk_sigma_m));
    s.fix.t_ns = stampNs(sc, t, sc.clock.gnss_offset_ns);
    s.fix.t_utc_ns = stampNs(sc, t);
    const double r = std::max(g.rtk_sigma_m, 1e-3);
    s.fix.cov_enu_m2 = Vec3<double>(r * r, r * r, 4 * r * r).asDiagonal();
    s.fix.cov_source = gnss::CovarianceSource::kReceiver;
    s.fix.quality = gnss::FixQuality::kRtkFixed;
    s.fix.satellites = g.satellites + 4;
    s.fix.hdop = 0.7;
    toGeodetic(sc, s.reported_enu_m, s.fix);
    out.push_back(s);
  }
  return out;
}

}  // namespace furrow::sim
