#include "furrow/sim/trajectory.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "furrow/common/error.hpp"
#include "furrow/sim/random.hpp"

namespace furrow::sim {

namespace {

double s5(double u) { return u * u * u * (10.0 + u * (-15.0 + 6.0 * u)); }
// ∫₀^τ S₅
double i5(double u) { return u * u * u * u * (2.5 + u * (-3.0 + u)); }
double ds5(double u) { return 30.0 * u * u * (1.0 - u) * (1.0 - u); }

// 24-point Gauss-Legendre nodes and weights on [-1, 1] (Newton iteration on P_n).
struct GaussLegendre {
  static constexpr int n = 24;
  std::array<double, n> x{}, w{};
  GaussLegendre() {
    for (int i = 0; i < n; ++i) {
      double z = std::cos(M_PI * (i + 0.75) / (n + 0.5));
      double dp = 1.0;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1.0, p1 = z;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1.0);
        const double dz = p1 / dp;
        z -= dz;
        if (std::abs(dz) < 1e-16) break;
      }
      x[i] = z;
      w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
  }
};
const GaussLegendre& gl() {
  static const GaussLegendre g;
  return g;
}

// ∫₀^u (cos πS₅, sin πS₅) du'
void unitTurnIntegral(double u, double& cx, double& cy) {
  const auto& g = gl();
  cx = cy = 0.0;
  for (int i = 0; i < GaussLegendre::n; ++i) {
    const double uu = 0.5 * u * (g.x[i] + 1.0);
    const double th = M_PI * s5(uu);
    cx += g.w[i] * std::cos(th);
    cy += g.w[i] * std::sin(th);
  }
  cx *= 0.5 * u;
  cy *= 0.5 * u;
}

}  // namespace

void Trajectory::turnOffset(double len_turn, double u, double& dx, double& dy) const {
  unitTurnIntegral(u, dx, dy);
  dx *= len_turn;
  dy *= len_turn;
}

void Trajectory::addRamp(double v1) {
  const SpeedSeg& b = speed_.back();
  const double t0 = b.t0 + b.dur, s0 = b.s0 + b.dur * (b.v0 + b.v1) * 0.5;
  speed_.push_back({t0, accel_time_, s0, b.v1, v1});
}
void Trajectory::addHoldDistance(double dist) {
  const SpeedSeg& b = speed_.back();
  if (b.v1 <= 0) throw InvalidInput("internal: distance hold at standstill");
  if (dist <= 1e-9) return;
  const double t0 = b.t0 + b.dur, s0 = b.s0 + b.dur * (b.v0 + b.v1) * 0.5;
  speed_.push_back({t0, dist / b.v1, s0, b.v1, b.v1});
}
void Trajectory::addHoldTime(double dur) {
  const SpeedSeg& b = speed_.back();
  if (dur <= 0) return;
  const double t0 = b.t0 + b.dur, s0 = b.s0 + b.dur * (b.v0 + b.v1) * 0.5;
  speed_.push_back({t0, dur, s0, b.v1, b.v1});
}

Trajectory::Trajectory(const Scenario& sc) {
  const auto& m = sc.motion;
  const auto& f = sc.field;
  spacing_ = f.row_spacing_m;
  start_offset_ = m.start_row_offset;
  accel_time_ = m.accel_time_s;
  imu_height_ = m.imu_height_m;
  duration_s_ = sc.duration_s;
  R_WF_ = SO3<double>::exp(Vec3<double>(0, 0, M_PI / 2 - sc.gnss.field_heading_deg * M_PI / 180));

  // U-turn geometry: lateral offset d = skip · spacing.
  double cx1, cy1, cxh, cyh;
  unitTurnIntegral(1.0, cx1, cy1);
  unitTurnIntegral(0.5, cxh, cyh);
  const double d = m.turn_row_skip * spacing_;
  turn_len_ = d / cy1;
  turn_extent_m_ = turn_len_ * cxh;
  const double entry = 0.5;  // straight drive into the headland before turning
  if (entry + turn_extent_m_ + 1.0 > f.headland_m)
    throw InvalidInput("field.headland_m = " + std::to_string(f.headland_m) +
                       " m is too short for the U-turn (needs " +
                       std::to_string(entry + turn_extent_m_ + 1.0) +
                       " m; reduce motion.turn_row_skip or lengthen the headland)");

  Rng rng(sc.seed, "motion");
  for (int w = 0; w < 3; ++w) {
    const double amp = w == 0   ? m.roll_amplitude_deg * M_PI / 180
                       : w == 1 ? m.pitch_amplitude_deg * M_PI / 180
                                : m.heave_amplitude_m;
    const double lam[3] = {1.0, 0.57, 1.9}, rel[3] = {0.7, 0.35, 0.5};
    for (int k = 0; k < 3; ++k) {
      const double l = m.roughness_wavelength_m * lam[k] * rng.uniform(0.85, 1.15);
      waves_[w].push_back({amp * rel[k], 2 * M_PI / l, rng.uniform(0, 2 * M_PI)});
    }
  }

  // Initial standstill.
  speed_.push_back({0.0, std::max(m.start_standstill_s, 1e-3), 0.0, 0.0, 0.0});
  const double L = f.row_length_m;
  double s_path = 0.0, next_standstill = m.standstill_every_m;
  double x = 0.5;  // start half a metre into the row
  const int max_passes = 100000;
  for (int pass = 0; pass < max_passes; ++pass) {
    const int furrow = m.first_pass_row + pass * m.turn_row_skip;
    pass_furrows_.push_back(furrow);
    const int dir = pass % 2 == 0 ? 1 : -1;
    const double x_end = dir > 0 ? L + entry : -entry;
    const double len = std::abs(x_end - x);
    path_.push_back({s_path, len, x, furrowY(furrow), dir > 0 ? 0.0 : M_PI, 0});
    // speed plan on the straight
    const int chunks = std::max(1, static_cast<int>(std::lround(len / std::max(m.speed_change_every_m, 1.0))));
    const double chunk_len = len / chunks;
    for (int c = 0; c < chunks; ++c) {
      const double v_prev = speed_.back().v1;
      const double v_c = m.speed_mps + m.speed_variation_mps * rng.uniform(-1.0, 1.0);
      double used = accel_time_ * 0.5 * (v_prev + v_c);
      const bool last = c == chunks - 1;
      const double s_chunk_end = s_path + (c + 1) * chunk_len;
      const bool stop = !last && m.standstill_every_m > 0 && s_chunk_end >= next_standstill;
      if (stop) used += accel_time_ * 0.5 * v_c;
      if (last) used += accel_time_ * 0.5 * (v_c + m.turn_speed_mps);
      const double hold = chunk_len - used;
      if (hold < 0)
        throw InvalidInput("the rows are too short for the speed plan: " +
                           std::to_string(chunk_len) + " m per speed change, " +
                           std::to_string(used) +
                           " m needed (motion.speed_change_every_m, motion.accel_time_s)");
      addRamp(v_c);
      addHoldDistance(hold);
      if (stop) {
        addRamp(0.0);
        addHoldTime(m.standstill_s);
        while (next_standstill <= s_chunk_end) next_standstill += m.standstill_every_m;
      }
      if (last) addRamp(m.turn_speed_mps);
    }
    s_path += len;
    // U-turn
    path_.push_back({s_path, turn_len_, x_end, furrowY(furrow), dir > 0 ? 0.0 : M_PI, dir});
    addHoldDistance(turn_len_);
    s_path += turn_len_;
    x = x_end;
    const SpeedSeg& b = speed_.back();
    if (b.t0 + b.dur > duration_s_ + 5.0) break;
  }
  // a final long hold so that sampling slightly past the plan stays defined
  addHoldDistance(std::max(1.0, speed_.back().v1 * 10.0));
  path_.push_back({s_path, 1e9, x, furrowY(pass_furrows_.back() + m.turn_row_skip),
                   pass_furrows_.size() % 2 == 1 ? M_PI : 0.0, 0});
}

int Trajectory::minFurrow() const { return *std::min_element(pass_furrows_.begin(), pass_furrows_.end()); }
int Trajectory::maxFurrow() const {
  return *std::max_element(pass_furrows_.begin(), pass_furrows_.end()) + 1;
}

void Trajectory::pathAt(double s, double& x, double& y, double& heading, double& curvature) const {
  auto it = std::upper_bound(path_.begin(), path_.end(), s,
                             [](double v, const PathSeg& p) { return v < p.s0; });
  const PathSeg& p = it == path_.begin() ? path_.front() : *(it - 1);
  const double ds = std::max(0.0, s - p.s0);
  if (p.turn == 0) {
    x = p.x0 + std::cos(p.th0) * ds;
    y = p.y0 + std::sin(p.th0) * ds;
    heading = p.th0;
    curvature = 0.0;
    return;
  }
  const double u = std::min(1.0, ds / p.len);
  double dx, dy;
  turnOffset(p.len, u, dx, dy);
  dy *= p.turn;
  const double c = std::cos(p.th0), sn = std::sin(p.th0);
  x = p.x0 + c * dx - sn * dy;
  y = p.y0 + sn * dx + c * dy;
  heading = p.th0 + p.turn * M_PI * s5(u);
  curvature = p.turn * M_PI / p.len * ds5(u);
}

void Trajectory::roughness(double s, Vec3<double>& val, Vec3<double>& d1, Vec3<double>& d2) const {
  for (int w = 0; w < 3; ++w) {
    double a = 0, b = 0, c = 0;
    for (const auto& wave : waves_[w]) {
      const double ph = wave.k * s + wave.phase;
      const double sn = std::sin(ph), cs = std::cos(ph);
      a += wave.amp * sn;
      b += wave.amp * wave.k * cs;
      c -= wave.amp * wave.k * wave.k * sn;
    }
    val[w] = a;
    d1[w] = b;
    d2[w] = c;
  }
}

MotionSample Trajectory::sample(double t) const {
  auto it = std::upper_bound(speed_.begin(), speed_.end(), t,
                             [](double v, const SpeedSeg& p) { return v < p.t0; });
  const SpeedSeg& g = it == speed_.begin() ? speed_.front() : *(it - 1);
  const double tau = std::clamp((t - g.t0) / g.dur, 0.0, 1.0);
  const double dv = g.v1 - g.v0;
  // past the end of the last piece: constant speed extrapolation
  const double extra = std::max(0.0, t - (g.t0 + g.dur));
  const double s = g.s0 + g.dur * (g.v0 * tau + dv * i5(tau)) + g.v1 * extra;
  const double v = g.v0 + dv * s5(tau);
  const double a = extra > 0 ? 0.0 : dv / g.dur * ds5(tau);

  double x, y, th, kappa;
  pathAt(s, x, y, th, kappa);
  Vec3<double> r, r1, r2;
  roughness(s, r, r1, r2);
  const double roll = r[0], pitch = r[1], heave = r[2];
  const double roll_d = r1[0] * v, pitch_d = r1[1] * v, yaw_d = kappa * v;
  const double z_d = r1[2] * v, z_dd = r2[2] * v * v + r1[2] * a;

  const double ct = std::cos(th), st = std::sin(th);
  const Vec3<double> p_F(x, y, imu_height_ + heave);
  const Vec3<double> v_F(v * ct, v * st, z_d);
  const Vec3<double> a_F(a * ct - v * v * kappa * st, a * st + v * v * kappa * ct, z_dd);

  const SO3<double> R_FB = SO3<double>::exp(Vec3<double>(0, 0, th)) *
                           SO3<double>::exp(Vec3<double>(0, pitch, 0)) *
                           SO3<double>::exp(Vec3<double>(roll, 0, 0));
  const double sa = std::sin(roll), ca = std::cos(roll), sb = std::sin(pitch), cb = std::cos(pitch);
  MotionSample out;
  out.t_s = t;
  out.w_B = Vec3<double>(roll_d - yaw_d * sb, pitch_d * ca + yaw_d * cb * sa,
                         yaw_d * cb * ca - pitch_d * sa);
  out.R_WB = R_WF_ * R_FB;
  out.p_W = R_WF_ * p_F;
  out.v_W = R_WF_ * v_F;
  out.a_W = R_WF_ * a_F;
  out.f_B = out.R_WB.inverse() * (out.a_W + Vec3<double>(0, 0, kGravity));
  out.speed_mps = v;
  out.s_m = s;
  return out;
}

}  // namespace furrow::sim
