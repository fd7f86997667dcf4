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
  max_step_ns_ = std::max<TimeNs>(50'000'000, toNs(5.0 / o_.imu_rate_hz));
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
    const TimeNs dt = s.t_ns - filter_.state().t_ns;
    if (dt > max_step_ns_) {
      // a gap in the samples (the IMU re-initialised, a FIFO reset): not one integration step
      // over it; no pose until the next frame
      filter_ = Filter(filterOptions(o_));
      gap_.valid = false;
      ++stats_.imu_gaps;
    } else {
      // from the measurement at the filter's time (the previous sample, or the one interpolated
      // where a frame or fix was put after it) to this one
      const imu::ImuSampled& from = have_meas_ ? meas_ : s;
      filter_.propagate(from.gyro, from.accel, s.gyro, s.accel, dt);
    }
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

imu::ImuSampled Navigator::measurementAt(std::size_t k, TimeNs t_ns) const {
  const Slot& sk = slot(k);
  imu::ImuSampled m = sk.sample;
  m.t_ns = t_ns;
  if (k + 1 < size_ && t_ns > sk.sample.t_ns) {
    const imu::ImuSampled& b = slot(k + 1).sample;
    const double a = static_cast<double>(t_ns - sk.sample.t_ns) / static_cast<double>(b.t_ns - sk.sample.t_ns);
    m.gyro = (1 - a) * sk.sample.gyro + a * b.gyro;
    m.accel = (1 - a) * sk.sample.accel + a * b.accel;
  }
  return m;
}

bool Navigator::applyEvent(const Event& e) {
  if (e.is_frame) return filter_.reset(e.x, e.P);
  return filter_.updatePosition(e.z, e.cov, o_.t_B_A).status == Filter::UpdateStatus::kApplied;
}

std::optional<Navigator::Filter::UpdateResult> Navigator::place(Event e) {
  Filter::UpdateResult res;  // a frame reports kApplied when the filter was reset to it
  if (size_ == 0 || e.t_ns < slot(0).sample.t_ns) return std::nullopt;
  // the last kept sample at or before t: the event goes into the interval after it
  std::size_t k = size_ - 1;
  while (slot(k).sample.t_ns > e.t_ns) --k;  // slot(0) ≤ t, so this stops
  const Slot& sk = slot(k);
  const TimeNs t_next = k + 1 < size_ ? slot(k + 1).sample.t_ns : std::numeric_limits<TimeNs>::max();
  // An event placed earlier in the same interval is not in any slot: start from it when it is
  // before this one, or apply it again after this one.
  const bool same_gap = gap_.valid && gap_.t_ns >= sk.sample.t_ns && gap_.t_ns < t_next;
  const bool from_gap = same_gap && gap_.t_ns <= e.t_ns;
  if (same_gap && !from_gap && gap_.is_frame && !e.is_frame) return std::nullopt;  // superseded by the later frame
  Filter f = filter_;
  if (from_gap) {
    if (!f.reset(gap_.x_after, gap_.P_after)) return std::nullopt;
  } else if (sk.valid) {
    if (!f.reset(sk.state, sk.P)) return std::nullopt;
  } else if (!e.is_frame) {
    return std::nullopt;  // nothing known before the fix to correct
  }
  const imu::ImuSampled m = measurementAt(k, e.t_ns);
  const imu::ImuSampled& from0 = from_gap ? gap_.meas : sk.sample;
  if (!e.is_frame && e.t_ns > f.state().t_ns &&
      !f.propagate(from0.gyro, from0.accel, m.gyro, m.accel, e.t_ns - f.state().t_ns))
    return std::nullopt;
  // the event itself
  std::swap(f, filter_);
  if (e.is_frame) {
    if (!filter_.reset(e.x, e.P)) {
      std::swap(f, filter_);
      return res;
    }
    res.status = Filter::UpdateStatus::kApplied;
  } else {
    res = filter_.updatePosition(e.z, e.cov, o_.t_B_A);
    if (res.status != Filter::UpdateStatus::kApplied) {
      std::swap(f, filter_);  // nothing changed
      return res;
    }
  }
  imu::ImuSampled from = m;
  Event latest = e;
  latest.x_after = filter_.state();
  latest.P_after = filter_.covariance();
  latest.meas = m;
  if (same_gap && !from_gap) {
    // the later event of this interval, again, after this one
    const imu::ImuSampled mg = measurementAt(k, gap_.t_ns);
    if (gap_.t_ns > filter_.state().t_ns) filter_.propagate(from.gyro, from.accel, mg.gyro, mg.accel, gap_.t_ns - filter_.state().t_ns);
    applyEvent(gap_);
    latest = gap_;
    latest.x_after = filter_.state();
    latest.P_after = filter_.covariance();
    latest.meas = mg;
    from = mg;
  }
  gap_ = latest;
  gap_.valid = true;
  // the samples after it, integrated again
  for (std::size_t i = k + 1; i < size_; ++i) {
    Slot& si = slot(i);
    if (si.sample.t_ns > filter_.state().t_ns)
      filter_.propagate(from.gyro, from.accel, si.sample.gyro, si.sample.accel, si.sample.t_ns - filter_.state().t_ns);
    si.valid = true;
    si.state = filter_.state();
    si.P = filter_.covariance();
    from = si.sample;
  }
  meas_ = from;
  have_meas_ = true;
  return res;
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
    const bool gnss_going = have_fix_seen_ && now - last_fix_seen_ns_ <= toNs(o_.gnss_timeout_s);
    if (map_id_ >= 0 && geo_ && gnss_going && !geo_for_frame) {
      ++stats_.frames_ignored;
      return;
    }
  }
  Event e;
  e.t_ns = f.t_ns;
  e.is_frame = true;
  e.x = f.state;
  e.x.t_ns = f.t_ns;
  e.P = frameCovariance(e.x);
  const auto placed = place(e);
  if (!placed || placed->status != Filter::UpdateStatus::kApplied) {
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
  last_fix_seen_ns_ = std::max(last_fix_seen_ns_, fix.t_ns);
  have_fix_seen_ = true;
  if (mode() == NavMode::kVisual || fix.t_ns <= last_visual_ns_) {
    learnOffset(fix, z_W, cov_W);
    return;
  }
  // Not visual: the fix, less the learnt offset, corrects the filter at its own time; not a
  // filter that has run on the IMU alone for longer than max_inertial_s (its pose is not worth
  // correcting: a frame restarts it).
  if (fix.t_ns - last_correction_ns_ > toNs(o_.max_inertial_s)) {
    ++stats_.fixes_ignored;
    return;
  }
  Event e;
  e.t_ns = fix.t_ns;
  e.is_frame = false;
  e.z = z_W - offset_W_;
  e.cov = cov_W;
  const auto res = place(e);
  if (!res) {
    ++stats_.fixes_ignored;
    return;
  }
  switch (res->status) {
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

void Navigator::learnOffset(const gnss::Fix& fix, const Vec3<double>& z_W, const Mat3<double>& cov_W) {
  // Visual: the fix does not correct the pose (each frame resets it; the SLAM fuses the fixes
  // itself) but teaches the offset between the fixes and the map: a low-pass of z − h(x) with
  // time constant gnss_offset_tau_s. A fix is gated at χ² 25 against the offset with the fix's
  // covariance plus the offset's own (the low-pass's steady-state noise and 0.1 m of drift); the
  // offset starts again from the next fix after a change of fix quality or 2 s of refusals (an
  // RTK fix after float, a map that moved faster than the low-pass).
  const std::optional<NavStated> x = stateAt(fix.t_ns);
  if (!x) {
    ++stats_.fixes_ignored;
    return;
  }
  const Vec3<double> e = z_W - Filter::antennaPosition(*x, o_.t_B_A) - offset_W_;
  const double dt = have_offset_ ? std::max(0.0, static_cast<double>(fix.t_ns - offset_t_ns_) * 1e-9) : 0.0;
  const double a = 1.0 - std::exp(-dt / o_.gnss_offset_tau_s);
  const bool reseed = !have_offset_ || fix.quality != offset_quality_ ||
                      (refused_since_ns_ >= 0 && fix.t_ns - refused_since_ns_ > 2'000'000'000);
  if (!reseed) {
    const Mat3<double> S = cov_W * (1.0 + a / (2.0 - a)) + Mat3<double>::Identity() * 0.01;
    const Eigen::LDLT<Mat3<double>> ldlt(S);
    const double chi2 = ldlt.info() == Eigen::Success ? e.dot(ldlt.solve(e)) : NAN;
    if (!(chi2 <= 25.0)) {
      if (refused_since_ns_ < 0) refused_since_ns_ = fix.t_ns;
      ++stats_.fixes_ignored;
      return;
    }
  }
  offset_W_ += (reseed ? 1.0 : a) * e;
  offset_t_ns_ = std::max(offset_t_ns_, fix.t_ns);
  offset_quality_ = fix.quality;
  refused_since_ns_ = -1;
  have_offset_ = true;
  ++stats_.fixes_learned;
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
  out.omega_B = have_meas_ ? Vec3<double>(meas_.gyro - out.state.b_g) : Vec3<double>::Zero();
  return out;
}

}  // namespace furrow::live
