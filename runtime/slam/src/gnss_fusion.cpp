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
    Vec6<double> d;
    d << 4e-6, 4e-6, sy * sy, sp * sp, sp * sp, sp * sp;
    d *= opt_.filter_initial_sigma_scale * opt_.filter_initial_sigma_scale;
    s.P_W = d.asDiagonal();
    s.p_ref_W = c;
    s.t_ref_ns = m.kfs.back().t_ns;
    int newest = -1;
    for (const auto& pk : s.attached) newest = std::max(newest, pk.first);
    s.absorbed_below = newest + 1;
  }
  // The origin of A0 in W from the fit over all pairs, not the antenna pose at the first fix:
  // the paper's choice makes the first fix's own error (σ per axis) a bias of every residual.
  if (opt_.origin_from_alignment) s.p_W_A0 = a.T_W_A0.translation();
  if (s.aligned) return;  // a refit: logged above
  s.aligned = true;
  s.bias_t_ns = m.kfs.back().t_ns;
  ctx_.log_line(JsonLine("gnss_aligned").add("map", m.id).add("pairs", a.n_used).add("rms_m", a.rms_m)
                    .add("yaw_std_deg", a.yaw_std_deg).add("horizontal_spread_m", a.horizontal_spread_m));
}

void GnssFusion::collect(const Map& map, const std::vector<int>& kfs) {
  std::lock_guard<std::mutex> lock(mutex_);
  items_.clear();
  rids_.clear();
  ba_map_ = -1;
  bias_block_ = -1;
  ba_gate_open_ = false;
  if (maps_.empty() || maps_.back().map_id != map.id || !maps_.back().aligned) return;
  const MapState& s = maps_.back();
  ba_map_ = map.id;
  ba_bias_ = s.bias;
  ba_t_ns_ = s.bias_t_ns;
  for (int k : kfs) ba_t_ns_ = std::max(ba_t_ns_, map.kfs[k].t_ns);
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
  if (opt_.bias_state) {
    bias_block_ = P.addVector3(&ba_bias_);
    const double dt = std::max(0.05, seconds(ba_t_ns_ - s.bias_t_ns));
    const Vec3<double> sig(std::max(1e-3, opt_.bias_walk_h_mps * std::sqrt(dt)), std::max(1e-3, opt_.bias_walk_h_mps * std::sqrt(dt)),
                           std::max(1e-3, opt_.bias_walk_v_mps * std::sqrt(dt)));
    P.addResidual(residuals::Vec3Prior<double>(s.bias), {bias_block_}, Mat3<double>(sig.cwiseInverse().asDiagonal()));
  }
  ba_gate_open_ = s.gated_since_ns >= 0 && ba_t_ns_ - s.gated_since_ns >= static_cast<TimeNs>(opt_.regate_after_s * 1e9);
  const int newest = win.kfs.empty() ? -1 : *std::max_element(win.kfs.begin(), win.kfs.end());
  bool newest_gated = false, newest_seen = false;
  for (const Item& it : items_) {
    const auto sl = slot.find(it.kf);
    if (sl == slot.end() || win.fixed[sl->second]) continue;
    const SE3d& T = (*win.poses)[sl->second];
    const Vec3<double> r = it.z - s.bias - s.R_A0_W * (T * ctx_.rig.lever_arm_m - s.p_W_A0);
    const double chi2 = r.dot(it.cov.ldlt().solve(r));

    const bool is_newest = it.kf == newest;
    newest_seen |= is_newest;
    if (chi2 > opt_.gate_chi2 && !ba_gate_open_) {
      ++stats_.gated;
      newest_gated |= is_newest;
      continue;
    }
    const Mat3<double> L = solver::Gaussian<double, 3>::fromCovariance(it.cov).sqrtInformation();
    const auto loss = solver::Loss<double>::huber(opt_.huber_sigma);
    if (opt_.bias_state) {
      rids_.push_back(P.addResidual(residuals::GnssPositionBias<double>::withAntennaOrigin(it.z, ctx_.rig.lever_arm_m, s.p_W_A0, s.R_A0_W),
                                    {win.pose_blocks[sl->second], bias_block_}, L, loss));
    } else {
      rids_.push_back(P.addResidual(residuals::GnssPosition<double>::withAntennaOrigin(it.z, ctx_.rig.lever_arm_m, s.p_W_A0, s.R_A0_W),
                                    {win.pose_blocks[sl->second]}, L, loss));
    }
    ++stats_.used;
  }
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
  if (opt_.anchor_prior == GnssAnchorPrior::kFilter && s.aligned && ba_first_free_ > s.absorbed_below) absorb(map, ba_first_free_);
  if (opt_.bias_state && bias_block_ >= 0 && ba_bias_.allFinite()) {
    s.bias = ba_bias_;
    s.bias_t_ns = ba_t_ns_;
  }
}

void GnssFusion::absorb(const Map& m, int below) {
  // The fixes of keyframes that left the window, linearised at the estimate they leave with:
  // information on the rigid correction [ω; ρ] about p_ref (d p = ω × (p - p_ref) + ρ), so
  //   J = d r / d[ω; ρ] = -R_A0W [-[p - p_ref]×, I],   P⁻¹ += Σ w Jᵀ Σ_z⁻¹ J,
  // w the Huber weight at the residual (a fix beyond the gate adds nothing, unless the gate
  // has reopened). Each fix is
  // absorbed once, when its keyframe leaves the window, so the covariance counts it once.
  // Known limitation: the filter keeps no mean of its own. The BA re-centres the prior at the
  // anchors' estimate, which the window's fixes already pulled in the BAs before (each fix
  // pulls in about `window` BAs): P bounds how far the anchors move per BA, not in total.
  MapState& s = maps_.back();
  Mat6<double> H = Mat6<double>::Zero();
  int n = 0;
  below = std::min(below, static_cast<int>(m.kfs.size()));
  // As in this BA's add(): once the gate has reopened (the estimate is the suspect), gated fixes count.
  const bool gate_open = ba_gate_open_;
  for (int k = std::max(0, s.absorbed_below); k < below; ++k) {
    const KeyFrame& K = m.kfs[k];
    for (const GnssObservation& o : K.gnss) {
      Vec3<double> z = o.z_A0_m;
      if (opt_.propagate) z -= s.R_A0_W * (K.state.v_W * seconds(o.t_ns - K.t_ns));
      const Vec3<double> p = K.state.T_W_B * ctx_.rig.lever_arm_m;
      const Vec3<double> r = z - s.bias - s.R_A0_W * (p - s.p_W_A0);
      const auto ldlt = o.cov_m2.ldlt();
      const double chi2 = r.dot(ldlt.solve(r));
      if (!std::isfinite(chi2) || (chi2 > opt_.gate_chi2 && !gate_open)) continue;
      const double w = chi2 > opt_.huber_sigma * opt_.huber_sigma ? opt_.huber_sigma / std::sqrt(chi2) : 1.0;
      Mat<double, 3, 6> J;
      J.leftCols<3>() = s.R_A0_W.matrix() * SO3<double>::hat(p - s.p_ref_W);
      J.rightCols<3>() = -s.R_A0_W.matrix();
      H += w * J.transpose() * ldlt.solve(J);
      ++n;
    }
  }
  s.absorbed_below = std::max(s.absorbed_below, below);
  if (n == 0) return;
  const Mat6<double> info = s.P_W.inverse() + H;
  const Mat6<double> P = info.inverse();
  if (P.allFinite()) s.P_W = 0.5 * (P + P.transpose());
}

std::optional<Mat6<double>> GnssFusion::anchorCovariance(const Map& map, int ref_kf) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (opt_.anchor_prior != GnssAnchorPrior::kFilter || maps_.empty() || maps_.back().map_id != map.id || !maps_.back().aligned) return std::nullopt;
  if (ref_kf < 0 || ref_kf >= static_cast<int>(map.kfs.size())) return std::nullopt;
  MapState& s = maps_.back();
  const KeyFrame& K = map.kfs[ref_kf];
  const SE3d& T = K.state.T_W_B;
  // Move the correction's reference to the anchor (ρ' = ρ + ω × (p_new - p_ref)), then add
  // the drift the map accumulated while the anchors advanced to it (random walks).
  // Nothing is stored unless finite: a bad anchor pose must not poison the filter for good.
  if (!T.translation().allFinite() || !T.so3().quaternion().coeffs().allFinite()) return std::nullopt;
  Mat6<double> A = Mat6<double>::Identity();
  A.bottomLeftCorner<3, 3>() = -SO3<double>::hat(T.translation() - s.p_ref_W);
  Mat6<double> P = A * s.P_W * A.transpose();
  if (K.t_ns > s.t_ref_ns) {
    Vec6<double> q;
    q << opt_.drift_tilt_rad, opt_.drift_tilt_rad, opt_.drift_yaw_rad, opt_.drift_h_m, opt_.drift_h_m, opt_.drift_v_m;
    P += Mat6<double>((q.cwiseProduct(q) * seconds(K.t_ns - s.t_ref_ns)).asDiagonal());
  }
  P = 0.5 * (P + P.transpose());
  if (!P.allFinite()) return std::nullopt;
  s.P_W = P;
  s.p_ref_W = T.translation();
  s.t_ref_ns = std::max(s.t_ref_ns, K.t_ns);
  // In the anchor's right perturbation (R Exp(δφ), t + R δt): δφ = Rᵀ ω, δt = Rᵀ ρ.
  Mat6<double> B = Mat6<double>::Zero();
  B.topLeftCorner<3, 3>() = T.so3().inverse().matrix();
  B.bottomRightCorner<3, 3>() = B.topLeftCorner<3, 3>();
  const Mat6<double> S = B * P * B.transpose();
  return Mat6<double>(0.5 * (S + S.transpose()));
}

bool GnssFusion::observesDrift(const Map& map) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return opt_.anchor_prior != GnssAnchorPrior::kHeld && ba_map_ == map.id && !items_.empty();
}

std::optional<GnssFusion::GeoFrame> GnssFusion::geoFrame(int map_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& s : maps_)
    if (s.map_id == map_id && s.aligned) return GeoFrame{s.map_id, s.enu.anchor(), s.R_A0_W, s.p_W_A0, s.bias};
  return std::nullopt;
}

GnssFusion::Stats GnssFusion::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

}  // namespace furrow::slam::detail
