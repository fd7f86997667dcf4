#include "local_mapping.hpp"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <unordered_map>
#include "furrow/residuals/bias_random_walk.hpp"
#include "furrow/residuals/inertial.hpp"
#include "furrow/residuals/priors.hpp"
#include "furrow/residuals/reprojection.hpp"
#include "furrow/solver/levenberg_marquardt.hpp"
#include "furrow/solver/noise.hpp"

namespace furrow::slam::detail {

namespace {
double seconds(TimeNs dt) { return static_cast<double>(dt) * 1e-9; }
// Prior σ of the map's first keyframe: its position and yaw fix the gauge; roll and pitch are
// left to the IMU (gravity). The biases' priors are those of the IMU initialisation (Tuning).
constexpr double kGaugeSigma = 1e-4;        // [m], [rad]
constexpr double kTiltSigma = 0.2;          // [rad]
// Before the IMU initialisation, the local BAs that hold the first keyframe keep its biases
// near zero (the initialisation's BAs then estimate one bias under Tuning's priors).
constexpr double kPreInitGyroBiasSigma = 0.02;  // [rad/s]
constexpr double kPreInitAccelBiasSigma = 0.3;  // [m/s²]
// The reference anchor's velocity when the anchors move as one correction (free, held loosely).
constexpr double kAnchorVelocitySigmaMps = 0.05;  // [m/s]
// The LM's starting damping in a local BA (the solver's default, Ceres's, is 1e-4). A window starts
// at the last BA's optimum plus one keyframe, where the problem is nearly quadratic (on
// rosario_like_01, tight at λ0 1e-4: 2710 steps, 1 rejected, gain ratios 0.87-1.06, median 1.000,
// 99 % above 0.97), so damping only slows it: λ·diag(H) held back the directions of small curvature
// beside their diagonal (in tight mode the rigid motion of the window, its points and the reference
// anchor, which only the fixes and the anchor prior resist) until λ, divided by 3 per step, was
// down to 1e-7..1e-8. From the run log (rosario_like_01, deterministic, all 359 local BAs): tight
// 7.55 iterations, 71 at the cap of 10, vi 5.08; from 1e-8 3.26 and 3.23, none at the cap, the same
// ATEs and final costs. The IMU initialisation's BAs start far from their optimum and keep the
// default.
constexpr double kLocalBaInitialLambda = 1e-8;

/// Square-root information diag(I/σ_rad, I/σ_m) of a pose tangent [ω; ρ] (the core's noise model).
Mat6<double> poseSqrtInfo(double sigma_rad, double sigma_m) {
  Vec6<double> sigmas;
  sigmas << sigma_rad, sigma_rad, sigma_rad, sigma_m, sigma_m, sigma_m;
  return solver::Gaussian<double, 6>::fromSigmas(sigmas).sqrtInformation();
}
}  // namespace

LocalMapper::LocalMapper(Context& ctx) : ctx_(ctx) {}

LocalMapper::~LocalMapper() { stop(); }

void LocalMapper::start() {
  if (thread_.joinable()) return;
  stop_ = false;
  thread_ = std::thread([this] { run(); });
}

void LocalMapper::stop() {
  {
    std::lock_guard<std::mutex> lock(qmutex_);
    stop_ = true;
  }
  interrupt_ = true;
  qcv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void LocalMapper::enqueue(int map_id, int kf) {
  {
    std::lock_guard<std::mutex> lock(qmutex_);
    queue_.emplace_back(map_id, kf);
  }
  if (!ctx_.options.deterministic) interrupt_ = true;  // a running BA yields to the new keyframe
  qcv_.notify_one();
}

void LocalMapper::waitIdle() {
  std::unique_lock<std::mutex> lock(qmutex_);
  idle_cv_.wait(lock, [&] { return (queue_.empty() && !busy_) || !thread_.joinable(); });
}

void LocalMapper::run() {
  for (;;) {
    std::pair<int, int> job;
    {
      std::unique_lock<std::mutex> lock(qmutex_);
      qcv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_ && queue_.empty()) break;
      // Real time: when several keyframes wait, map all of them but only optimise the newest.
      job = queue_.front();
      queue_.pop_front();
      busy_ = true;
      interrupt_ = false;
    }
    try {
      process(job.first, job.second);
    } catch (const std::exception& e) {
      ctx_.log_line(JsonLine("mapping_error").add("map", job.first).add("kf", job.second).add("what", e.what()));
    }
    {
      std::lock_guard<std::mutex> lock(qmutex_);
      busy_ = false;
    }
    idle_cv_.notify_all();
  }
  {
    std::lock_guard<std::mutex> lock(qmutex_);
    busy_ = false;
  }
  idle_cv_.notify_all();
}

void LocalMapper::process(int map_id, int kf) {
  int stage = 0, nkf = 0;
  double age_s = 0;
  bool more_waiting = false;
  {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    Map& m = *ctx_.maps[map_id];
    // Keyframes come in order, so none of an older map follows: release what it no longer needs.
    for (int old = 0; old < map_id; ++old) retireMap(*ctx_.maps[old]);
    cullPoints(m, kf);
    if (on_keyframe) on_keyframe(m, kf);
    stage = m.imu_stage;
    nkf = static_cast<int>(m.kfs.size());
    age_s = seconds(m.kfs[kf].t_ns - m.t_created_ns);
  }
  {
    std::lock_guard<std::mutex> lock(qmutex_);
    for (const auto& q : queue_) more_waiting |= q.first == map_id;
  }
  const Tuning& tu = ctx_.tuning;
  const bool is_current = [&] {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    return map_id == ctx_.maps.back()->id;
  }();
  if (!is_current) return;  // a map left behind by a reset keeps its last optimised state
  if (more_waiting && !ctx_.options.deterministic) {  // the newer keyframe's BA covers this one
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    slim(*ctx_.maps[map_id], kf);
    return;
  }
  auto baLine = [&](const char* kind, const BaResult& r) {
    return JsonLine(kind).add("map", map_id).add("kf", kf).add("ba_ms", r.ms).add("iterations", r.iterations)
        .add("window", r.window).add("fixed", r.fixed).add("points", r.points)
        .add("observations", r.observations).add("removed", r.removed).add("gnss_residuals", r.source_residuals)
        .add("accepted", r.accepted).add("cost_initial", r.cost_initial).add("cost_final", r.cost_final)
        .add("status", r.status);
  };
  auto log_ba = [&](const char* kind, const BaResult& r) { ctx_.log_line(baLine(kind, r)); };
  auto withBiases = [&](JsonLine line) {  // the newest keyframe's biases after the BA
    NavStated st;
    {
      std::lock_guard<std::mutex> lock(ctx_.mutex);
      st = ctx_.maps[map_id]->kfs[kf].state;
    }
    return line.add("b_g_radps", {st.b_g.x(), st.b_g.y(), st.b_g.z()}).add("b_a_mps2", {st.b_a.x(), st.b_a.y(), st.b_a.z()});
  };
  int new_stage = stage;
  if (stage == 0 && age_s >= tu.imu_init_s && nkf >= tu.imu_init_keyframes) new_stage = 1;
  else if (stage == 1 && age_s >= tu.viba1_s) new_stage = 2;
  else if (stage == 2 && age_s >= tu.viba2_s) new_stage = 3;
  if (new_stage != stage) {
    if (new_stage == 1) log_ba("imu_init_inertial", bundleAdjust(map_id, 0, kf, 20, true, new_stage));
    log_ba("imu_init_viba", bundleAdjust(map_id, 0, kf, new_stage == 1 ? 20 : 15, false, new_stage));
    {
      std::lock_guard<std::mutex> lock(ctx_.mutex);
      ctx_.maps[map_id]->imu_stage = new_stage;
    }
    ctx_.log_line(withBiases(JsonLine("imu_init").add("map", map_id).add("kf", kf).add("stage", new_stage).add("age_s", age_s)));
    if (on_imu_stage) on_imu_stage(map_id, new_stage);
  } else {
    const int first = std::max(0, kf - ctx_.rig.local_ba_window + 1);
    ctx_.log_line(withBiases(baLine("local_ba", bundleAdjust(map_id, first, kf, ctx_.rig.local_ba_iterations, false))));
  }
  std::lock_guard<std::mutex> lock(ctx_.mutex);
  slim(*ctx_.maps[map_id], kf);
}

void LocalMapper::cullPoints(Map& m, int kf) {
  // ORB-SLAM's recent map-point culling: found in under a quarter of the frames that should
  // have seen it, or observed by too few keyframes two keyframes after its creation.
  for (int k = std::max(0, kf - 3); k <= kf; ++k) {
    for (int id : m.kfs[k].mp) {
      if (id < 0) continue;
      MapPoint& p = m.points[id];
      if (p.bad || p.first_kf < kf - 3) continue;
      const bool rarely_found = p.visible >= 8 && p.found < 0.25 * p.visible;
      const bool few_obs = kf - p.first_kf >= 2 && p.obs.size() < 2;
      if (rarely_found || few_obs) {
        for (const auto& [k2, i] : p.obs)
          if (k2 < static_cast<int>(m.kfs.size()) && i < static_cast<int>(m.kfs[k2].mp.size()) && m.kfs[k2].mp[i] == id)
            m.kfs[k2].mp[i] = -1;
        m.retirePoint(id);
      }
    }
  }
}

void LocalMapper::slim(Map& m, int kf) {
  // Every keyframe older than the newest keep_features_keyframes releases its features (a
  // cursor: in real-time mode keyframes whose BA was skipped are slimmed with a later one).
  for (; m.slim_upto <= kf - ctx_.tuning.keep_features_keyframes; ++m.slim_upto) {
    const int k = m.slim_upto;
    KeyFrame& old = m.kfs[static_cast<std::size_t>(k)];
    for (int id : old.mp) {
      if (id < 0) continue;
      MapPoint& p = m.points[id];
      if (p.bad) continue;
      int newest = -1;
      for (const auto& o : p.obs) newest = std::max(newest, o.first);
      if (newest <= k) m.retirePoint(id);  // no keyframe that keeps its features sees this point
    }
    old.releaseFeatures();
  }
  // Once the IMU initialisation is over only the local windows (at most LocalBA.window <
  // keep_features_keyframes keyframes) use preintegrations, so the slim keyframes' go.
  if (m.imu_stage >= 3)
    for (; m.pre_freed_upto < m.slim_upto; ++m.pre_freed_upto) {
      auto& pre = m.kfs[static_cast<std::size_t>(m.pre_freed_upto)].pre;
      if (pre) --m.with_pre;
      pre.reset();
    }
}

void LocalMapper::retireMap(Map& m) {
  // A newer map took over: nothing optimises or tracks this one again; its keyframe states
  // stay (the trajectory), its features, points and preintegrations go.
  if (m.retired) return;
  for (KeyFrame& K : m.kfs) {
    K.releaseFeatures();
    K.pre.reset();
  }
  std::vector<MapPoint>().swap(m.points);
  m.free_points.clear();
  m.live_points = 0;
  m.slim_upto = m.pre_freed_upto = static_cast<int>(m.kfs.size());
  m.with_pre = 0;
  m.retired = true;
}

LocalMapper::BaResult LocalMapper::bundleAdjust(int map_id, int first, int last, int iterations, bool inertial_only,
                                                int init_stage) {
  using solver::Loss;
  const auto t0 = std::chrono::steady_clock::now();
  const Tuning& tu = ctx_.tuning;
  BaResult res;

  struct KfSlot {
    int id;
    NavStated st;
    bool free;
    bool stationary;
    std::optional<imu::ImuPreintegration<double>> pre;  // from id-1 (free slots only)
  };
  struct ObsCopy {
    int slot, point, feature;
    Vec3<double> uvr;
    int octave;
    bool stereo;
  };
  std::vector<KfSlot> slots;
  std::unordered_map<int, int> slot_of;
  std::vector<int> point_ids;
  std::vector<Vec3<double>> points;
  std::vector<ObsCopy> obs;
  int imu_stage = 0;
  bool soft_anchors = false;
  int ref_anchor = -1;                  // slot of the reference anchor (soft anchors)
  std::optional<BaFactorSource::AnchorPrior> anchor_prior;  // one rigid correction of all anchors
  {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    const Map& m = *ctx_.maps[map_id];
    imu_stage = m.imu_stage;
    last = std::min(last, static_cast<int>(m.kfs.size()) - 1);
    first = std::max(0, std::min(first, last));
    // Free window, then the keyframe before it (fixed, for the first inertial factor).
    for (int k = first; k <= last; ++k) {
      slot_of[k] = static_cast<int>(slots.size());
      KfSlot s{k, m.kfs[k].state, true, m.kfs[k].stationary, std::nullopt};
      if (m.kfs[k].pre && k > 0) s.pre = *m.kfs[k].pre;
      slots.push_back(std::move(s));
    }
    if (first > 0) {
      slot_of[first - 1] = static_cast<int>(slots.size());
      slots.push_back({first - 1, m.kfs[first - 1].state, false, false, std::nullopt});
    }
    if (!inertial_only) {
      std::unordered_map<int, int> point_slot;
      for (int k = first; k <= last; ++k) {
        const KeyFrame& K = m.kfs[k];
        if (K.slim) continue;
        for (int id : K.mp) {
          if (id < 0 || m.points[id].bad || point_slot.count(id)) continue;
          point_slot[id] = static_cast<int>(point_ids.size());
          point_ids.push_back(id);
          points.push_back(m.points[id].p_W);
        }
      }
      // Observations from the window and from older keyframes that still have features
      // (fixed: they anchor the points like ORB-SLAM's covisible fixed keyframes).
      for (std::size_t pi = 0; pi < point_ids.size(); ++pi) {
        for (const auto& [k, i] : m.points[point_ids[pi]].obs) {
          if (k > last) continue;
          const KeyFrame& K = m.kfs[k];
          if (K.slim || i >= static_cast<int>(K.feats.f.size())) continue;
          auto it = slot_of.find(k);
          if (it == slot_of.end()) {
            if (k < first - 20) continue;
            it = slot_of.emplace(k, static_cast<int>(slots.size())).first;
            slots.push_back({k, K.state, false, false, std::nullopt});
          }
          const Feature& ft = K.feats.f[i];
          obs.push_back({it->second, static_cast<int>(pi), i, Vec3<double>(ft.u, ft.v, ft.u_right), ft.octave,
                         ft.u_right >= 0});
        }
      }
    }
    if (factors_) {
      std::vector<int> ids;
      for (const auto& s : slots) ids.push_back(s.id);
      factors_->collect(m, ids);
      soft_anchors = !inertial_only && factors_->observesDrift(m);
      // The reference anchor: the keyframe before the window (with first == 0 nothing is fixed).
      if (soft_anchors && first > 0) {
        ref_anchor = slot_of.at(first - 1);
        anchor_prior = factors_->anchorPrior(m, first - 1);
      }
    }
  }

  solver::Problem<double> P;
  const std::size_t ns = slots.size();
  std::vector<SE3d> pose(ns);
  std::vector<Vec3<double>> vel(ns), bg(ns), ba(ns);
  std::vector<solver::BlockId> b_pose(ns), b_v(ns), b_bg(ns), b_ba(ns);
  // The initialisation estimates one bias for the map (slot 0's blocks serve every keyframe:
  // the window starts at keyframe 0, so every slot is free).
  const bool shared_bias = init_stage > 0;
  assert(!shared_bias || first == 0);
  for (std::size_t s = 0; s < ns; ++s) {
    pose[s] = slots[s].st.T_W_B;
    vel[s] = slots[s].st.v_W;
    bg[s] = slots[s].st.b_g;
    ba[s] = slots[s].st.b_a;
    b_pose[s] = P.addPose(&pose[s]);
    b_v[s] = P.addVector3(&vel[s]);
    if (shared_bias && s > 0) {
      b_bg[s] = b_bg[0];
      b_ba[s] = b_ba[0];
    } else {
      b_bg[s] = P.addVector3(&bg[s]);
      b_ba[s] = P.addVector3(&ba[s]);
    }
    const bool fixed = !slots[s].free;
    P.setFixed(b_pose[s], (fixed && !soft_anchors) || inertial_only);
    P.setFixed(b_v[s], fixed);
    if (shared_bias && s > 0) continue;
    P.setFixed(b_bg[s], fixed);
    P.setFixed(b_ba[s], fixed);
  }
  std::optional<Mat6<double>> anchor_sqrt_info;
  bool anchor_velocity_free = false;
  if (soft_anchors && anchor_prior) {
    try {
      anchor_sqrt_info = solver::Gaussian<double, 6>::fromCovariance(anchor_prior->cov).sqrtInformation();
    } catch (const Error& e) {  // not positive definite: this BA falls back to the fixed-σ anchors
      ctx_.log_line(JsonLine("anchor_prior_refused").add("map", map_id).add("kf", last).add("what", e.what()));
    }
  }
  // Anchors carried rigidly by the reference anchor: T_W_Bk = T_W_Bref · T_ref_k, T_ref_k held
  // (set below). Their observations are residuals of the reference's pose block.
  std::vector<std::optional<SE3d>> rigid_to_ref(ns);
  if (soft_anchors && anchor_sqrt_info) {
    // The anchors move together, as one rigid correction of the map's past, under the source's
    // prior: the correction its filter of the fixes that left the window still asks for (mean)
    // and how well it knows it. Exactly rigid: each anchor's pose is the reference's times its
    // pose relative to it, so a camera of anchor k is the reference's body pose with the
    // extrinsic T_ref_k · T_B_C (the reprojection residuals' right perturbation of T_W_Bref).
    // This replaced stiff relative-pose priors (σ 1e-4 rad, 1 mm) between the anchors and the
    // reference, which made every anchor a pose block of the reduced system: per LM iteration
    // the BA cost 2.2 x vi's on rosario_like_01, now 1.4 x (bench/slam/speed.sh). The iterations
    // did not change (9.5 to vi's 5.1 over speed.sh's BAs with GNSS residuals, before and after);
    // the excess was the LM's damping (kLocalBaInitialLambda: now 3.3 to 3.2).
    const SE3d T_ref_inv = slots[ref_anchor].st.T_W_B.inverse();
    for (std::size_t s = 0; s < ns; ++s)
      if (!slots[s].free && static_cast<int>(s) != ref_anchor) {
        rigid_to_ref[s] = T_ref_inv * slots[s].st.T_W_B;
        P.setFixed(b_pose[s], true);
      }
    const SE3d& T_ref = slots[ref_anchor].st.T_W_B;
    const Vec6<double>& c = anchor_prior->mean;  // the prior's centre: T_ref ⊕ c
    P.addResidual(residuals::PosePrior<double>(T_ref.plus(c)), {b_pose[ref_anchor]}, *anchor_sqrt_info);
    // The reference anchor's velocity turns with its attitude: held fixed in W, it would
    // disagree by |v| δψ with an anchor turned by δψ, and the inertial factor into the window
    // would resist the correction. Free under a loose prior at its estimate.
    P.setFixed(b_v[ref_anchor], false);
    P.addResidual(residuals::Vec3Prior<double>(slots[ref_anchor].st.v_W), {b_v[ref_anchor]},
                  Mat3<double>::Identity() / kAnchorVelocitySigmaMps);
    anchor_velocity_free = true;
  } else if (soft_anchors) {
    // With the anchors fixed, the window could only follow the visual-inertial drift of the
    // past and the GNSS factors would have no leverage on it (measured on rosario_like_01,
    // 120 s: tight ATE 0.234 m against vi 0.236 m). A prior keeps each anchor near its
    // estimate, so that the reference moves the map slowly. Measured there, every fix
    // associated: 0.139 m at σ 0.05 m, 0.003 rad (vertical RMS 0.019 m) and at 0.1 m, 0.005 rad
    // (vertical 0.034 m: GNSS noise enters); with fixes within 0.1 s of a keyframe only:
    // 0.244 / 0.193 / 0.155 / 0.196 m at 0.01 / 0.03 / 0.1 / 0.3 m (rad: σ_m / 20 … σ_m / 15).
    const Mat6<double> L = poseSqrtInfo(tu.anchor_sigma_rad, tu.anchor_sigma_m);
    for (std::size_t s = 0; s < ns; ++s)
      if (!slots[s].free) P.addResidual(residuals::PosePrior<double>(slots[s].st.T_W_B), {b_pose[s]}, L);
  }
  const SO3<double> R0 = slots[0].st.T_W_B.so3();
  if (slots[0].id == 0 && !inertial_only) {
    // Gauge of the map: position and yaw of its first keyframe; tilt free under a weak prior.
    const Vec3<double> n = R0.inverse() * Vec3<double>::UnitZ();  // world up in the body tangent
    Mat6<double> L = Mat6<double>::Zero();
    L.topLeftCorner<3, 3>() = Mat3<double>::Identity() / kTiltSigma + (1.0 / kGaugeSigma - 1.0 / kTiltSigma) * n * n.transpose();
    L.bottomRightCorner<3, 3>() = Mat3<double>::Identity() / kGaugeSigma;
    P.addResidual(residuals::PosePrior<double>(slots[0].st.T_W_B), {b_pose[0]}, L);
  }
  if (slots[0].id == 0 && init_stage == 0 && imu_stage == 0) {
    P.addResidual(residuals::Vec3Prior<double>(Vec3<double>::Zero()), {b_bg[0]},
                  Mat3<double>::Identity() / kPreInitGyroBiasSigma);
    P.addResidual(residuals::Vec3Prior<double>(Vec3<double>::Zero()), {b_ba[0]},
                  Mat3<double>::Identity() / kPreInitAccelBiasSigma);
  }
  if (shared_bias) {  // ORB-SLAM3's priors of InitializeIMU(priorG, priorA) on the map's bias
    const int k = std::min(init_stage, 3) - 1;
    if (tu.init_gyro_prior_sigma[k] > 0)
      P.addResidual(residuals::Vec3Prior<double>(Vec3<double>::Zero()), {b_bg[0]},
                    Mat3<double>::Identity() / tu.init_gyro_prior_sigma[k]);
    if (tu.init_accel_prior_sigma[k] > 0)
      P.addResidual(residuals::Vec3Prior<double>(Vec3<double>::Zero()), {b_ba[0]},
                    Mat3<double>::Identity() / tu.init_accel_prior_sigma[k]);
  }
  int inertial_factors = 0;
  const imu::ImuNoise<double>& noise = ctx_.imuNoise(map_id);
  for (std::size_t s = 0; s < ns; ++s) {
    if (!slots[s].free || !slots[s].pre) continue;
    const auto prev = slot_of.find(slots[s].id - 1);
    if (prev == slot_of.end()) continue;
    const int i = prev->second;
    try {
      residuals::InertialResidual<double> r(*slots[s].pre, ctx_.gravity_W);
      const Mat9<double> L = r.sqrtInformation();
      P.addResidual(std::move(r), {b_pose[i], b_v[i], b_bg[i], b_ba[i], b_pose[s], b_v[s]}, L);
      ++inertial_factors;
      if (!shared_bias) {
        residuals::BiasRandomWalkResidual<double> rw(noise, std::max(1e-3, slots[s].pre->dtSeconds()));
        const Mat6<double> Lb = rw.sqrtInformation();
        P.addResidual(std::move(rw), {b_bg[i], b_ba[i], b_bg[s], b_ba[s]}, Lb);
      }
    } catch (const Error&) {
      // A degenerate interval (zero length): the keyframes stay linked through the points.
    }
    if (slots[s].stationary)
      P.addResidual(residuals::Vec3Prior<double>(Vec3<double>::Zero()), {b_v[s]},
                    Mat3<double>::Identity() / tu.zero_velocity_sigma_mps);
  }
  std::vector<solver::BlockId> b_pt(points.size());
  for (std::size_t p = 0; p < points.size(); ++p) b_pt[p] = P.addLandmark(&points[p]);
  std::vector<solver::ResidualId> obs_rid(obs.size());
  std::vector<char> obs_used(obs.size(), 0);
  // Residuals point by point keep the Schur accumulators hot (see solver/problem.hpp).
  std::vector<int> order(obs.size());
  for (std::size_t k = 0; k < obs.size(); ++k) order[k] = static_cast<int>(k);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return obs[a].point < obs[b].point; });
  std::vector<float> scales(1, 1.0f);
  for (int l = 1; l < 32; ++l) scales.push_back(scales.back() * static_cast<float>(ctx_.rig.orb.scale_factor));
  for (int k : order) {
    const ObsCopy& o = obs[k];
    const double inv_sigma = 1.0 / scales[std::clamp(o.octave, 0, 31)];
    const auto& rigid = rigid_to_ref[static_cast<std::size_t>(o.slot)];
    const SE3d T_B_C = rigid ? *rigid * ctx_.T_B_C : ctx_.T_B_C;
    const solver::BlockId b_body = rigid ? b_pose[ref_anchor] : b_pose[o.slot];
    try {
      if (o.stereo) {
        obs_rid[k] = P.addResidual(residuals::StereoReprojection<double>(ctx_.cam, T_B_C, o.uvr),
                                   {b_body, b_pt[o.point]}, Mat3<double>::Identity() * inv_sigma,
                                   Loss<double>::huber(std::sqrt(tu.chi2_stereo)));
      } else {
        obs_rid[k] = P.addResidual(residuals::MonoReprojection<double>(ctx_.cam, T_B_C, o.uvr.head<2>()),
                                   {b_body, b_pt[o.point]}, Mat<double, 2, 2>::Identity() * inv_sigma,
                                   Loss<double>::huber(std::sqrt(tu.chi2_mono)));
      }
      obs_used[k] = 1;
    } catch (const Error&) {
    }
  }
  BaWindow win;
  if (factors_) {
    for (std::size_t s = 0; s < ns; ++s) {
      win.kfs.push_back(slots[s].id);
      win.pose_blocks.push_back(b_pose[s]);
      win.fixed.push_back(!slots[s].free || inertial_only);
    }
    win.poses = &pose;
    const int before = P.numResiduals();
    factors_->add(P, win);
    res.source_residuals = P.numResiduals() - before;
  }

  solver::Options so;
  so.max_iterations = iterations;
  if (init_stage == 0) so.initial_lambda = kLocalBaInitialLambda;  // a local BA, not the initialisation's
  if (!ctx_.options.deterministic) so.interrupt = &interrupt_;
  solver::LevenbergMarquardt<double> lm(so);
  const solver::Summary sum = lm.solve(P);
  res.iterations = sum.iterations;
  res.accepted = sum.accepted_steps;
  res.cost_initial = sum.initial_cost;
  res.cost_final = sum.final_cost;
  res.status = solver::toString(sum.status);
  res.points = static_cast<int>(points.size());
  res.observations = static_cast<int>(obs.size());
  for (const auto& s : slots) (s.free ? res.window : res.fixed)++;

  // Outlier observations after the solve (ORB-SLAM: χ² > threshold or behind the camera).
  std::vector<int> removed;
  for (std::size_t k = 0; k < obs.size(); ++k) {
    if (!obs_used[k]) continue;
    double chi2 = 0;
    const bool ok = P.chi2(obs_rid[k], chi2);
    if (!ok || chi2 > (obs[k].stereo ? tu.chi2_stereo : tu.chi2_mono)) removed.push_back(static_cast<int>(k));
  }
  res.removed = static_cast<int>(removed.size());

  {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    Map& m = *ctx_.maps[map_id];
    if (solver::isUsable(sum.status)) {
      for (std::size_t s = 0; s < ns; ++s) {
        NavStated& st = m.kfs[slots[s].id].state;
        if (!slots[s].free) {
          if (rigid_to_ref[s]) st.T_W_B = pose[ref_anchor] * *rigid_to_ref[s];
          else if (soft_anchors) st.T_W_B = pose[s];
          if (anchor_velocity_free && static_cast<int>(s) == ref_anchor) st.v_W = vel[s];
          continue;
        }
        st.T_W_B = pose[s];
        st.v_W = vel[s];
        st.b_g = shared_bias ? bg[0] : bg[s];
        st.b_a = shared_bias ? ba[0] : ba[s];
      }
      for (std::size_t p = 0; p < points.size(); ++p)
        if (!m.points[point_ids[p]].bad) m.points[point_ids[p]].p_W = points[p];
      for (int k : removed) {
        const ObsCopy& o = obs[k];
        const int kf = slots[o.slot].id;
        MapPoint& mp = m.points[point_ids[o.point]];
        auto& ob = mp.obs;
        ob.erase(std::remove(ob.begin(), ob.end(), std::make_pair(kf, o.feature)), ob.end());
        KeyFrame& K = m.kfs[kf];
        if (o.feature < static_cast<int>(K.mp.size()) && K.mp[o.feature] == point_ids[o.point]) K.mp[o.feature] = -1;
        if (ob.empty()) m.retirePoint(point_ids[o.point]);
      }
      // The map's bias also for the keyframes inserted while the initialisation ran (real-time
      // mode), as ORB-SLAM3's UpdateFrameIMU does for the tracker's.
      if (shared_bias)
        for (int k = last + 1; k < static_cast<int>(m.kfs.size()); ++k) {
          m.kfs[k].state.b_g = bg[0];
          m.kfs[k].state.b_a = ba[0];
          if (m.kfs[k].pre) m.kfs[k].pre->reintegrate(bg[0], ba[0]);
        }
      // Re-linearise the preintegrations whose bias moved away from their linearisation point.
      for (std::size_t s = 0; s < ns; ++s) {
        if (!slots[s].free) continue;
        KeyFrame& K = m.kfs[slots[s].id];
        if (!K.pre || K.id == 0) continue;
        const NavStated& prev = m.kfs[K.id - 1].state;
        if ((prev.b_g - K.pre->biasGyro()).norm() > 2e-3 || (prev.b_a - K.pre->biasAccel()).norm() > 0.05)
          K.pre->reintegrate(prev.b_g, prev.b_a);
      }
      ++m.version;
    }
    if (factors_) factors_->finish(m, P);
  }
  (void)inertial_factors;
  res.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace furrow::slam::detail
