#include "furrow/slam/system.hpp"

#include <algorithm>
#include <deque>
#include "furrow/slam/loose_fusion.hpp"
#include "furrow/slam/player.hpp"
#include "gnss_fusion.hpp"
#include "local_mapping.hpp"
#include "tracking.hpp"

namespace furrow::slam {

const char* toString(FusionMode m) {
  switch (m) {
    case FusionMode::kVi: return "vi";
    case FusionMode::kLoose: return "loose";
    case FusionMode::kTight: return "tight";
  }
  return "?";
}

FusionMode parseFusionMode(const std::string& s) {
  if (s == "vi") return FusionMode::kVi;
  if (s == "loose") return FusionMode::kLoose;
  if (s == "tight") return FusionMode::kTight;
  throw InvalidInput("unknown fusion mode '" + s + "' (expected vi, loose or tight)");
}

const char* toString(TrackingState s) {
  switch (s) {
    case TrackingState::kWaitingForImu: return "waiting";
    case TrackingState::kOk: return "ok";
    case TrackingState::kImuOnly: return "imu_only";
    case TrackingState::kLost: return "lost";
  }
  return "?";
}

namespace {
constexpr TimeNs kGnssMaxLeadNs = 2'000'000'000;  // GNSS stamp ahead of the IMU/camera clock
}  // namespace

struct System::Impl {
  detail::Context ctx;
  detail::LocalMapper mapper;
  detail::Tracker tracker;
  std::deque<imu::ImuSampled> imu;
  TimeNs last_imu_ns = std::numeric_limits<TimeNs>::min();
  TimeNs last_frame_ns = std::numeric_limits<TimeNs>::min();
  TimeNs last_gnss_ns = std::numeric_limits<TimeNs>::min();
  std::vector<FramePose> frames;
  std::int64_t frames_processed = 0;  // frames.size() unless !options.keep_frames
  // Loose: the online output, each frame through its segment's then-latest T_E_W (frames before
  // the segment's first alignment take that first T_E_W once it exists).
  std::vector<FramePose> loose_online;
  std::vector<std::size_t> loose_unaligned;
  std::int64_t gnss_fixes = 0, gnss_rejected = 0;
  double imu_period_s;
  std::unique_ptr<detail::GnssFusion> tight;
  std::unique_ptr<LooseFusion> loose;

  Impl(const RigConfig& rig, const SystemOptions& o, RunLog* log)
      : ctx(rig, o, log),
        mapper(ctx),
        tracker(
            ctx, [this](int map, int kf) { mapper.enqueue(map, kf); }, [] {}),
        imu_period_s(rig.imu_rate_hz > 0 ? 1.0 / rig.imu_rate_hz : 0.005) {
    if (o.mode == FusionMode::kTight) {
      detail::GnssOptions go;
      go.assoc_max_dt_s = rig.gnss_assoc_max_dt_s;
      go.alignment.model = rig.gnss_align_se3 ? gnss::AlignmentModel::kSe3 : gnss::AlignmentModel::kPositionYaw;
      go.alignment.min_horizontal_spread_m = rig.gnss_align_min_spread_m;
      go.alignment.max_yaw_std_deg = rig.gnss_align_max_yaw_std_deg;
      go.bias_state = rig.gnss_bias_state;
      go.bias_sigma_h_m = rig.gnss_bias_sigma_h_m;
      go.bias_sigma_v_m = rig.gnss_bias_sigma_v_m;
      go.bias_tau_s = rig.gnss_bias_tau_s;
      go.adapt_covariance = rig.gnss_adapt_covariance;
      go.realign_growth = rig.gnss_realign_growth;
      go.anchor_prior = rig.gnss_anchor_prior;
      go.drift_h_m = rig.gnss_drift_h_m;
      go.drift_v_m = rig.gnss_drift_v_m;
      go.drift_yaw_rad = rig.gnss_drift_yaw_rad;
      go.drift_tilt_rad = rig.gnss_drift_tilt_rad;
      go.drift_scale = rig.gnss_drift_scale;
      tight = std::make_unique<detail::GnssFusion>(ctx, go);
      mapper.setFactorSource(tight.get());
      mapper.on_keyframe = [this](detail::Map& m, int kf) { tight->onKeyframe(m, kf); };
    } else if (o.mode == FusionMode::kLoose) {
      LooseFusionOptions lo;
      lo.t_B_A_m = rig.lever_arm_m;
      loose = std::make_unique<LooseFusion>(lo);
    }
    mapper.start();
  }

  // Samples covering [t0, t1] for the preintegration: the last sample at or before t0, every
  // sample inside, and the first after t1; ends missing (the IMU has not caught up, or a gap)
  // are held at the nearest measurement.
  std::vector<imu::ImuSampled> window(TimeNs t0, TimeNs t1) const {
    std::vector<imu::ImuSampled> out;
    if (imu.empty()) return out;
    auto it = std::upper_bound(imu.begin(), imu.end(), t0, [](TimeNs t, const imu::ImuSampled& s) { return t < s.t_ns; });
    if (it != imu.begin()) --it;
    if (it->t_ns > t0) out.push_back({t0, it->gyro, it->accel});
    for (; it != imu.end() && it->t_ns < t1; ++it) out.push_back(*it);
    if (it != imu.end()) {
      out.push_back(*it);
    } else {
      const auto& b = out.empty() ? imu.back() : out.back();
      out.push_back({t1, b.gyro, b.accel});
    }
    return out;
  }
};

System::System(const RigConfig& rig, const SystemOptions& options, RunLog* log)
    : impl_(std::make_unique<Impl>(rig, options, log)) {
  impl_->ctx.log_line(JsonLine("start").add("mode", toString(options.mode)).add("deterministic", options.deterministic)
                          .add("config", rig.source.string()));
}

System::~System() { impl_->mapper.stop(); }

void System::add(const SensorEvent& e) {
  std::visit(
      [this](const auto& x) {
        using E = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<E, imu::ImuSampled>) addImu(x);
        else if constexpr (std::is_same_v<E, StereoImages>) addStereo(x);
        else if constexpr (std::is_same_v<E, gnss::Fix>) addGnss(x);
        else impl_->ctx.log_line(JsonLine("source_problem").add("t_ns", static_cast<std::int64_t>(x.t_ns)).add("what", x.message));
      },
      e);
}

void System::addImu(const imu::ImuSampled& s) {
  Impl& I = *impl_;
  if (!s.allFinite() || s.t_ns <= I.last_imu_ns) {
    I.ctx.log_line(JsonLine("imu_rejected").add("t_ns", static_cast<std::int64_t>(s.t_ns))
                       .add("why", s.allFinite() ? "time not increasing" : "non-finite"));
    return;
  }
  if (I.last_imu_ns != std::numeric_limits<TimeNs>::min() &&
      static_cast<double>(s.t_ns - I.last_imu_ns) * 1e-9 > 5 * I.imu_period_s)
    I.ctx.log_line(JsonLine("imu_gap").add("t_ns", static_cast<std::int64_t>(s.t_ns))
                       .add("gap_s", static_cast<double>(s.t_ns - I.last_imu_ns) * 1e-9));
  I.last_imu_ns = s.t_ns;
  I.imu.push_back(s);
  // Keep 2 s behind the last frame.
  while (I.imu.size() > 2 && I.last_frame_ns != std::numeric_limits<TimeNs>::min() &&
         I.imu[1].t_ns < I.last_frame_ns - 2'000'000'000) I.imu.pop_front();
  while (I.imu.size() > 100000) I.imu.pop_front();
}

FramePose System::addStereo(const StereoImages& stamped) {
  Impl& I = *impl_;
  StereoImages images = stamped;
  images.t_ns -= I.ctx.rig.cam_time_offset_ns;
  if (images.t_ns <= I.last_frame_ns) {
    I.ctx.log_line(JsonLine("frame_rejected").add("t_ns", static_cast<std::int64_t>(images.t_ns)).add("why", "time not increasing"));
    return I.frames.empty() ? FramePose{} : I.frames.back();
  }
  if (images.left.empty() || images.right.empty() || images.left.type() != CV_8UC1 || images.right.type() != CV_8UC1 ||
      images.left.size() != images.right.size() || images.left.cols != I.ctx.rig.width || images.left.rows != I.ctx.rig.height) {
    I.ctx.log_line(JsonLine("frame_rejected").add("t_ns", static_cast<std::int64_t>(images.t_ns))
                       .add("why", "images empty, not 8-bit grey, or not of the configured size"));
    return I.frames.empty() ? FramePose{} : I.frames.back();
  }
  std::vector<imu::ImuSampled> samples, recent;
  if (I.tracker.hasFrame()) samples = I.window(I.tracker.lastFrameTime(), images.t_ns);
  for (const auto& s : I.imu)
    if (s.t_ns <= images.t_ns && s.t_ns >= images.t_ns - 500'000'000) recent.push_back(s);
  if (I.tracker.hasFrame() && samples.size() < 2) samples = {};
  FramePose out;
  if (I.tracker.hasFrame() && samples.empty()) {
    out = I.frames.back();  // no IMU at all yet: cannot happen after a first tracked frame
  } else {
    out = I.tracker.track(images, samples, recent);
  }
  I.last_frame_ns = images.t_ns;
  if (out.tracking == TrackingState::kWaitingForImu) return out;
  if (out.keyframe && I.ctx.options.deterministic) I.mapper.waitIdle();
  if (!I.ctx.options.keep_frames && !I.loose) I.frames.clear();  // capacity kept: no allocation
  I.frames.push_back(out);
  ++I.frames_processed;
  if (I.loose) {
    FramePose p = out;
    if (const auto T_E_B = I.loose->addOdometry(out.t_ns, out.state.T_W_B, out.map_id)) {
      const SE3d T_E_W = *T_E_B * out.state.T_W_B.inverse();
      auto to_E = [&](FramePose& f) {
        f.state.T_W_B = T_E_W * f.state.T_W_B;
        f.state.v_W = T_E_W.so3() * f.state.v_W;
      };
      to_E(p);
      for (std::size_t i : I.loose_unaligned)
        if (I.loose_online[i].map_id == out.map_id) to_E(I.loose_online[i]);
      I.loose_unaligned.clear();
    } else {
      if (!I.loose_unaligned.empty() && I.loose_online[I.loose_unaligned.back()].map_id != out.map_id)
        I.loose_unaligned.clear();  // a segment that never aligned stays in its own W
      I.loose_unaligned.push_back(I.loose_online.size());
    }
    I.loose_online.push_back(p);
  }
  if (on_frame) on_frame(out);
  return out;
}

void System::addGnss(const gnss::Fix& stamped) {
  Impl& I = *impl_;
  gnss::Fix fix = stamped;
  fix.t_ns -= I.ctx.rig.gnss_time_offset_ns;
  ++I.gnss_fixes;
  auto refuse = [&](const char* why) {
    ++I.gnss_rejected;
    I.ctx.log_line(JsonLine("gnss_rejected").add("t_ns", static_cast<std::int64_t>(fix.t_ns)).add("why", why));
  };
  if (fix.t_ns < I.last_gnss_ns) return refuse("time going backwards");
  // A stamp far ahead of the IMU clock is a receiver time error; taken, it would make every
  // later (correct) fix look like time going backwards and end GNSS for the run.
  const TimeNs newest = std::max(I.last_imu_ns, I.last_frame_ns);
  if (newest != std::numeric_limits<TimeNs>::min() && fix.t_ns > newest + kGnssMaxLeadNs)
    return refuse("stamp more than 2 s ahead of the IMU and camera");
  I.last_gnss_ns = fix.t_ns;
  std::string why;
  if (I.tight) {
    if (!I.tight->addFix(fix, why)) refuse(why.c_str());
  } else if (I.loose) {
    const FixStatus st = I.loose->addFix(fix);
    if (st != FixStatus::kAccepted) refuse(toString(st));
  }
}

void System::finish() {
  impl_->mapper.waitIdle();
  if (impl_->loose) impl_->loose->optimize();
  const Stats s = stats();
  JsonLine line("system_summary");
  impl_->ctx.log_line(addSummary(line, s));
}

std::optional<System::GeoReference> System::geoReference() const {
  Impl& I = *impl_;
  int n_maps = 0;
  {
    std::lock_guard<std::mutex> lock(I.ctx.mutex);
    n_maps = static_cast<int>(I.ctx.maps.size());
  }
  if (I.tight) {
    for (int id = n_maps - 1; id >= 0; --id) {
      if (const auto g = I.tight->geoFrame(id)) {
        // A0 coordinates: p_A0 = R_A0_W (p_W - p_W_A0), the antenna origin at the ENU anchor.
        GeoReference r;
        r.map_id = id;
        r.lat_deg = g->anchor.lat_deg, r.lon_deg = g->anchor.lon_deg, r.h_m = g->anchor.h_m;
        r.T_E_W = SE3d(g->R_A0_W, -(g->R_A0_W * g->p_W_A0));
        return r;
      }
    }
  } else if (I.loose && I.loose->enu().anchored()) {
    for (int id = n_maps - 1; id >= 0; --id) {
      if (const auto T = I.loose->T_E_W(id)) {
        GeoReference r;
        r.map_id = id;
        const auto& a = I.loose->enu().anchor();
        r.lat_deg = a.lat_deg, r.lon_deg = a.lon_deg, r.h_m = a.h_m;
        r.T_E_W = *T;
        return r;
      }
    }
  }
  return std::nullopt;
}

const std::vector<FramePose>& System::frames() const { return impl_->frames; }

std::vector<FramePose> System::keyframes() const {
  std::vector<FramePose> out;
  std::lock_guard<std::mutex> lock(impl_->ctx.mutex);
  for (const auto& m : impl_->ctx.maps)
    for (const auto& k : m->kfs) {
      FramePose p;
      p.t_ns = k.t_ns;
      p.state = k.state;
      p.map_id = m->id;
      p.tracking = TrackingState::kOk;
      p.keyframe = true;
      out.push_back(p);
    }
  std::stable_sort(out.begin(), out.end(), [](const FramePose& a, const FramePose& b) { return a.t_ns < b.t_ns; });
  return out;
}

std::vector<FramePose> System::trajectory() const {
  if (!impl_->loose) return impl_->frames;
  return impl_->loose_online;
}

std::vector<FramePose> System::smoothedTrajectory() const {
  if (!impl_->loose) return keyframes();
  // Loose: the pose graph's smoothed poses (one per frame, in time order), in its ENU frame.
  std::vector<FramePose> out = impl_->frames;
  const std::vector<FusedPose> fused = impl_->loose->trajectory();
  std::size_t j = 0;
  for (auto& p : out) {
    while (j < fused.size() && fused[j].t_ns < p.t_ns) ++j;
    if (j < fused.size() && fused[j].t_ns == p.t_ns) {
      const SE3d T_E_W = fused[j].T_E_B * p.state.T_W_B.inverse();
      p.state.T_W_B = fused[j].T_E_B;
      p.state.v_W = T_E_W.so3() * p.state.v_W;
    }
  }
  return out;
}

System::Stats System::stats() const {
  Stats s;
  s.frames = impl_->frames_processed;
  s.gnss_fixes = impl_->gnss_fixes;
  s.gnss_rejected = impl_->gnss_rejected;
  if (impl_->tight) {
    const auto g = impl_->tight->stats();
    s.gnss_attached = g.attached;
    s.gnss_unattached = g.no_keyframe + g.before_init;
    s.gnss_factor_uses = g.used;
    s.gnss_gated = g.gated;
  } else if (impl_->loose) {
    const auto g = impl_->loose->stats();
    s.gnss_attached = g.fixes_associated;
    s.gnss_unattached = g.rejected_no_pose;
  }
  std::lock_guard<std::mutex> lock(impl_->ctx.mutex);
  for (const auto& m : impl_->ctx.maps) {
    s.keyframes += static_cast<std::int64_t>(m->kfs.size());
    s.map_points += m->live_points;
    s.points_created += m->points_created;
    s.point_slots += static_cast<std::int64_t>(m->points.size());
    s.keyframes_with_features += static_cast<std::int64_t>(m->kfs.size()) - m->slim_upto;
    s.keyframes_with_preintegration += m->with_pre;
    s.imu_initialised = m->imu_stage > 0;
  }
  s.resets = impl_->ctx.maps.empty() ? 0 : static_cast<std::int64_t>(impl_->ctx.maps.size()) - 1;
  return s;
}

}  // namespace furrow::slam
