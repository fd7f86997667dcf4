#include "furrow/live/navigator.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "furrow/common/error.hpp"

namespace furrow::live {

const char* toString(NavMode m) {
  switch (m) {
    case NavMode::kNone: return "none";
    case NavMode::kVisual: return "visual";
    case NavMode::kGnssInertial: return "gnss_inertial";
    case NavMode::kInertial: return "inertial";
  }
  return "?";
}

namespace {
imu::InsFilter<double>::Options filterOptions(const NavigatorOptions& o) {
  imu::InsFilter<double>::Options f;
  f.noise = o.noise;
  f.gravity = o.gravity;
  f.gate_chi2 = o.gate_chi2;
  return f;
}
TimeNs toNs(double s) { return static_cast<TimeNs>(std::llround(s * 1e9)); }
}  // namespace

Navigator::Navigator(const NavigatorOptions& options) : o_(options), filter_(filterOptions(options)) {
  for (double v : {o_.visual_timeout_s, o_.gnss_timeout_s, o_.max_inertial_s, o_.history_s, o_.imu_rate_hz,
                   o_.gnss_offset_tau_s})
    if (!(v > 0) || !std::isfinite(v)) throw InvalidInput("Navigator: timeouts, history and IMU rate must be > 0");
  for (double v : {o_.sigma_tilt_rad, o_.sigma_yaw_rad, o_.sigma_pos_m, o_.sigma_vel_m_s, o_.sigma_bg_rad_s,
                   o_.sigma_ba_m_s2})
    if (!(v > 0) || !std::isfinite(v)) throw InvalidInput("Navigator: the frame sigmas must be > 0");
  if (!o_.t_B_A.allFinite()) throw InvalidInput("Navigator: non-finite antenna lever arm");
  const double n = std::ceil(o_.history_s * o_.imu_rate_hz * 1.5) + 16;
  ring_.resize(static_cast<std::size_t>(std::min(n, 1e6)));
}

Navigator::Filter::Cov Navigator::frameCovariance(const NavStated& x) const {
  Filter::Cov P = Filter::Cov::Zero();
  // rotation: tilt and yaw in the world frame, mapped to the body-frame right perturbation
  const Mat3<double> R = x.T_W_B.so3().matrix();
  const Vec3<double> w(o_.sigma_tilt_rad * o_.sigma_tilt_rad, o_.sigma_tilt_rad * o_.sigma_tilt_rad,
                       o_.sigma_yaw_rad * o_.sigma_yaw_rad);
  P.block<3, 3>(Filter::kRot, Filter::kRot) = R.transpose() * w.asDiagonal() * R;
  P.block<3, 3>(Filter::kPos, Filter::kPos) = Mat3<double>::Identity() * (o_.sigma_pos_m * o_.sigma_pos_m);
  P.block<3, 3>(Filter::kVel, Filter::kVel) = Mat3<double>::Identity() * (o_.sigma_vel_m_s * o_.sigma_vel_m_s);
  P.block<3, 3>(Filter::kBg, Filter::kBg) = Mat3<double>::Identity() * (o_.sigma_bg_rad_s * o_.sigma_bg_rad_s);
  P.block<3, 3>(Filter::kBa, Filter::kBa) = Mat3<double>::Identity() * (o_.sigma_ba_m_s2 * o_.sigma_ba_m_s2);
  return P;
}

void Navigator::storeLatest() {
  Slot& s = slot(size_ - 1);
  s.valid = filter_.initialised();
  if (s.valid) {
    s.state = filter_.state();
    s.P = filter_.covariance();
  }
}

void Navigator::addImu(const imu::ImuSampled& s) {
  if (!s.allFinite() || (size_ > 0 && s.t_ns <= slot(size_ - 1).sample.t_ns) ||
      (filter_.initialised() && s.t_ns <= filter_.state().t_ns)) {
    ++stats_.imu_dropped;
    return;
  }
  if (filter_.initialised()) {
    // from the measurement at the filter's time (the previous sample, or the one interpolated
    // where a frame or fix was put after it) to this one
    const imu::ImuSampled& from = have_meas_ ? meas_ : s;
    filter_.propagate(from.gyro, from.accel, s.gyro, s.accel, s.t_ns - filter_.state().t_ns);
  }
  if (size_ == ring_.size()) {
    head_ = (head_ + 1) % ring_.size();
    --size_;
  }
  ++size_;
  slot(size_ - 1).sample = s;
  storeLatest();
  meas_ = s;
  have_meas_ = true;
  ++stats_.imu;
}

template <typename At>
bool Navigator::rewriteFrom(TimeNs t_ns, At&& at) {
  if (size_ == 0 || t_ns < slot(0).sample.t_ns) return false;
  // the last kept sample at or before t
  std::size_t k = size_ - 1;
  while (slot(k).sample.t_ns > t_ns) --k;  // slot(0) ≤ t, so this stops
  const Slot& sk = slot(k);
  if (sk.valid) filter_.reset(sk.state, sk.P);
  else filter_ = Filter(filterOptions(o_));
  // the measurement at t: interpolated between the samples around it, or held after the last
  imu::ImuSampled m = sk.sample;
  m.t_ns = t_ns;
  if (k + 1 < size_ && t_ns > sk.sample.t_ns) {
    const imu::ImuSampled& b = slot(k + 1).sample;
    const double a = static_cast<double>(t_ns - sk.sample.t_ns) / static_cast<double>(b.t_ns - sk.sample.t_ns);
    m.gyro = (1 - a) * sk.sample.gyro + a * b.gyro;
    m.accel = (1 - a) * sk.sample.accel + a * b.accel;
  }
  if (filter_.initialised() && t_ns > sk.sample.t_ns)
    filter_.propagate(sk.sample.gyro, sk.sample.accel, m.gyro, m.accel, t_ns - sk.sample.t_ns);
  at(filter_);
  // the samples after t, integrated again
  imu::ImuSampled from = m;
  for (std::size_t i = k + 1; i < size_; ++i) {
    Slot& si = slot(i);
    if (filter_.initialised() && si.sample.t_ns > filter_.state().t_ns)
      filter_.propagate(from.gyro, from.accel, si.sample.gyro, si.sample.accel, si.sample.t_ns - filter_.state().t_ns);
    si.valid = filter_.initialised();
    if (si.valid) {
      si.state = filter_.state();
      si.P = filter_.covariance();
    }
    from = si.sample;
  }
  meas_ = from;
  have_meas_ = true;
  return true;
}

void Navigator::addFrame(const slam::FramePose& f, const std::optional<slam::System::GeoReference>& geo) {
  if (f.tracking != slam::TrackingState::kOk || !f.state.allFinite()) {
    ++stats_.frames_ignored;
    return;
  }
  const bool geo_for_frame = geo && geo->map_id == f.map_id && geo->T_E_W.matrix().allFinite();
  if (f.map_id != map_id_) {
    // A new SLAM map: while this one is geo-referenced and GNSS keeps the filter going, the
    // output stays in this map's frame until the new map is geo-referenced too.
    const TimeNs now = size_ ? slot(size_ - 1).sample.t_ns : f.t_ns;
    const bool gnss_going = have_fix_ && now - last_fix_ns_ <= toNs(o_.gnss_timeout_s);
    if (map_id_ >= 0 && geo_ && gnss_going && !geo_for_frame) {
      ++stats_.frames_ignored;
      return;
    }
  }
  NavStated x = f.state;
  x.t_ns = f.t_ns;
  const Filter::Cov P = frameCovariance(x);
  bool ok = false;
  const bool placed = rewriteFrom(f.t_ns, [&](Filter& flt) { ok = flt.reset(x, P); });
  if (!placed || !ok) {
    ++stats_.frames_ignored;
    return;
  }
  if (f.map_id != map_id_) {
    if (map_id_ >= 0) ++stats_.maps_adopted;
    map_id_ = f.map_id;
    geo_.reset();
    enu_.reset();
    offset_W_.setZero();  // another world frame: learnt again
    have_offset_ = false;
  }
  if (geo_for_frame) {
    const bool moved = !geo_ || geo_->lat_deg != geo->lat_deg || geo_->lon_deg != geo->lon_deg || geo_->h_m != geo->h_m;
    geo_ = geo;
    if (moved) enu_.emplace(gnss::Geodetic{geo->lat_deg, geo->lon_deg, geo->h_m});
  }
  last_visual_ns_ = std::max(last_visual_ns_, f.t_ns);
  last_correction_ns_ = std::max(last_correction_ns_, f.t_ns);
  have_visual_ = true;
  ++stats_.frames_reset;
}

std::optional<NavStated> Navigator::stateAt(TimeNs t) const {
  if (size_ < 2 || t < slot(0).sample.t_ns || t > slot(size_ - 1).sample.t_ns) return std::nullopt;
  std::size_t k = size_ - 1;
  while (k > 0 && slot(k).sample.t_ns > t) --k;
  const Slot& a = slot(k);
  const Slot& b = slot(std::min(k + 1, size_ - 1));
  if (!a.valid || !b.valid) return std::nullopt;
  const TimeNs span = b.sample.t_ns - a.sample.t_ns;
  const double w = span > 0 ? static_cast<double>(t - a.sample.t_ns) / static_cast<double>(span) : 0.0;
  NavStated x = a.state;
  x.t_ns = t;
  x.T_W_B = SE3d(SO3d::interpolate(a.state.T_W_B.so3(), b.state.T_W_B.so3(), w),
                 (1 - w) * a.state.T_W_B.translation() + w * b.state.T_W_B.translation());
  x.v_W = (1 - w) * a.state.v_W + w * b.state.v_W;
  return x;
}

void Navigator::addGnss(const gnss::Fix& fix) {
  if (!geo_ || !enu_ || !filter_.initialised() || fix.quality == gnss::FixQuality::kNone) {
    ++stats_.fixes_ignored;
    return;
  }
  const SO3<double> R_W_E = geo_->T_E_W.so3().inverse();
  const Vec3<double> z_W = geo_->T_E_W.inverse() * enu_->toEnu(fix);
  const Mat3<double> cov_W = R_W_E.matrix() * fix.cov_enu_m2 * R_W_E.matrix().transpose();
  if (!z_W.allFinite() || !cov_W.allFinite()) {
    ++stats_.fixes_invalid;
    return;
  }
  if (mode() == NavMode::kVisual || fix.t_ns <= last_visual_ns_) {
    // Visual: the fix does not correct the pose (each frame resets it; the SLAM fuses the fixes
    // itself) but teaches the offset between the fixes and the map: a low-pass of z − h(x) with
    // time constant gnss_offset_tau_s, gated at 5σ of the fix against the current offset.
    const std::optional<NavStated> x = stateAt(fix.t_ns);
    if (!x) {
      ++stats_.fixes_ignored;
      return;
    }
    const Vec3<double> r = z_W - Filter::antennaPosition(*x, o_.t_B_A);
    const Vec3<double> e = r - offset_W_;
    const Eigen::LDLT<Mat3<double>> ldlt(cov_W);
    const double chi2 = ldlt.info() == Eigen::Success ? e.dot(ldlt.solve(e)) : NAN;
    if (have_offset_ && !(chi2 <= 25.0)) {
      ++stats_.fixes_ignored;
      return;
    }
    const double dt = have_offset_ ? std::max(0.0, static_cast<double>(fix.t_ns - offset_t_ns_) * 1e-9) : 0.0;
    const double a = have_offset_ ? 1.0 - std::exp(-dt / o_.gnss_offset_tau_s) : 1.0;
    offset_W_ += a * e;
    offset_t_ns_ = std::max(offset_t_ns_, fix.t_ns);
    have_offset_ = true;
    ++stats_.fixes_learned;
    return;
  }
  // Not visual: the fix, less the learnt offset, corrects the filter at its own time.
  const Vec3<double> z = z_W - offset_W_;
  Filter::UpdateResult res;
  if (!rewriteFrom(fix.t_ns, [&](Filter& flt) { res = flt.updatePosition(z, cov_W, o_.t_B_A); })) {
    ++stats_.fixes_ignored;
    return;
  }
  switch (res.status) {
    case Filter::UpdateStatus::kApplied:
      ++stats_.fixes_applied;
      last_fix_ns_ = std::max(last_fix_ns_, fix.t_ns);
      last_correction_ns_ = std::max(last_correction_ns_, fix.t_ns);
      have_fix_ = true;
      break;
    case Filter::UpdateStatus::kGated: ++stats_.fixes_gated; break;
    case Filter::UpdateStatus::kInvalid: ++stats_.fixes_invalid; break;
  }
}

NavMode Navigator::modeAt(TimeNs t) const {
  if (!filter_.initialised()) return NavMode::kNone;
  if (have_visual_ && t - last_visual_ns_ <= toNs(o_.visual_timeout_s)) return NavMode::kVisual;
  if (have_fix_ && t - last_fix_ns_ <= toNs(o_.gnss_timeout_s)) return NavMode::kGnssInertial;
  if (t - last_correction_ns_ <= toNs(o_.max_inertial_s)) return NavMode::kInertial;
  return NavMode::kNone;
}

NavMode Navigator::mode() const { return modeAt(filter_.initialised() ? filter_.state().t_ns : 0); }

std::optional<NavOutput> Navigator::current() const {
  const NavMode m = mode();
  if (m == NavMode::kNone) return std::nullopt;
  NavOutput out;
  out.t_ns = filter_.state().t_ns;
  out.state = filter_.state();
  out.map_id = map_id_;
  out.mode = m;
  out.geo = geo_;
  out.since_correction_s = static_cast<double>(out.t_ns - last_correction_ns_) * 1e-9;
  return out;
}

}  // namespace furrow::live
