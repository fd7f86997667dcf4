#include "gnss_fusion.hpp"

#include <algorithm>
#include <numbers>
#include <cmath>
#include "furrow/residuals/gnss_position.hpp"
#include "furrow/residuals/priors.hpp"
#include "furrow/solver/noise.hpp"

namespace furrow::slam::detail {

namespace {
double seconds(TimeNs dt) { return static_cast<double>(dt) * 1e-9; }
double sq(double x) { return x * x; }
}  // namespace

GnssFusion::GnssFusion(Context& ctx, const GnssOptions& options) : ctx_(ctx), opt_(options) {}

bool GnssFusion::addFix(const gnss::Fix& in, std::string& why) {
  gnss::Fix fix = in;
  std::lock_guard<std::mutex> lock(mutex_);
  ++stats_.received;
  auto reject = [&](std::string w) {
    ++stats_.rejected_input;
    why = std::move(w);
    return false;
  };
  if (!std::isfinite(fix.lat_deg) || !std::isfinite(fix.lon_deg) || !std::isfinite(fix.h_ellipsoid_m) ||
      std::abs(fix.lat_deg) > 90 || std::abs(fix.lon_deg) > 180)
    return reject("position not finite or out of range");
  if (fix.quality == gnss::FixQuality::kNone) return reject("receiver reports no fix");
  if (fix.satellites > 0 && fix.satellites < opt_.min_satellites) return reject("too few satellites");
  if (fix.hdop > opt_.max_hdop) return reject("HDOP above the gate");
  if (fix.cov_enu_m2.isZero(0.0)) return reject("zero covariance");
  try {
    fix.cov_enu_m2 = gnss::applyFloor(fix.cov_enu_m2, opt_.covariance);
  } catch (const Error& e) {
    return reject(std::string("covariance: ") + e.what());
  }
  pending_.push_back(fix);
  while (pending_.size() > 2000) {  // no keyframes for minutes: keep the newest
    pending_.pop_front();
    ++stats_.no_keyframe;
  }
  return true;
}

void GnssFusion::onKeyframe(Map& m, int kf) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (maps_.empty() || maps_.back().map_id != m.id) {
    MapState s;
    s.map_id = m.id;
    maps_.push_back(std::move(s));
  }
  const TimeNs t_k = m.kfs[kf].t_ns;
  const TimeNs thr = static_cast<TimeNs>(opt_.assoc_max_dt_s * 1e9);
  while (!pending_.empty() && pending_.front().t_ns <= t_k) {
    const gnss::Fix fix = pending_.front();
    pending_.pop_front();
    int best = kf;
    TimeNs dt = t_k - fix.t_ns;
    if (kf > 0 && std::abs(fix.t_ns - m.kfs[kf - 1].t_ns) < dt) {
      best = kf - 1;
      dt = std::abs(fix.t_ns - m.kfs[kf - 1].t_ns);
    }
    if (dt > thr) {
      ++stats_.no_keyframe;
      continue;
    }
    if (m.imu_stage == 0) {
      ++stats_.before_init;
      continue;
    }
    attach(m, best, fix);
  }
  MapState& s = maps_.back();
  if (s.anchored && !s.aligned) tryAlign(m);
  else if (s.aligned && opt_.realign_growth > 1.0 &&
           static_cast<double>(s.attached.size()) >= opt_.realign_growth * static_cast<double>(s.aligned_pairs))
    tryAlign(m);
}

void GnssFusion::attach(Map& m, int kf, const gnss::Fix& fix) {
  MapState& s = maps_.back();
  if (!s.anchored) {
    s.enu = gnss::LocalEnu::atFix(fix);
    s.T_W_B0 = m.kfs[kf].state.T_W_B;
    s.p_W_A0 = s.T_W_B0 * ctx_.rig.lever_arm_m;
    s.anchored = true;
    ++stats_.anchors;
    ctx_.log_line(JsonLine("gnss_anchor").add("map", m.id).add("kf", kf).add("t_ns", static_cast<std::int64_t>(fix.t_ns))
                      .add("lat_deg", fix.lat_deg).add("lon_deg", fix.lon_deg).add("h_m", fix.h_ellipsoid_m));
  }
  GnssObservation o;
  o.t_ns = fix.t_ns;
  o.z_A0_m = s.enu.toEnu(fix);
  o.cov_m2 = fix.cov_enu_m2;
  m.kfs[kf].gnss.push_back(o);
  s.attached.emplace_back(kf, static_cast<int>(m.kfs[kf].gnss.size()) - 1);
  ++stats_.attached;
}

void GnssFusion::tryAlign(const Map& m) {
  MapState& s = maps_.back();
  const int need = opt_.alignment.n_pairs > 0 ? opt_.alignment.n_pairs : 20;
  if (static_cast<int>(s.attached.size()) < need) return;
  std::vector<Vec3<double>> p_A0, p_W;
  std::vector<Mat3<double>> cov;
  for (const auto& [k, i] : s.attached) {
    const KeyFrame& K = m.kfs[k];
    const GnssObservation& o = K.gnss[i];
    p_A0.push_back(o.z_A0_m);
    cov.push_back(o.cov_m2);
    // The antenna at the fix time: the keyframe's antenna moved with its velocity.
    p_W.push_back(K.state.T_W_B * ctx_.rig.lever_arm_m + K.state.v_W * seconds(o.t_ns - K.t_ns));
  }
  gnss::AlignmentConfig cfg = opt_.alignment;
  // The paper aligns on the first 20; when they do not observe the rotation, wait and use all.
  cfg.n_pairs = s.aligned || static_cast<int>(s.attached.size()) > need ? 0 : need;
  // Outliers (multipath, a jump) would bend the fit and every residual after it, and inflate
  // the yaw σ estimated from the residuals until the alignment is refused for ever. So the
  // pair of largest innovation χ² is dropped and the fit repeated (without the yaw test) while
  // that χ² is beyond the gate, then the real (tested) fit runs on the rest. Refused when a
  // quarter of the pairs or more would go.
  const std::size_t n = cfg.n_pairs > 0 ? std::min<std::size_t>(p_A0.size(), static_cast<std::size_t>(cfg.n_pairs)) : p_A0.size();
  gnss::AlignmentConfig free_cfg = cfg;
  free_cfg.n_pairs = 0;
  free_cfg.max_yaw_std_deg = 180;
  free_cfg.min_cross_spread_m = 0;
  std::vector<std::size_t> kept(n);
  for (std::size_t j = 0; j < n; ++j) kept[j] = j;
  std::vector<Vec3<double>> in_A0, in_W;
  auto select = [&] {
    in_A0.clear();
    in_W.clear();
    for (std::size_t j : kept) in_A0.push_back(p_A0[j]), in_W.push_back(p_W[j]);
  };
  gnss::GnssAlignment a;
  for (;;) {
    select();
    a = gnss::alignGnssToWorld(in_A0, in_W, free_cfg);
    if (!a.ok) break;
    free_cfg.min_horizontal_spread_m = 0;  // checked on all pairs
    double worst = -1;
    std::size_t worst_at = 0;
    for (std::size_t q = 0; q < kept.size(); ++q) {
      const std::size_t j = kept[q];
      const Vec3<double> r = a.T_W_A0.so3().inverse() * (p_W[j] - a.T_W_A0 * p_A0[j]);
      const double c = r.dot(cov[j].ldlt().solve(r));
      if (c > worst) worst = c, worst_at = q;
    }
    if (worst <= opt_.gate_chi2) {
      cfg.n_pairs = 0;
      a = gnss::alignGnssToWorld(in_A0, in_W, cfg);
      if (a.ok && kept.size() < n)
        ctx_.log_line(JsonLine("gnss_align_outliers").add("map", m.id).add("dropped", n - kept.size()).add("pairs", n));
      break;
    }
    if (4 * (n - kept.size() + 1) >= n) {
      a.ok = false;
      a.reason = "a quarter or more of " + std::to_string(n) + " pairs outside the gate of the fit";
      break;
    }
    kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(worst_at));
  }
  if (!a.ok && s.aligned) {
    s.aligned_pairs = s.attached.size();  // retried after the next growth
    ctx_.log_line(JsonLine("gnss_realign_refused").add("map", m.id).add("pairs", n).add("why", a.reason));
    return;
  }
  if (!a.ok) {
    if (a.reason != s.last_refusal)
      ctx_.log_line(JsonLine("gnss_align_wait").add("map", m.id).add("pairs", s.attached.size()).add("why", a.reason));
    s.last_refusal = a.reason;
    return;
  }
  if (s.aligned) {
    const SO3<double> R_new = a.T_W_A0.so3().inverse();
    const Vec3<double> d = (R_new * s.R_A0_W.inverse()).log();
    ctx_.log_line(JsonLine("gnss_realigned").add("map", m.id).add("pairs", a.n_used).add("rms_m", a.rms_m)
                      .add("yaw_std_deg", a.yaw_std_deg).add("d_yaw_deg", d.z() * 180.0 / std::numbers::pi)
                      .add("d_origin_m", (a.T_W_A0.translation() - s.p_W_A0).norm()));
  }
  s.aligned_pairs = s.attached.size();
  s.R_A0_W = a.T_W_A0.so3().inverse();
  {
    // The anchor filter's correction is the map's drift after the fit, not the fit's own error:
    // that error (the pairs' centroid known to rms/√(3n) per axis, yaw to the fit's σ, tilt to
    // the IMU's 2 mrad) is rigid, harmless to the trajectory's shape, and stays in R_A0_W and
    // the origin (reduced by refits). Let into the map, it bends the trajectory where the
    // correction starts. So the filter starts at a fraction of it (filter_initial_sigma_scale).
    // Every pair so far is in the fit: absorption starts after their keyframes.
    Vec3<double> c = Vec3<double>::Zero();
    for (const auto& p : in_W) c += p;
    c /= static_cast<double>(std::max<std::size_t>(1, in_W.size()));
    const double sp = std::max(0.01, a.rms_m / std::sqrt(3.0 * static_cast<double>(std::max(1, a.n_used))));
    const double sy = std::max(1e-4, a.yaw_std_deg * std::numbers::pi / 180.0);
    gnss::RigidCorrectionFilter<double>::State d;
    d << 4e-6, 4e-6, sy * sy, sp * sp, sp * sp, sp * sp, 0, 0, 0, 0;
    d *= opt_.filter_initial_sigma_scale * opt_.filter_initial_sigma_scale;
    d[6] = opt_.drift_scale > 0 ? opt_.initial_scale_sigma * opt_.initial_scale_sigma : 0.0;
    // The receiver's bias from its stationary σ (the fit's origin took its mean so far), held
    // at 0 without a bias state.
    if (opt_.bias_state) d.tail<3>() << sq(opt_.bias_sigma_h_m), sq(opt_.bias_sigma_h_m), sq(opt_.bias_sigma_v_m);
    s.filter.setBiasCorrelationTime(opt_.bias_state ? opt_.bias_tau_s : 0.0);
    s.filter.reset(c, d.asDiagonal(), m.kfs.back().t_ns);
    s.ref_kf = -1;
    int newest = -1;
    for (const auto& pk : s.attached) newest = std::max(newest, pk.first);
    s.absorbed_below = newest + 1;
    s.scored_below = std::max(s.scored_below, s.absorbed_below);  // their residuals are the fit's
  }
  // The origin of A0 in W from the fit over all pairs, not the antenna pose at the first fix:
  // the paper's choice makes the first fix's own error (σ per axis) a bias of every residual.
  if (opt_.origin_from_alignment) s.p_W_A0 = a.T_W_A0.translation();
  if (s.aligned) return;  // a refit: logged above
  s.aligned = true;
  ctx_.geo_map_id = m.id;  // the estimator's bias walk for a geo-referenced map (slam_context.hpp)
  ctx_.log_line(JsonLine("gnss_aligned").add("map", m.id).add("pairs", a.n_used).add("rms_m", a.rms_m)
                    .add("yaw_std_deg", a.yaw_std_deg).add("horizontal_spread_m", a.horizontal_spread_m));
}

void GnssFusion::collect(const Map& map, const std::vector<int>& kfs) {
  std::lock_guard<std::mutex> lock(mutex_);
  items_.clear();
  rids_.clear();
  ba_map_ = -1;
  ba_gate_open_ = false;
  for (auto& s : maps_) s.ref_kf = -1;  // set again by anchorPrior for this BA
  if (maps_.empty() || maps_.back().map_id != map.id || !maps_.back().aligned) return;
  const MapState& s = maps_.back();
  ba_map_ = map.id;
  ba_t_ns_ = 0;
  for (int k : kfs) ba_t_ns_ = std::max(ba_t_ns_, map.kfs[k].t_ns);
  // The gate has reopened for this BA (and the fixes the filter absorbs during it).
  ba_gate_open_ = s.gated_since_ns >= 0 && ba_t_ns_ - s.gated_since_ns >= static_cast<TimeNs>(opt_.regate_after_s * 1e9);
  for (int k : kfs) {
    const KeyFrame& K = map.kfs[k];
    for (int i = 0; i < static_cast<int>(K.gnss.size()); ++i) {
      const GnssObservation& o = K.gnss[i];
      Vec3<double> z = o.z_A0_m;
      if (opt_.propagate) z -= s.R_A0_W * (K.state.v_W * seconds(o.t_ns - K.t_ns));
      items_.push_back({k, i, z, o.cov_m2});
    }
  }
}

void GnssFusion::add(solver::Problem<double>& P, const BaWindow& win) {
  ba_first_free_ = -1;
  for (std::size_t i = 0; i < win.kfs.size(); ++i)
    if (!win.fixed[i] && (ba_first_free_ < 0 || win.kfs[i] < ba_first_free_)) ba_first_free_ = win.kfs[i];
  if (ba_map_ < 0 || items_.empty()) return;
  std::lock_guard<std::mutex> lock(mutex_);
  MapState& s = maps_.back();
  std::unordered_map<int, int> slot;
  for (std::size_t i = 0; i < win.kfs.size(); ++i) slot[win.kfs[i]] = static_cast<int>(i);
  // The receiver's bias as the filter knows it (0 without a bias state): taken as known here,
  // the anchors' prior being the filter's given it (inBody); the window's fixes refine it once
  // they leave the window and are absorbed.
  const Vec3<double> bias = s.filter.bias();
  const double k = s.cov_scale.scale();  // 1 unless adapt_covariance
  const int newest = win.kfs.empty() ? -1 : *std::max_element(win.kfs.begin(), win.kfs.end());
  bool newest_gated = false, newest_seen = false;
  for (const Item& it : items_) {
    const auto sl = slot.find(it.kf);
    if (sl == slot.end() || win.fixed[sl->second]) continue;
    const SE3d& T = (*win.poses)[sl->second];
    const Vec3<double> z = it.z - bias;
    const Vec3<double> r = z - s.R_A0_W * (T * ctx_.rig.lever_arm_m - s.p_W_A0);
    const Mat3<double> cov = k * it.cov;
    const double chi2 = r.dot(cov.ldlt().solve(r));

    const bool is_newest = it.kf == newest;
    newest_seen |= is_newest;
    if (opt_.adapt_covariance && it.kf >= s.scored_below) {
      // The fix's innovation before any BA has fitted the map to it, against the map moved by
      // the correction the filter still asks (its mean, as in the filter's own update):
      // ν = r + J x, S = k Σ_z + J P Jᵀ (J: d r / d x at the fix; r has the bias taken off).
      // P is the filter's at its reference time, without the drift since (at most a window):
      // S a little small, the scale a little high, the safe side. A fix beyond the gate on
      // this S is an outlier, not a sample; no robust weight is applied.
      const Mat<double, 3, 10> J = gnss::RigidCorrectionFilter<double>::jacobian(T * ctx_.rig.lever_arm_m, s.filter.reference(), s.R_A0_W);
      const Vec3<double> nu = r + J.leftCols<7>() * s.filter.mean().head<7>();
      const Mat3<double> S = cov + J * s.filter.covariance() * J.transpose();
      const double nis = nu.dot(S.ldlt().solve(nu));
      if (nis <= opt_.gate_chi2) s.cov_scale.add(nis, 3);
    }
    if (chi2 > opt_.gate_chi2 && !ba_gate_open_) {
      ++stats_.gated;
      newest_gated |= is_newest;
      continue;
    }
    const Mat3<double> L = solver::Gaussian<double, 3>::fromCovariance(cov).sqrtInformation();
    const auto loss = solver::Loss<double>::huber(opt_.huber_sigma);
    rids_.push_back(P.addResidual(residuals::GnssPosition<double>::withAntennaOrigin(z, ctx_.rig.lever_arm_m, s.p_W_A0, s.R_A0_W),
                                  {win.pose_blocks[sl->second]}, L, loss));
    ++stats_.used;
  }
  int newest_free = -1;  // the fixes of free keyframes up to it have been scored
  for (std::size_t i = 0; i < win.kfs.size(); ++i)
    if (!win.fixed[i]) newest_free = std::max(newest_free, win.kfs[i]);
  s.scored_below = std::max(s.scored_below, newest_free + 1);
  if (newest_seen) {
    if (newest_gated) {
      if (s.gated_since_ns < 0) s.gated_since_ns = ba_t_ns_;
    } else {
      if (s.gated_since_ns >= 0 && ba_t_ns_ - s.gated_since_ns >= static_cast<TimeNs>(opt_.regate_after_s * 1e9))
        ctx_.log_line(JsonLine("gnss_regated").add("map", s.map_id).add("after_s", seconds(ba_t_ns_ - s.gated_since_ns)));
      s.gated_since_ns = -1;
    }
  }
}

void GnssFusion::finish(Map& map, solver::Problem<double>&) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (ba_map_ != map.id || maps_.empty()) return;
  MapState& s = maps_.back();
  if (s.ref_kf >= 0 && s.ref_kf < static_cast<int>(map.kfs.size())) {
    // The BA moved the anchors: that much of the correction the past's fixes asked for is done.
    s.filter.applied(gnss::RigidCorrectionFilter<double>::between(s.T_W_Bref_start, map.kfs[s.ref_kf].state.T_W_B));
    s.ref_kf = -1;
  } else if (s.aligned && ba_first_free_ >= 0 && ba_first_free_ < s.absorbed_below) {
    // A BA over keyframes whose fixes are in the filter (an initialisation BA from keyframe 0)
    // used them again and moved the map to them: what the filter still asked is stale.
    s.filter.clearMean();
  }
  if (opt_.anchor_prior == GnssAnchorPrior::kFilter && s.aligned && ba_first_free_ > s.absorbed_below) absorb(map, ba_first_free_);
}

void GnssFusion::absorb(const Map& m, int below) {
  // The fixes of keyframes that left the window, linearised at the estimate they leave with,
  // each folded into the filter once; w is the Huber weight at the residual (a fix beyond the
  // gate adds nothing, unless the gate has reopened, as in this BA's add()).
  MapState& s = maps_.back();
  below = std::min(below, static_cast<int>(m.kfs.size()));
  std::vector<gnss::CorrectionTerm<double>> terms;
  const Vec3<double> bias = s.filter.bias();
  const double scale = s.cov_scale.scale();
  for (int k = std::max(0, s.absorbed_below); k < below; ++k) {
    const KeyFrame& K = m.kfs[k];
    for (const GnssObservation& o : K.gnss) {
      Vec3<double> z = o.z_A0_m;
      if (opt_.propagate) z -= s.R_A0_W * (K.state.v_W * seconds(o.t_ns - K.t_ns));
      gnss::CorrectionTerm<double> t;
      t.p_W = K.state.T_W_B * ctx_.rig.lever_arm_m;
      t.r_A = z - s.R_A0_W * (t.p_W - s.p_W_A0);  // the filter takes its bias off
      t.info_A = (scale * o.cov_m2).ldlt().solve(Mat3<double>::Identity());
      const Vec3<double> rb = t.r_A - bias;
      const double chi2 = rb.dot(t.info_A * rb);
      if (!std::isfinite(chi2) || (chi2 > opt_.gate_chi2 && !ba_gate_open_)) continue;
      t.weight = chi2 > opt_.huber_sigma * opt_.huber_sigma ? opt_.huber_sigma / std::sqrt(chi2) : 1.0;
      terms.push_back(t);
    }
  }
  s.absorbed_below = std::max(s.absorbed_below, below);
  const int folded = s.filter.absorb(terms, s.R_A0_W);
  if (folded > 0 && ++s.absorbs % 10 == 1) {
    const auto& x = s.filter.mean();
    const auto& P = s.filter.covariance();
    ctx_.log_line(JsonLine("gnss_filter").add("map", s.map_id).add("kf", below - 1).add("fixes", folded)
                      .add("omega_rad", {x[0], x[1], x[2]}).add("rho_m", {x[3], x[4], x[5]}).add("scale", x[6]).add("bias_m", {x[7], x[8], x[9]})
                      .add("sigma_yaw_rad", std::sqrt(P(2, 2))).add("sigma_h_m", std::sqrt(0.5 * (P(3, 3) + P(4, 4))))
                      .add("cov_scale", s.cov_scale.scale()));
  }
}

std::optional<BaFactorSource::AnchorPrior> GnssFusion::anchorPrior(const Map& map, int ref_kf) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (opt_.anchor_prior != GnssAnchorPrior::kFilter || maps_.empty() || maps_.back().map_id != map.id || !maps_.back().aligned) return std::nullopt;
  if (ref_kf < 0 || ref_kf >= static_cast<int>(map.kfs.size())) return std::nullopt;
  MapState& s = maps_.back();
  const KeyFrame& K = map.kfs[ref_kf];
  const SE3d& T = K.state.T_W_B;
  // Move the correction's reference to the anchor, adding the drift the map accumulated while
  // the anchors advanced to it. Nothing is stored unless finite: a bad anchor pose must not
  // poison the filter for good.
  if (!T.translation().allFinite() || !T.so3().quaternion().coeffs().allFinite()) return std::nullopt;
  // The anchors are fixed slots, so their fixes are not in this BA's GNSS factors: they go
  // into the filter first (each fix is in exactly one of the window or the prior).
  if (ref_kf + 1 > s.absorbed_below) absorb(map, ref_kf + 1);
  // The bias's white-noise density from its stationary σ: q_b = σ √(2/τ).
  const double qb = opt_.bias_state ? std::sqrt(2.0 / opt_.bias_tau_s) : 0.0;
  gnss::RigidCorrectionFilter<double>::State q;
  q << opt_.drift_tilt_rad, opt_.drift_tilt_rad, opt_.drift_yaw_rad, opt_.drift_h_m, opt_.drift_h_m, opt_.drift_v_m, opt_.drift_scale,
      qb * opt_.bias_sigma_h_m, qb * opt_.bias_sigma_h_m, qb * opt_.bias_sigma_v_m;
  if (!s.filter.moveReference(T.translation(), K.t_ns, q)) return std::nullopt;
  s.ref_kf = ref_kf;
  s.T_W_Bref_start = T;
  AnchorPrior out;
  s.filter.inBody(T.so3(), out.mean, out.cov);
  return out;
}

bool GnssFusion::observesDrift(const Map& map) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return opt_.anchor_prior != GnssAnchorPrior::kHeld && ba_map_ == map.id && !items_.empty();
}

std::optional<GnssFusion::GeoFrame> GnssFusion::geoFrame(int map_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& s : maps_)
    if (s.map_id == map_id && s.aligned) return GeoFrame{s.map_id, s.enu.anchor(), s.R_A0_W, s.p_W_A0, s.filter.bias()};
  return std::nullopt;
}

GnssFusion::Stats GnssFusion::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

}  // namespace furrow::slam::detail
