#include "tracking.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <future>
#include <numeric>
#include <utility>
#include "furrow/residuals/bias_random_walk.hpp"
#include "furrow/residuals/inertial.hpp"
#include "furrow/residuals/priors.hpp"
#include "furrow/residuals/reprojection.hpp"
#include "furrow/slam/stereo_matcher.hpp"
#include "furrow/solver/levenberg_marquardt.hpp"

namespace furrow::slam::detail {

namespace {

Descriptor toDescriptor(const cv::Mat& desc, int row) {
  Descriptor d;
  std::memcpy(d.data(), desc.ptr<std::uint8_t>(row), sizeof d);
  return d;
}

// Body attitude whose z axis is along the measured specific force (at rest f = R_BWᵀ·(−g)).
SO3<double> gravityAlignedAttitude(const std::vector<imu::ImuSampled>& imu) {
  Vec3<double> f = Vec3<double>::Zero();
  for (const auto& s : imu) f += s.accel;
  if (imu.empty() || !(f.norm() > 0)) return SO3<double>();
  const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(f.normalized(), Vec3<double>::UnitZ());
  return SO3<double>::fromMatrix(q.toRotationMatrix());
}

double seconds(TimeNs dt) { return static_cast<double>(dt) * 1e-9; }

}  // namespace

Tracker::Tracker(Context& ctx, std::function<void(int, int)> keyframe_inserted, std::function<void()> new_map_started)
    : ctx_(ctx),
      keyframe_inserted_(std::move(keyframe_inserted)),
      new_map_started_(std::move(new_map_started)),
      left_extractor_(ctx.rig.orb),
      right_extractor_(ctx.rig.orb) {}

FrameFeatures Tracker::extract(const StereoImages& images) {
  auto right_job = std::async(std::launch::async, [&] { return right_extractor_.extract(images.right); });
  const OrbFeatures left = left_extractor_.extract(images.left);
  const OrbFeatures right = right_job.get();
  StereoMatcherParams sp;
  sp.fx = ctx_.rig.left.fx;
  sp.baseline_m = ctx_.rig.baseline_m;
  const StereoMatches sm = matchStereo(left, left_extractor_.pyramid(), right, right_extractor_.pyramid(),
                                       left_extractor_.scales(), sp);
  FrameFeatures ff;
  ff.f.resize(left.keypoints.size());
  for (std::size_t i = 0; i < left.keypoints.size(); ++i) {
    Feature& f = ff.f[i];
    f.u = left.keypoints[i].pt.x;
    f.v = left.keypoints[i].pt.y;
    f.octave = left.keypoints[i].octave;
    f.desc = toDescriptor(left.descriptors, static_cast<int>(i));
    if (sm.u_right[i] >= 0 && sm.depth_m[i] > 0) {
      f.u_right = sm.u_right[i];
      f.depth_m = sm.depth_m[i];
    }
  }
  ff.buildGrid(ctx_.rig.width, ctx_.rig.height);
  return ff;
}

std::vector<Tracker::Candidate> Tracker::localMap(const Map& map) const {
  std::vector<Candidate> out;
  std::vector<char> taken(map.points.size(), 0);
  const int n = static_cast<int>(map.kfs.size());
  for (int k = std::max(0, n - ctx_.tuning.local_map_keyframes); k < n; ++k) {
    for (int id : map.kfs[k].mp) {
      if (id < 0 || taken[id] || map.points[id].bad) continue;
      taken[id] = 1;
      out.push_back({id, map.points[id].p_W, map.points[id].desc});
    }
  }
  // Points tracked in the last frame but not (yet) in a recent keyframe.
  for (int id : last_.mp)
    if (id >= 0 && id < static_cast<int>(map.points.size()) && !taken[id] && !map.points[id].bad) {
      taken[id] = 1;
      out.push_back({id, map.points[id].p_W, map.points[id].desc});
    }
  return out;
}

int Tracker::matchByProjection(const FrameState& f, const std::vector<Candidate>& cands, double radius,
                               std::vector<int>& mp, std::vector<int>& dist) const {
  const Tuning& tu = ctx_.tuning;
  const SE3d T_C_W = ctx_.T_C_B * f.state.T_W_B.inverse();
  std::vector<char> used(cands.size(), 0);
  // Candidates already matched keep their feature.
  std::unordered_map<int, int> already;
  for (std::size_t i = 0; i < mp.size(); ++i)
    if (mp[i] >= 0) already[mp[i]] = static_cast<int>(i);
  int matched = 0;
  for (std::size_t c = 0; c < cands.size(); ++c) {
    if (already.count(cands[c].id)) continue;
    const Vec3<double> p_C = T_C_W * cands[c].p_W;
    if (!(p_C.z() > 0.1)) continue;
    const Vec3<double> uvr = ctx_.cam.project(p_C);
    if (!ctx_.cam.isInImage(uvr.x(), uvr.y())) continue;
    int best = 256, second = 256, best_i = -1;
    f.feats.forEachInRadius(uvr.x(), uvr.y(), radius, [&](int i) {
      const Feature& ft = f.feats.f[i];
      if (ft.u_right >= 0 && std::abs(ft.u_right - uvr.z()) > radius) return;
      const int d = hamming(ft.desc, cands[c].desc);
      if (d < best) {
        second = best, best = d, best_i = i;
      } else if (d < second) {
        second = d;
      }
    });
    if (best_i < 0 || best > tu.max_hamming) continue;
    if (second < 256 && best > tu.ratio * second) continue;
    if (mp[best_i] >= 0 && dist[best_i] <= best) continue;
    if (mp[best_i] < 0) ++matched;
    mp[best_i] = cands[c].id;
    dist[best_i] = best;
  }
  return matched;
}

int Tracker::optimizeFrame(FrameState& f, const NavStated& ref, const imu::ImuPreintegration<double>* pre,
                           const imu::ImuNoise<double>& noise, const std::vector<Candidate>& cands, bool stationary) {
  using solver::Loss;
  const Tuning& tu = ctx_.tuning;
  std::unordered_map<int, int> cand_of;
  cand_of.reserve(cands.size());
  for (std::size_t c = 0; c < cands.size(); ++c) cand_of[cands[c].id] = static_cast<int>(c);

  solver::Problem<double> P;
  SE3d pose = f.state.T_W_B;
  Vec3<double> v = f.state.v_W, bg = f.state.b_g, ba = f.state.b_a;
  SE3d r_pose = ref.T_W_B;
  Vec3<double> r_v = ref.v_W, r_bg = ref.b_g, r_ba = ref.b_a;
  const int b_pose = P.addPose(&pose), b_v = P.addVector3(&v), b_bg = P.addVector3(&bg), b_ba = P.addVector3(&ba);
  const int rb_pose = P.addPose(&r_pose), rb_v = P.addVector3(&r_v), rb_bg = P.addVector3(&r_bg),
            rb_ba = P.addVector3(&r_ba);
  for (int b : {rb_pose, rb_bg, rb_ba}) P.setFixed(b);
  bool inertial = false;
  if (pre && pre->durationNs() > 0) {
    // The reference's velocity is re-estimated under a prior: with it held, an error in it
    // would push the frame along a wrong path that the (much stiffer) IMU term cannot leave.
    P.addResidual(residuals::Vec3Prior<double>(ref.v_W), {rb_v}, Mat3<double>::Identity() / tu.ref_velocity_sigma_mps);
    try {
      residuals::InertialResidual<double> res(*pre, ctx_.gravity_W);
      const Mat9<double> L = res.sqrtInformation();
      P.addResidual(std::move(res), {rb_pose, rb_v, rb_bg, rb_ba, b_pose, b_v}, L);
      residuals::BiasRandomWalkResidual<double> rw(noise, std::max(1e-3, pre->dtSeconds()));
      const Mat6<double> Lb = rw.sqrtInformation();
      P.addResidual(std::move(rw), {rb_bg, rb_ba, b_bg, b_ba}, Lb);
      inertial = true;
    } catch (const Error&) {
      inertial = false;  // degenerate preintegration: visual only for this frame
    }
  }
  if (!inertial) {
    // No IMU constraint: hold velocity and biases.
    P.setFixed(b_v), P.setFixed(b_bg), P.setFixed(b_ba), P.setFixed(rb_v);
  }
  if (stationary && inertial) {
    P.addResidual(residuals::Vec3Prior<double>(Vec3<double>::Zero()), {b_v},
                  Mat3<double>::Identity() / tu.zero_velocity_sigma_mps);
  }
  struct Obs {
    int feature;
    solver::ResidualId rid;
    bool stereo;
  };
  std::vector<Vec3<double>> pts;
  pts.reserve(f.mp.size());
  std::vector<Obs> obs;
  const auto& scales = left_extractor_.scales();
  for (std::size_t i = 0; i < f.mp.size(); ++i) {
    if (f.mp[i] < 0) continue;
    const auto it = cand_of.find(f.mp[i]);
    if (it == cand_of.end()) {
      f.mp[i] = -1;
      continue;
    }
    pts.push_back(cands[it->second].p_W);
    const int bp = P.addVector3(&pts.back());
    P.setFixed(bp);
    const Feature& ft = f.feats.f[i];
    const double inv_sigma = 1.0 / scales[std::clamp(ft.octave, 0, static_cast<int>(scales.size()) - 1)];
    if (ft.u_right >= 0) {
      residuals::StereoReprojection<double> r(ctx_.cam, ctx_.T_B_C, Vec3<double>(ft.u, ft.v, ft.u_right));
      obs.push_back({static_cast<int>(i),
                     P.addResidual(std::move(r), {b_pose, bp}, Mat3<double>::Identity() * inv_sigma,
                                   Loss<double>::huber(std::sqrt(tu.chi2_stereo))),
                     true});
    } else {
      residuals::MonoReprojection<double> r(ctx_.cam, ctx_.T_B_C, Vec2<double>(ft.u, ft.v));
      obs.push_back({static_cast<int>(i),
                     P.addResidual(std::move(r), {b_pose, bp}, Mat<double, 2, 2>::Identity() * inv_sigma,
                                   Loss<double>::huber(std::sqrt(tu.chi2_mono))),
                     false});
    }
  }
  if (obs.size() < 3) {
    // Too few points: keep the prediction, report the matches as they are.
    return 0;
  }
  solver::Options so;
  so.max_iterations = 10;
  solver::LevenbergMarquardt<double> lm(so);
  std::vector<char> outlier(obs.size(), 0);
  int inliers = 0;
  for (int round = 0; round < 4; ++round) {
    const solver::Summary s = lm.solve(P);
    if (!solver::isUsable(s.status)) break;
    inliers = 0;
    for (std::size_t k = 0; k < obs.size(); ++k) {
      double chi2 = 0;
      const bool ok = P.chi2(obs[k].rid, chi2);
      const bool out = !ok || chi2 > (obs[k].stereo ? tu.chi2_stereo : tu.chi2_mono);
      outlier[k] = out;
      P.setActive(obs[k].rid, !out);
      inliers += !out;
    }
    if (inliers < 10) break;
  }
  for (std::size_t k = 0; k < obs.size(); ++k)
    if (outlier[k]) f.mp[obs[k].feature] = -1;
  if (inliers >= 10 && pose.translation().allFinite() && v.allFinite()) {
    if (!inertial && f.t_ns > ref.t_ns) {
      // Visual only (before IMU initialisation): the velocity from the two poses.
      v = (pose.translation() - ref.T_W_B.translation()) / (static_cast<double>(f.t_ns - ref.t_ns) * 1e-9);
    }
    f.state.T_W_B = pose;
    f.state.v_W = v;
    f.state.b_g = bg;
    f.state.b_a = ba;
  }
  return inliers;
}

double Tracker::medianFlow(const FrameState& f) const {
  std::vector<float> d;
  for (std::size_t i = 0; i < f.mp.size(); ++i) {
    if (f.mp[i] < 0) continue;
    const auto it = last_.seen_uv.find(f.mp[i]);
    if (it == last_.seen_uv.end()) continue;
    d.push_back(std::hypot(f.feats.f[i].u - it->second.first, f.feats.f[i].v - it->second.second));
  }
  if (d.size() < 10) return std::numeric_limits<double>::infinity();
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

bool Tracker::needKeyframe(const FrameState& f, int inliers, bool stationary, const Map& map) const {
  const Tuning& tu = ctx_.tuning;
  if (last_kf_ < 0) return true;
  const double dt = seconds(f.t_ns - map.kfs[last_kf_].t_ns);
  if (map.imu_stage == 0) return !stationary && dt >= tu.kf_interval_before_init_s;
  if (stationary) return false;  // standstill: no new keyframes until the robot moves
  if (dt >= tu.kf_interval_s) return true;
  if (dt < tu.kf_min_interval_s) return false;
  if (inliers < tu.kf_weak_inliers) return true;  // tracking about to fail: a keyframe now
  if (dt < tu.kf_close_min_interval_s) return false;
  if (inliers < tu.kf_inlier_ratio * ref_kf_points_) return true;
  int close_tracked = 0, close_free = 0;
  for (std::size_t i = 0; i < f.mp.size(); ++i) {
    const float z = f.feats.f[i].depth_m;
    if (z <= 0 || z > ctx_.th_depth_m) continue;
    (f.mp[i] >= 0 ? close_tracked : close_free)++;
  }
  return close_tracked < tu.kf_close_tracked && close_free > tu.kf_close_creatable;
}

void Tracker::insertKeyframe(FrameState& f, bool stationary) {
  int map_id = 0, kf_id = 0, created = 0;
  {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    Map& m = *ctx_.maps.back();
    KeyFrame kf;
    kf.id = kf_id = static_cast<int>(m.kfs.size());
    kf.t_ns = f.t_ns;
    kf.state = f.state;
    kf.state.t_ns = f.t_ns;
    kf.stationary = stationary;
    if (kf.id > 0 && pre_kf_) {
      kf.pre = std::make_unique<imu::ImuPreintegration<double>>(std::move(*pre_kf_));
      ++m.with_pre;
    }
    kf.feats = f.feats;
    // A point the mapper retired since this frame matched it is dropped, not linked: its
    // slot may later hold another point.
    for (int& id : f.mp)
      if (id >= 0 && m.points[id].bad) id = -1;
    kf.mp = f.mp;
    for (std::size_t i = 0; i < kf.mp.size(); ++i)
      if (kf.mp[i] >= 0) m.points[kf.mp[i]].obs.emplace_back(kf.id, static_cast<int>(i));
    int tracked = 0;
    for (int id : kf.mp) tracked += id >= 0;
    // New stereo points: every close one, and at least new_points_min of the nearest.
    std::vector<int> idx;
    for (std::size_t i = 0; i < kf.mp.size(); ++i)
      if (kf.mp[i] < 0 && kf.feats.f[i].depth_m > 0) idx.push_back(static_cast<int>(i));
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return kf.feats.f[a].depth_m < kf.feats.f[b].depth_m; });
    const SE3d T_W_C = kf.state.T_W_B * ctx_.T_B_C;
    for (int i : idx) {
      const Feature& ft = kf.feats.f[i];
      if (ft.depth_m > ctx_.th_depth_m && created >= ctx_.tuning.new_points_min) break;
      const double z = ft.depth_m;
      const Vec3<double> p_C((ft.u - ctx_.cam.cx()) / ctx_.cam.fx() * z, (ft.v - ctx_.cam.cy()) / ctx_.cam.fy() * z, z);
      MapPoint p;
      p.p_W = T_W_C * p_C;
      p.desc = ft.desc;
      p.first_kf = kf.id;
      p.obs.emplace_back(kf.id, i);
      kf.mp[i] = m.addPoint(std::move(p));
      ++created;
    }
    f.mp = kf.mp;
    // The reference for "tracking weakens": points tracked into this keyframe (all of its
    // points for a map's first keyframe).
    ref_kf_points_ = kf.id == 0 ? created : tracked;
    m.kfs.push_back(std::move(kf));
    map_id = m.id;
  }
  last_kf_ = kf_id;
  // (the bias walk in a preintegration's noise() is not the map's: the walk factors take
  // ctx_.imuNoise(map id))
  pre_kf_.emplace(ctx_.rig.imu_noise, f.state.b_g, f.state.b_a, f.t_ns);
  ctx_.log_line(JsonLine("keyframe").add("t_ns", static_cast<std::int64_t>(f.t_ns)).add("map", map_id)
                    .add("kf", kf_id).add("new_points", created).add("tracked", kf_id == 0 ? 0 : ref_kf_points_));
  keyframe_inserted_(map_id, kf_id);
}

void Tracker::startMap(FrameState& f, const std::vector<imu::ImuSampled>& recent_imu, bool keep_state) {
  int prev_stage = 0, prev_kfs = 0, new_id = 0;
  {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    if (!ctx_.maps.empty()) prev_stage = ctx_.maps.back()->imu_stage, prev_kfs = static_cast<int>(ctx_.maps.back()->kfs.size());
    auto m = std::make_unique<Map>();
    m->id = new_id = static_cast<int>(ctx_.maps.size());
    m->t_created_ns = f.t_ns;
    // Every map initialises its IMU anew: after seconds of IMU-only prediction the velocity is
    // unknown and the biases may be the reason tracking failed.
    m->imu_stage = 0;
    ctx_.maps.push_back(std::move(m));
  }
  if (!keep_state) {
    f.state = NavStated();
    f.state.T_W_B = SE3d(gravityAlignedAttitude(recent_imu), Vec3<double>::Zero());
  } else {
    // Continue from the IMU-predicted pose and the biases, but not from the predicted velocity:
    // integrated open loop since the loss it is far off (metres per second) and would throw the
    // next frame's prediction out of the matching radius. The first frame measures it visually.
    f.state.v_W.setZero();
  }
  fresh_map_ = keep_state;
  f.state.t_ns = f.t_ns;
  std::fill(f.mp.begin(), f.mp.end(), -1);
  last_kf_ = -1;
  pre_kf_.reset();
  if (new_id > 0) {
    const bool young = prev_kfs < ctx_.tuning.imu_init_keyframes || prev_stage == 0;
    ctx_.log_line(JsonLine(young ? "reset" : "new_map").add("t_ns", static_cast<std::int64_t>(f.t_ns)).add("map", new_id)
                      .add("previous_keyframes", prev_kfs));
    new_map_started_();
  }
  // The next frame predicts from the keyframe once local mapping has processed it (the version
  // check in track()); reading the version here would race with the mapper.
  map_version_seen_ = -1;
  insertKeyframe(f, false);
}

FramePose Tracker::track(const StereoImages& images, const std::vector<imu::ImuSampled>& imu,
                         const std::vector<imu::ImuSampled>& recent_imu) {
  const auto t0 = std::chrono::steady_clock::now();
  const Tuning& tu = ctx_.tuning;
  FrameState f;
  f.t_ns = images.t_ns;
  f.feats = extract(images);
  const auto t_extracted = std::chrono::steady_clock::now();
  f.mp.assign(f.feats.f.size(), -1);
  std::vector<int> dist(f.feats.f.size(), 256);
  int stereo = 0;
  for (const auto& ft : f.feats.f) stereo += ft.depth_m > 0;

  FramePose out;
  out.t_ns = f.t_ns;
  int inliers = 0, matched = 0;
  bool keyframe = false, stationary = false;
  double flow = std::numeric_limits<double>::infinity();

  if (!have_last_ || ctx_.maps.empty()) {
    // The first map starts at the first pair with enough stereo points and IMU data.
    if (recent_imu.size() < 5 || stereo < 50) {
      out.tracking = TrackingState::kWaitingForImu;
      ctx_.log_line(JsonLine("frame").add("t_ns", static_cast<std::int64_t>(f.t_ns)).add("state", "waiting")
                        .add("features", f.feats.f.size()).add("stereo", stereo));
      return out;
    }
    startMap(f, recent_imu, false);
    state_ = TrackingState::kOk;
    keyframe = true;
    inliers = ref_kf_points_;
  } else {
    // Prediction from the last frame, or from the last keyframe when local mapping changed it.
    pre_frame_.emplace(ctx_.rig.imu_noise, last_.state.b_g, last_.state.b_a, last_.t_ns);
    pre_frame_->integrate(imu, f.t_ns);
    if (pre_kf_) pre_kf_->integrate(imu, f.t_ns);
    NavStated ref = last_.state;
    const imu::ImuPreintegration<double>* pre = &*pre_frame_;
    std::vector<Candidate> cands;
    int imu_stage = 0, map_id = 0;
    {
      std::lock_guard<std::mutex> lock(ctx_.mutex);
      const Map& m = *ctx_.maps.back();
      imu_stage = m.imu_stage;
      map_id = m.id;
      if (m.version != map_version_seen_ && last_kf_ >= 0 && pre_kf_ && state_ == TrackingState::kOk) {
        ref = m.kfs[last_kf_].state;
        const Vec3<double> dbg = ref.b_g - pre_kf_->biasGyro(), dba = ref.b_a - pre_kf_->biasAccel();
        if (dbg.norm() > 1e-3 || dba.norm() > 0.05) pre_kf_->reintegrate(ref.b_g, ref.b_a);
        pre = &*pre_kf_;
        map_version_seen_ = m.version;
      }
      cands = localMap(m);
    }
    try {
      f.state = pre->predict(ref, ctx_.gravity_W);
    } catch (const Error&) {
      f.state = last_.state;
    }
    f.state.t_ns = f.t_ns;
    const NavStated predicted = f.state;
    const bool was_ok = state_ == TrackingState::kOk;
    // A new map's first frame predicts with an unknown velocity, and a frame after a gap with
    // the IMU alone over it: the wide radius.
    const bool fresh = std::exchange(fresh_map_, false);
    const double gap_s = seconds(f.t_ns - last_.t_ns);
    const bool after_gap = gap_s > tu.frame_gap_s;
    matched = matchByProjection(f, cands, was_ok && !fresh && !after_gap ? tu.radius_first_px : tu.radius_lost_px,
                                f.mp, dist);
    flow = medianFlow(f);
    // Standstill: no image motion (feature positions are integer at level 0, so this alone
    // cannot see a slow start), no rotation, and a specific force constant and equal to gravity.
    double gyro_dev = 0, accel_dev = 0;
    Vec3<double> a_mean = Vec3<double>::Zero();
    for (const auto& s : imu) a_mean += s.accel;
    if (!imu.empty()) a_mean /= static_cast<double>(imu.size());
    for (const auto& s : imu) {
      gyro_dev = std::max(gyro_dev, (s.gyro - f.state.b_g).norm());
      accel_dev = std::max(accel_dev, (s.accel - a_mean).norm());
    }
    const double g_dev = std::abs((a_mean - f.state.b_a).norm() - ctx_.rig.gravity_mps2);
    stationary = was_ok && !imu.empty() && flow < tu.still_flow_px && gyro_dev < tu.still_gyro_radps &&
                 accel_dev < tu.still_accel_mps2 && g_dev < tu.still_accel_mps2;
    // Before the IMU is initialised its biases are unknown: tracking is visual (ORB-SLAM3),
    // the IMU only predicts.
    const imu::ImuPreintegration<double>* pre_opt = imu_stage > 0 ? pre : nullptr;
    const imu::ImuNoise<double>& noise = ctx_.imuNoise(map_id);
    inliers = optimizeFrame(f, ref, pre_opt, noise, cands, stationary);
    // After a gap the wide radius finds few unambiguous matches in repeated crop texture; a pose
    // refined from a handful of them (with the IMU factor) is close enough for the narrow
    // second search, which finds the rest.
    if (inliers >= (after_gap && pre_opt ? tu.gap_refine_inliers : tu.min_inliers)) {
      matched += matchByProjection(f, cands, tu.radius_second_px, f.mp, dist);
      inliers = optimizeFrame(f, ref, pre_opt, noise, cands, stationary);
    }
    const int needed = was_ok ? tu.min_inliers : tu.recover_inliers;
    if (inliers >= needed) {
      if (!was_ok) ctx_.log_line(JsonLine("recovered").add("t_ns", static_cast<std::int64_t>(f.t_ns)));
      state_ = TrackingState::kOk;
    } else if (was_ok && after_gap && pre_opt && gap_s <= tu.imu_bridge_max_s && stereo >= 50) {
      // A camera gap the IMU bridges: the view moved on past the local map's points (a forward
      // camera over the ground sees a few metres ahead), but the IMU's prediction over a short
      // gap is good (5 cm and 5 mrad after 2 s at 0.6 m/s, measured). The frame becomes a
      // keyframe there (refined by its few matches when it has some), its stereo points seed the
      // map ahead, and the map goes on instead of being lost and started again.
      if (inliers < tu.gap_refine_inliers) {
        f.state = predicted;
        std::fill(f.mp.begin(), f.mp.end(), -1);
      }
      ctx_.log_line(JsonLine("gap_bridged").add("t_ns", static_cast<std::int64_t>(f.t_ns)).add("gap_s", gap_s)
                        .add("inliers", inliers));
      state_ = TrackingState::kOk;
      insertKeyframe(f, false);
      keyframe = true;
      inliers = stereo;
    } else {
      // Visual tracking failed: IMU prediction only.
      f.state = predicted;
      std::fill(f.mp.begin(), f.mp.end(), -1);
      if (was_ok) {
        lost_since_ns_ = f.t_ns;
        // The state tracking was lost with (a wrong bias or velocity shows here).
        ctx_.log_line(JsonLine("lost").add("t_ns", static_cast<std::int64_t>(f.t_ns)).add("inliers", inliers)
                          .add("speed_mps", last_.state.v_W.norm()).add("b_a_mps2", last_.state.b_a.norm())
                          .add("b_g_radps", last_.state.b_g.norm()));
      }
      state_ = TrackingState::kImuOnly;
      if (seconds(f.t_ns - lost_since_ns_) > tu.imu_only_max_s && stereo >= 50) {
        startMap(f, recent_imu, true);
        state_ = TrackingState::kOk;
        keyframe = true;
        inliers = ref_kf_points_;
      }
    }
    if (state_ == TrackingState::kOk && !keyframe) {
      bool need = false;
      {
        std::lock_guard<std::mutex> lock(ctx_.mutex);
        need = needKeyframe(f, inliers, stationary, *ctx_.maps.back());
        // Found-ratio counters of the map points.
        Map& m = *ctx_.maps.back();
        for (int id : f.mp)
          if (id >= 0) m.points[id].found++;
        for (const auto& c : cands) m.points[c.id].visible++;
      }
      if (need) {
        insertKeyframe(f, stationary);
        keyframe = true;
      }
    }
  }
  f.seen_uv.clear();
  for (std::size_t i = 0; i < f.mp.size(); ++i)
    if (f.mp[i] >= 0) f.seen_uv[f.mp[i]] = {f.feats.f[i].u, f.feats.f[i].v};
  last_ = std::move(f);
  have_last_ = true;
  ++frame_count_;

  out.state = last_.state;
  out.tracking = state_;
  out.keyframe = keyframe;
  {
    std::lock_guard<std::mutex> lock(ctx_.mutex);
    out.map_id = ctx_.maps.back()->id;
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ctx_.log_line(JsonLine("frame").add("t_ns", static_cast<std::int64_t>(out.t_ns)).add("state", toString(state_))
                    .add("track_ms", ms)
                    .add("extract_ms", std::chrono::duration<double, std::milli>(t_extracted - t0).count())
                    .add("features", last_.feats.f.size()).add("stereo", stereo)
                    .add("matched", matched).add("inliers", inliers).add("keyframe", keyframe)
                    .add("stationary", stationary).add("flow_px", flow));
  return out;
}

}  // namespace furrow::slam::detail
