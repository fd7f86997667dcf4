#include "furrow/live/live_runtime.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <exception>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>

#include "furrow/common/error.hpp"
#include "furrow/drivers/camera/frames.hpp"
#include "furrow/drivers/camera/v4l2_camera.hpp"
#include "furrow/drivers/gnss/receiver.hpp"
#include "furrow/drivers/imu/linux_transport.hpp"
#include "furrow/drivers/imu/mpu9250.hpp"
#include "furrow/drivers/imu/mpu9250_emulator.hpp"
#include "furrow/drivers/io/serial_port.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/live/error_backoff.hpp"
#include "furrow/live/hil.hpp"
#include "furrow/live/navigator.hpp"
#include "furrow/live/slam_worker.hpp"
#include "furrow/live/nmea_publisher.hpp"
#include "furrow/slam/run_log.hpp"
#include "tty.hpp"

namespace furrow::live {
namespace fs = std::filesystem;
using drivers::io::monotonicNowNs;

namespace {

/// Left and right frames within this of each other make a stereo pair [ns].
constexpr TimeNs kMaxPairDtNs = 2'000'000;
/// How long the camera reader waits for a frame of one device before checking for shutdown [ms].
constexpr int kFrameWaitMs = 200;

struct StereoItem {
  slam::StereoImages images;
  TimeNs delivered_ns = 0;  ///< when the reader had the pair [ns]
};

/// HIL fault: a frame source that swallows the frames stamped in [from_ns, to_ns) [ns]
/// (CLOCK_MONOTONIC), as a camera that delivers nothing for a while; owns the source it wraps.
class DropWindowSource final : public drivers::camera::FrameSource {
 public:
  DropWindowSource(std::unique_ptr<drivers::camera::FrameSource> src, TimeNs from_ns, TimeNs to_ns,
                   std::atomic<std::uint64_t>* dropped)
      : src_(std::move(src)), from_(from_ns), to_(to_ns), dropped_(dropped) {}
  std::optional<drivers::camera::RawFrame> next(int timeout_ms) override {
    auto f = src_->next(timeout_ms);
    if (f && f->t_ns >= from_ && f->t_ns < to_) {
      ++*dropped_;
      return std::nullopt;
    }
    return f;
  }

 private:
  std::unique_ptr<drivers::camera::FrameSource> src_;
  TimeNs from_, to_;
  std::atomic<std::uint64_t>* dropped_;
};

/// A text output written and flushed line by line; throws furrow::Error when it cannot.
class LineFile {
 public:
  // "e": O_CLOEXEC, so that a child process does not inherit the descriptor.
  explicit LineFile(const fs::path& p) : path_(p), f_(std::fopen(p.c_str(), "we")) {
    if (!f_) throw Error("cannot write " + p.string());
  }
  ~LineFile() { close(); }
  void write(const std::string& s) {
    if (!f_) return;
    if (std::fputs(s.c_str(), f_) < 0 || std::fflush(f_) != 0) throw Error("write failed: " + path_.string());
  }
  bool close() {
    if (!f_) return true;
    const bool ok = std::fflush(f_) == 0 && std::ferror(f_) == 0;
    std::fclose(f_);
    f_ = nullptr;
    return ok;
  }

 private:
  fs::path path_;
  std::FILE* f_;
};

/// Where the NMEA stream goes besides published.nmea: a new pty (we hold the master side), a
/// serial device (raw, at `baud` [bit/s]) or a file. Writes never block; bytes the consumer
/// does not take are counted. Throws furrow::Error naming the device when it cannot be set up.
class NmeaSink {
 public:
  NmeaSink(const std::string& spec, int baud) {
    if (spec.empty()) return;
    if (spec == "pty") {
      detail::RawPty pty = detail::openRawPty();
      fd_ = pty.master_fd;
      pty_path_ = std::move(pty.slave_path);
      return;
    }
    fd_ = ::open(spec.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_NOCTTY | O_NONBLOCK | O_CLOEXEC, 0644);
    if (fd_ < 0) throw Error("publish.nmea " + spec + ": " + std::strerror(errno));
    if (isatty(fd_)) {
      try {
        detail::setRawTty(fd_, "publish.nmea " + spec, baud);
      } catch (...) {
        ::close(fd_);
        throw;
      }
    }
  }
  ~NmeaSink() {
    if (fd_ >= 0) ::close(fd_);
  }
  /// Sentences are never cut: the rest of a partly written one is kept and sent first next
  /// time; while it cannot go, new sentences are dropped whole (counted).
  void write(const std::string& s) {
    if (fd_ < 0) return;
    if (!tail_.empty()) {
      const ssize_t w = ::write(fd_, tail_.data(), tail_.size());
      if (w > 0) tail_.erase(0, static_cast<std::size_t>(w));
      if (!tail_.empty()) {
        dropped_bytes_ += s.size();
        return;
      }
    }
    const ssize_t w = ::write(fd_, s.data(), s.size());
    const std::size_t done = static_cast<std::size_t>(std::max<ssize_t>(w, 0));
    if (done == 0) dropped_bytes_ += s.size();
    else if (done < s.size()) tail_ = s.substr(done);
  }
  const std::string& ptyPath() const { return pty_path_; }
  std::uint64_t droppedBytes() const { return dropped_bytes_; }

 private:
  int fd_ = -1;
  std::string pty_path_, tail_;
  std::uint64_t dropped_bytes_ = 0;
};

/// The MPU-9250 full scales of the config's values (validated there: 250/500/1000/2000 deg/s,
/// 2/4/8/16 g).
drivers::imu::GyroRange gyroRange(int dps) {
  using G = drivers::imu::GyroRange;
  return dps == 250 ? G::k250dps : dps == 500 ? G::k500dps : dps == 1000 ? G::k1000dps : G::k2000dps;
}
drivers::imu::AccelRange accelRange(int g) {
  using A = drivers::imu::AccelRange;
  return g == 2 ? A::k2g : g == 4 ? A::k4g : g == 8 ? A::k8g : A::k16g;
}

const char* trackingName(slam::TrackingState s) {
  switch (s) {
    case slam::TrackingState::kWaitingForImu: return "waiting_for_imu";
    case slam::TrackingState::kOk: return "ok";
    case slam::TrackingState::kImuOnly: return "imu_only";
    case slam::TrackingState::kLost: return "lost";
  }
  return "?";
}

int ggaCode(gnss::FixQuality q) {
  switch (q) {
    case gnss::FixQuality::kDgps: return 2;
    case gnss::FixQuality::kRtkFixed: return 4;
    case gnss::FixQuality::kRtkFloat: return 5;
    default: return 1;
  }
}

std::string num(double v, int d) {
  if (!std::isfinite(v)) return "null";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", d, v);
  return b;
}

std::string tumLine(TimeNs t_ns, const SE3d& T) {
  const auto q = T.so3().quaternion();
  char b[256];
  std::snprintf(b, sizeof b, "%" PRId64 ".%09" PRId64 " %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t_ns / 1'000'000'000,
                t_ns % 1'000'000'000, T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(),
                q.w());
  return b;
}

std::string queueJson(const QueueStats& s) {
  return "{\"pushed\":" + std::to_string(s.pushed) + ",\"popped\":" + std::to_string(s.popped) + ",\"dropped\":" +
         std::to_string(s.dropped) + ",\"high_water\":" + std::to_string(s.high_water) + ",\"capacity\":" +
         std::to_string(s.capacity) + "}";
}

/// A reader's arrival rate over the health periods, from its queue's `pushed` counter: items
/// count when the reader queued them, not when the live loop took them, so that a backlog
/// taken late (after a long SLAM step, or by the drain at shutdown) is no burst.
struct RateMeter {
  std::uint64_t at_last = 0, at_prev = 0;  // `pushed` at the last two period ends
  TimeNs t_last = 0, t_prev = 0;           // the last two period ends [ns]
  TimeNs last_event_ns = 0;                // the last item's driver stamp or arrival [ns]
  explicit RateMeter(TimeNs start) : t_last(start), t_prev(start) {}
  void add(TimeNs arrived_ns) { last_event_ns = arrived_ns; }
  /// An item stamped by its driver at `stamp_ns` (CLOCK_MONOTONIC, [ns]) and taken at `now_ns`:
  /// the stamp counts (a backlog taken late is no fresh data), a stamp in the future is taken
  /// as `now_ns`, and the time never goes back.
  void addStamped(TimeNs stamp_ns, TimeNs now_ns) { add(std::max(last_event_ns, std::min(stamp_ns, now_ns))); }
  /// Items per second [Hz] over the period that ends at `t_ns` [ns] with `pushed` items queued
  /// so far. A period shorter than `min_ns` [ns] (the last one, cut short by the shutdown) is
  /// counted together with the one before it.
  double rate(std::uint64_t pushed, TimeNs t_ns, TimeNs min_ns) {
    const bool join = t_ns - t_last < min_ns && t_prev < t_last;
    const std::uint64_t from = join ? at_prev : at_last;
    const TimeNs t0 = join ? t_prev : t_last;
    at_prev = at_last, t_prev = t_last;
    at_last = pushed, t_last = t_ns;
    return t_ns > t0 ? static_cast<double>(pushed - from) / (static_cast<double>(t_ns - t0) * 1e-9) : 0.0;
  }
  double silent(TimeNs now, TimeNs start) const {
    return static_cast<double>(now - (last_event_ns ? last_event_ns : start)) * 1e-9;
  }
};

}  // namespace

std::string reportJson(const RunReport& r) {
  return "{\"event\":\"summary\",\"imu_samples\":" + std::to_string(r.imu_samples) + ",\"gnss_fixes\":" +
         std::to_string(r.gnss_fixes) + ",\"stereo_frames\":" + std::to_string(r.stereo_frames) +
         ",\"frames_without_imu\":" + std::to_string(r.frames_without_imu) + ",\"poses_published\":" +
         std::to_string(r.poses_published) + ",\"nmea_epochs\":" + std::to_string(r.nmea_epochs) + ",\"geo_poses\":" + std::to_string(r.geo_poses) +
         ",\"nav_published\":" + std::to_string(r.nav_published) + ",\"nav\":{\"frames_reset\":" +
         std::to_string(r.nav.frames_reset) + ",\"frames_ignored\":" + std::to_string(r.nav.frames_ignored) +
         ",\"fixes_applied\":" + std::to_string(r.nav.fixes_applied) + ",\"fixes_gated\":" +
         std::to_string(r.nav.fixes_gated) + ",\"fixes_ignored\":" + std::to_string(r.nav.fixes_ignored) +
         ",\"maps_adopted\":" + std::to_string(r.nav.maps_adopted) + ",\"imu_dropped\":" +
         std::to_string(r.nav.imu_dropped) + "}" + ",\"nmea_sentences\":" +
         std::to_string(r.nmea_sentences) + ",\"nmea_dropped_bytes\":" + std::to_string(r.nmea_dropped_bytes) + ",\"camera_errors\":" + std::to_string(r.camera_errors) + ",\"udp_sent\":" + std::to_string(r.udp_sent) + ",\"udp_failed\":" +
         std::to_string(r.udp_failed) + ",\"queues\":{\"imu\":" + queueJson(r.imu_queue) + ",\"gnss\":" +
         queueJson(r.gnss_queue) + ",\"stereo\":" + queueJson(r.stereo_queue) + ",\"slam\":" + queueJson(r.slam_queue) +
         "},\"slam_outputs_lost\":" + std::to_string(r.slam_outputs_lost) + ",\"latency_ms\":" +
         percentilesJson(r.latency_ms) + ",\"nav_lag_ms\":" + percentilesJson(r.nav_lag_ms) + ",\"imu_driver\":{\"samples\":" +
         std::to_string(r.imu_driver.samples) + ",\"edges\":" + std::to_string(r.imu_driver.edges) + ",\"lost_edges\":" +
         std::to_string(r.imu_driver.lost_edges) + ",\"fifo_overflows\":" + std::to_string(r.imu_driver.fifo_overflows) +
         ",\"bus_errors\":" + std::to_string(r.imu_driver.bus_errors) + ",\"reinits\":" +
         std::to_string(r.imu_driver.reinits) + "},\"gnss_epochs\":" + std::to_string(r.gnss_epochs) +
         ",\"gnss_checksum_failures\":" + std::to_string(r.gnss_checksum_failures) + ",\"hil_gnss_epochs_written\":" +
         std::to_string(r.hil_gnss_epochs_written) + ",\"hil_gnss_hangups\":" + std::to_string(r.hil_gnss_hangups) +
         ",\"hil_camera_frames_dropped\":" + std::to_string(r.hil_camera_frames_dropped) +
         ",\"gnss_serial\":{\"opens\":" + std::to_string(r.gnss_serial.opens) + ",\"disconnects\":" +
         std::to_string(r.gnss_serial.disconnects) + ",\"failed_opens\":" + std::to_string(r.gnss_serial.failed_opens) +
         "}" + ",\"slam_frames\":" + std::to_string(r.slam.frames) +
         ",\"slam_keyframes\":" + std::to_string(r.slam.keyframes) + ",\"slam_gnss_attached\":" +
         std::to_string(r.slam.gnss_attached) + ",\"stopped_by_signal\":" + (r.stopped_by_signal ? "true" : "false") +
         ",\"clean_shutdown\":" + (r.clean_shutdown ? "true" : "false") + ",\"wall_s\":" + num(r.wall_s, 3) +
         ",\"record\":" + (r.recording ? recorderStatsJson(r.record) : std::string("null")) + "}";
}

RunReport runLive(const RunOptions& o) {
  const RobotConfig& rc = o.robot;
  RunReport report;
  const TimeNs t_start = monotonicNowNs();

  // ---- configuration --------------------------------------------------------------------
  slam::RigConfig rig;
  if (o.hil_dir) {
    const fs::path f = *o.hil_dir / "furrow.yaml";
    if (!fs::is_regular_file(f)) throw InvalidInput("--hil " + o.hil_dir->string() + ": no furrow.yaml (not a furrow-sim sequence)");
    for (const char* need : {"gnss.nmea", "mav0/imu0/data.csv", "mav0/cam0/data.csv", "mav0/cam1/data.csv"})
      if (!fs::is_regular_file(*o.hil_dir / need)) throw InvalidInput("--hil " + o.hil_dir->string() + ": missing " + need);
    rig = slam::loadRigConfig(f);
  } else {
    if (!rc.rig) throw InvalidInput(rc.source.string() + ": key 'rig' is needed for live devices");
    rig = slam::loadRigConfig(*rc.rig);
  }
  if (o.rig_tweak) o.rig_tweak(rig);
  // Fix times are put on the monotonic clock here (from UTC, or minus gnss.latency_ms): the
  // rig's Clock.gnss_offset_ns would subtract a latency a second time in System::addGnss.
  if (rig.gnss_time_offset_ns != 0)
    throw InvalidInput("furrow-run: the rig " + rig.source.string() +
                       " sets Clock.gnss_offset_ns; live, the GNSS latency is the robot config's gnss.latency_ms");
  if (!rig.rectified()) throw InvalidInput("furrow-run: the rig " + rig.source.string() + " is not rectified (not supported live yet)");
  const slam::FusionMode mode = slam::parseFusionMode(rc.mode);

  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (!fs::is_directory(o.out)) throw Error("--out " + o.out.string() + ": cannot create the folder");
  LineFile traj(o.out / "trajectory.tum"), nmea_log(o.out / "published.nmea"), health_log(o.out / "health.jsonl");
  traj.write("# t[s] x y z qx qy qz qw  (body = IMU pose T_W_B, as published)\n");
  LineFile nav_traj(o.out / "nav.tum");
  nav_traj.write("# t[s] x y z qx qy qz qw  (the navigator's body pose T_W_B at each NMEA epoch)\n");
  slam::RunLog log(o.out / "run.jsonl");
  NmeaSink nmea_sink(rc.publish.nmea, rc.publish.nmea_baud);
  if (!nmea_sink.ptyPath().empty()) {
    report.nmea_pty = nmea_sink.ptyPath();
    LineFile f(o.out / "nmea_pty");
    f.write(nmea_sink.ptyPath() + "\n");
  }
  std::unique_ptr<UdpPublisher> udp;
  if (rc.publish.udp_port > 0) udp = std::make_unique<UdpPublisher>(rc.publish.udp_address, rc.publish.udp_port);
  NmeaOptions nmea_opt;
  nmea_opt.talker = rc.publish.nmea_talker;
  nmea_opt.geoid_sep_m = rc.publish.geoid_sep_m;

  // ---- devices ----------------------------------------------------------------------------
  BoundedQueue<drivers::imu::ImuSample> imu_q(static_cast<std::size_t>(rc.queue.imu));
  BoundedQueue<drivers::gnss::Solution> gnss_q(static_cast<std::size_t>(rc.queue.gnss));
  BoundedQueue<StereoItem> stereo_q(static_cast<std::size_t>(rc.queue.stereo));
  std::atomic<bool> quit{false}, imu_done{false}, cam_done{false};
  std::atomic<std::uint64_t> camera_errors{0}, camera_frames_dropped{0};
  std::string gnss_device = rc.gnss.device;
  std::unique_ptr<NmeaPtyPlayer> nmea_player;
  std::unique_ptr<drivers::imu::Mpu9250Emulator> emulator;
  std::unique_ptr<drivers::imu::RegisterBus> bus_owned;
  std::unique_ptr<drivers::imu::EdgeSource> edges_owned;
  std::unique_ptr<drivers::camera::FrameSource> left_src, right_src;
  PngFrameSource *left_png = nullptr, *right_png = nullptr;
  drivers::imu::Mpu9250Config imu_cfg;
  imu_cfg.rate_hz = rc.imu.rate_hz;
  imu_cfg.gyro_range = gyroRange(rc.imu.gyro_dps);
  imu_cfg.accel_range = accelRange(rc.imu.accel_g);
  const TimeNs gnss_latency_ns = static_cast<TimeNs>(rc.gnss.latency_ms * 1e6);
  TimeNs end_mono = o.duration_s > 0 ? t_start + static_cast<TimeNs>(o.duration_s * 1e9) : std::numeric_limits<TimeNs>::max();
  std::optional<HilClock> hil_clock;
  if (o.hil_dir) {
    const fs::path& d = *o.hil_dir;
    slam::AslOptions ao;
    ao.load_ground_truth = false;
    ao.max_pair_dt_ns = kMaxPairDtNs;  // the sequence's pairs are those the live pairer would make
    const slam::AslDataset seq = slam::loadAslDataset(d, ao);
    HilClock clock;
    clock.seq0_ns = sequenceStartNs(seq);
    clock.mono0_ns = t_start + static_cast<TimeNs>(rc.hil.start_delay_s * 1e9);
    hil_clock = clock;
    const TimeNs to_seq = o.duration_s > 0 ? clock.toSeq(end_mono) : std::numeric_limits<TimeNs>::max();
    nmea_player = std::make_unique<NmeaPtyPlayer>(loadNmeaEpochs(d / "gnss.nmea", clock.seq0_ns), clock,
                                                  static_cast<TimeNs>(rc.hil.gnss_latency_ms * 1e6), rc.gnss.baud);
    gnss_device = nmea_player->slavePath();
    emulator = std::make_unique<drivers::imu::Mpu9250Emulator>(drivers::imu::Mpu9250Emulator::ClockMode::kMonotonic);
    emulator->record_sample_times = false;
    emulator->setPlayback(loadImuPlayback(seq, clock, clock.seq0_ns, to_seq));
    if (o.hil_imu_tweak) o.hil_imu_tweak(*emulator);
    // the chip's rate is the sequence's (the playback's stamps define the instants)
    if (rig.imu_rate_hz > 0) imu_cfg.rate_hz = std::clamp(rig.imu_rate_hz, 4.0, 1000.0);
    auto l = std::make_unique<PngFrameSource>(seq, PngFrameSource::Camera::kLeft, clock, clock.seq0_ns, to_seq);
    auto r = std::make_unique<PngFrameSource>(seq, PngFrameSource::Camera::kRight, clock, clock.seq0_ns, to_seq);
    left_png = l.get(), right_png = r.get();
    left_src = std::move(l), right_src = std::move(r);
    const HilFaults& hf = o.hil_faults;
    auto atMono = [&](double s) { return clock.toMono(clock.seq0_ns + static_cast<TimeNs>(s * 1e9)); };
    if (hf.camera_drop_s) {  // both eyes (the PNG sources stay alive inside: still watched for the end)
      const TimeNs a = atMono(hf.camera_drop_s->first), b = atMono(hf.camera_drop_s->first + hf.camera_drop_s->second);
      left_src = std::make_unique<DropWindowSource>(std::move(left_src), a, b, &camera_frames_dropped);
      right_src = std::make_unique<DropWindowSource>(std::move(right_src), a, b, &camera_frames_dropped);
    }
    if (hf.i2c_errors) {
      emulator->fail_burst_at_ns = atMono(hf.i2c_errors->first);
      emulator->fail_burst = hf.i2c_errors->second;
    }
    if (hf.gnss_hangup_s)
      nmea_player->scheduleHangup(clock.seq0_ns + static_cast<TimeNs>(hf.gnss_hangup_s->first * 1e9),
                                  static_cast<TimeNs>(hf.gnss_hangup_s->second * 1e9));
    if (o.hil_camera_wrap) {
      // The wrapper owns (or drops) the PNG source from here: it is not watched for the end.
      left_src = o.hil_camera_wrap(std::move(left_src));
      left_png = right_png = nullptr;
    }
    nmea_player->start(clock.seq0_ns, to_seq);
  } else {
    bus_owned = std::make_unique<drivers::imu::LinuxI2cBus>(rc.imu.i2c, static_cast<std::uint8_t>(rc.imu.address));
    edges_owned = std::make_unique<drivers::imu::GpioEdgeSource>(rc.imu.gpio);
    drivers::camera::V4l2Config vc;
    vc.device = rc.camera.left;
    vc.width = rc.camera.sbs ? 2 * rc.camera.width : rc.camera.width;
    vc.height = rc.camera.height;
    vc.fps = rc.camera.fps;
    left_src = std::make_unique<drivers::camera::V4l2Camera>(vc);
    if (!rc.camera.sbs) {
      vc.device = rc.camera.right;
      right_src = std::make_unique<drivers::camera::V4l2Camera>(vc);
    }
  }
  drivers::imu::RegisterBus& bus = emulator ? static_cast<drivers::imu::RegisterBus&>(*emulator) : *bus_owned;
  drivers::imu::EdgeSource& edges = emulator ? static_cast<drivers::imu::EdgeSource&>(*emulator) : *edges_owned;

  std::mutex stats_m;
  drivers::imu::Mpu9250Stats imu_stats;
  drivers::gnss::LexerStats lexer_stats;
  drivers::gnss::AssemblerStats asm_stats;
  drivers::io::SerialStats gnss_serial;
  std::string imu_error;

  slam::SystemOptions sopt;
  sopt.mode = mode;
  // default false: the mapper's BA yields to new keyframes, as on the robot
  sopt.deterministic = o.deterministic;
  sopt.keep_frames = false;  // streamed to trajectory.tum frame by frame (on_frame)
  slam::System slam(rig, sopt, &log);
  // The SLAM runs on its own thread (slam_worker.hpp); this one serves the navigator and the
  // outputs while a frame is tracked. Declared after `slam`: joined before it goes.
  SlamWorker::Options wopt;
  wopt.capacity = static_cast<std::size_t>(rc.queue.imu + rc.queue.gnss);
  wopt.deterministic = o.deterministic;
  wopt.geo = mode != slam::FusionMode::kVi;
  SlamWorker worker(slam, wopt);

  // ---- recording (before the readers start: a folder that cannot be written fails the start)
  std::unique_ptr<Recorder> recorder;
  if (o.record_dir) {
    RecorderOptions ro;
    ro.time_base = hil_clock ? "sequence" : "monotonic";
    recorder = std::make_unique<Recorder>(*o.record_dir, rig, ro, &log);
    recorder->start();
    log.write(slam::JsonLine("record").add("dir", o.record_dir->string()).add("time_base", ro.time_base));
  }
  // a fed stamp [ns] on the recording's time base (HIL: the sequence's, as trajectory.tum)
  auto recT = [&](TimeNs t_ns) { return hil_clock ? hil_clock->toSeq(t_ns) : t_ns; };

  // ---- reader threads ---------------------------------------------------------------------
  std::thread gnss_thread, imu_thread, cam_thread;
  // Whatever ends this function (normal end or an exception), the readers are told to stop and
  // are joined before the queues and devices they use go away.
  // The queues stay open until then (a push never blocks), so that what a reader delivers
  // before it stops (the GNSS receiver's last epoch, the IMU's last FIFO read) is still queued
  // and drained into the SLAM at shutdown.
  struct Joiner {
    std::atomic<bool>& quit;
    NmeaPtyPlayer* player;
    std::thread *a, *b, *c;
    void operator()() {
      quit = true;
      if (player) player->stop();
      for (std::thread* t : {a, b, c})
        if (t->joinable()) t->join();
    }
    ~Joiner() { (*this)(); }
  } joiner{quit, nmea_player.get(), &gnss_thread, &imu_thread, &cam_thread};
  // A reader that throws (a log write failing, a device error outside the retry paths) must not
  // take the process down through std::terminate: the first such error is kept, every thread
  // is told to stop, the run shuts down as usual (drain, flush) and the error is rethrown after.
  std::mutex reader_error_m;
  std::exception_ptr reader_error;
  std::string reader_error_where;
  auto guarded = [&](const char* where, auto body) {
    return [&, where, body]() mutable {
      try {
        body();
      } catch (...) {
        {
          std::lock_guard<std::mutex> lock(reader_error_m);
          if (!reader_error) reader_error = std::current_exception(), reader_error_where = where;
        }
        quit = true;
      }
    };
  };
  gnss_thread = std::thread(guarded("gnss", [&] {
    drivers::io::SerialConfig sc;
    sc.device = gnss_device;
    sc.baud = rc.gnss.baud;
    sc.retry_period_ms = 500;
    auto port = drivers::io::SerialPort::openLater(sc);
    drivers::gnss::Receiver rx(port, [&](const drivers::gnss::Solution& s) { gnss_q.push(s); });
    while (!quit.load()) rx.poll(100);
    rx.flush();
    std::lock_guard<std::mutex> lock(stats_m);
    lexer_stats = rx.lexerStats();
    asm_stats = rx.assemblerStats();
    gnss_serial = port.stats();
  }));
  imu_thread = std::thread(guarded("imu", [&] {
    drivers::imu::Mpu9250 drv(bus, edges, imu_cfg);
    try {
      drv.init();
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(stats_m);
      imu_error = e.what();
      imu_done = true;
      return;
    }
    std::vector<drivers::imu::ImuSample> buf;
    while (!quit.load()) {
      buf.clear();
      const std::size_t n = drv.poll(100, buf);
      for (const auto& s : buf) imu_q.push(s);
      if (n == 0 && emulator && emulator->playbackDone()) break;
    }
    std::lock_guard<std::mutex> lock(stats_m);
    imu_stats = drv.stats();
    imu_done = true;
  }));
  cam_thread = std::thread(guarded("camera", [&] {
    drivers::camera::StereoPairer pairer(kMaxPairDtNs);
    // A failing camera is retried with exponential backoff, and its error logged at the 1st,
    // 2nd, 4th, ... failure of a streak with the count of lines suppressed since the last one.
    ErrorBackoff backoff;
    // A pair goes out as soon as its second eye is in: with two devices read in turn, the eye
    // read second may be the older one (the phase the reads fall into at the start), and waiting
    // for the other device's next frame before delivering would add a frame period (66 ms at
    // 15 Hz) to every pair's latency, for the whole run.
    auto deliver = [&] {
      while (auto p = pairer.pop()) {
        StereoItem it;
        it.images.t_ns = p->left.t_ns;
        it.images.left = p->left.image;
        it.images.right = p->right.image;
        it.delivered_ns = monotonicNowNs();
        stereo_q.push(std::move(it));
      }
    };
    while (!quit.load()) {
      try {
        if (rc.camera.sbs && !o.hil_dir) {
          if (auto f = left_src->next(kFrameWaitMs)) {
            const auto st = drivers::camera::splitSideBySide(drivers::camera::toGrey(*f));
            pairer.pushLeft(st.left);
            pairer.pushRight(st.right);
          }
        } else {
          if (auto f = left_src->next(kFrameWaitMs)) pairer.pushLeft(drivers::camera::toGrey(*f));
          deliver();
          if (auto f = right_src->next(kFrameWaitMs)) pairer.pushRight(drivers::camera::toGrey(*f));
        }
        if (const std::uint64_t streak = backoff.succeeded())
          log.write(slam::JsonLine("camera_recovered").add("errors", static_cast<std::int64_t>(streak)));
      } catch (const std::exception& e) {
        const ErrorBackoff::Decision d = backoff.failed(monotonicNowNs());
        if (d.log)
          log.write(slam::JsonLine("camera_error")
                        .add("what", e.what())
                        .add("streak", static_cast<std::int64_t>(d.streak))
                        .add("suppressed", static_cast<std::int64_t>(d.suppressed))
                        .add("retry_in_s", static_cast<double>(d.retry_at_ns - monotonicNowNs()) * 1e-9));
        sleepUntilMono(d.retry_at_ns, &quit);
      }
      deliver();
      if (left_png && left_png->done() && right_png->done()) break;
    }
    camera_errors = backoff.total();
    cam_done = true;
  }));

  // ---- the live loop (this thread): the navigator and the outputs; the SLAM is on `worker` ----
  UtcClock utc;
  LatencyWindow recent_latency(1024);
  std::vector<double> all_latency;
  // IMU sample stamp → publication of the navigator's pose for it (NMEA epoch or "nav" line):
  // the health line's window and the run's (its newest 65536)
  LatencyWindow recent_nav_lag(1024), nav_lag(1 << 16);
  std::optional<gnss::LocalEnu> enu;
  double enu_lat = NAN, enu_lon = NAN, enu_h = NAN;
  QualityPolicy qpolicy;
  struct LastFix {
    TimeNs t_ns = 0;
    int code = 1;
    double sigma_h_m = 1.0;
    int sats = 0;
  };
  std::optional<LastFix> last_fix;
  std::string last_tracking = "waiting_for_imu";
  std::optional<int> last_map_id;  // the map of the newest tracked frame
  RateMeter imu_rate(t_start), gnss_rate(t_start), cam_rate(t_start);

  // ---- the published pose: the navigator (navigator.hpp) between and without SLAM frames
  NavigatorOptions nopt;
  nopt.noise = rig.imu_noise;
  nopt.t_B_A = rig.lever_arm_m;
  nopt.imu_rate_hz = rig.imu_rate_hz > 0 ? rig.imu_rate_hz : rc.imu.rate_hz;
  nopt.visual_timeout_s = rc.nav.visual_timeout_s;
  nopt.gnss_timeout_s = rc.nav.gnss_timeout_s;
  nopt.max_inertial_s = rc.nav.max_inertial_s;
  Navigator nav(nopt);
  // the point whose position is published, in the body frame [m]
  const Vec3<double> point_B = rc.publish.point == "antenna" ? rig.lever_arm_m
                               : rc.publish.point == "body"  ? Vec3<double>::Zero()
                                                             : *rc.publish.point_B_m;
  NavMode nav_mode = NavMode::kNone;
  const TimeNs nmea_period_ns = static_cast<TimeNs>(1e9 / rc.publish.nmea_rate_hz);
  const TimeNs nav_period_ns = rc.publish.nav_rate_hz > 0 ? static_cast<TimeNs>(1e9 / rc.publish.nav_rate_hz) : 0;
  TimeNs next_nmea_ns = std::numeric_limits<TimeNs>::min(), next_nav_ns = std::numeric_limits<TimeNs>::min();

  // The pose of the published point on the Earth, from a body state in the world frame of a map
  // with that geo-reference (nullopt: no position).
  auto geoPose = [&](TimeNs t_ns, const NavStated& x, const Vec3<double>& omega_B,
                     const std::optional<slam::System::GeoReference>& geo) {
    GeoPose gp;
    gp.t_ns = t_ns;
    if (!geo || !geo->T_E_W.matrix().allFinite()) return gp;
    if (!enu || enu_lat != geo->lat_deg || enu_lon != geo->lon_deg || enu_h != geo->h_m) {
      enu.emplace(gnss::Geodetic{geo->lat_deg, geo->lon_deg, geo->h_m});
      enu_lat = geo->lat_deg, enu_lon = geo->lon_deg, enu_h = geo->h_m;
    }
    const SE3d T_E_B = geo->T_E_W * x.T_W_B;
    const gnss::Geodetic g = enu->toGeodetic(T_E_B * point_B);
    gp.has_position = true;
    gp.lat_deg = g.lat_deg, gp.lon_deg = g.lon_deg, gp.h_ellipsoid_m = g.h_m;
    const Vec3<double> fwd = T_E_B.so3() * Vec3<double>(1, 0, 0);  // body x forward
    double hd = std::atan2(fwd.x(), fwd.y()) * 180.0 / M_PI;
    gp.heading_deg = hd < 0 ? hd + 360.0 : hd;
    // the point's velocity v + R (ω × t_B_P): a mast 2 m high rolling at 0.2 rad/s moves 0.4 m/s
    const Vec3<double> v_E = geo->T_E_W.so3() * (x.v_W + x.T_W_B.so3() * omega_B.cross(point_B));
    gp.speed_m_s = std::hypot(v_E.x(), v_E.y());
    if (gp.speed_m_s > 0.1) {
      double c = std::atan2(v_E.x(), v_E.y()) * 180.0 / M_PI;
      gp.course_deg = c < 0 ? c + 360.0 : c;
    }
    return gp;
  };
  // GGA quality, satellites and HDOP of a pose that is `corrected` (by vision or GNSS, not dead
  // reckoning), at time t_ns.
  auto quality = [&](GeoPose& gp, TimeNs t_ns, bool pose_valid, bool corrected) {
    QualityInputs qi;
    qi.pose_valid = pose_valid;
    qi.visual_ok = corrected;
    qi.geo_referenced = gp.has_position;
    if (last_fix) {
      qi.since_gnss_s = std::max(0.0, static_cast<double>(t_ns - last_fix->t_ns) * 1e-9);
      qi.gnss_quality_code = last_fix->code;
      qi.gnss_sigma_h_m = last_fix->sigma_h_m;
      qi.gnss_satellites = last_fix->sats;
    }
    const DerivedQuality dq = deriveQuality(qi, qpolicy);
    gp.quality = gp.has_position ? dq.quality : NmeaQuality::kInvalid;
    gp.satellites = dq.satellites;
    gp.hdop = dq.hdop;
  };
  auto poseJson = [&](const char* type, TimeNs t_ns, std::int64_t t_utc, const NavStated& x, int map_id,
                      const GeoPose& gp) {
    const auto& T = x.T_W_B;
    const auto q = T.so3().quaternion();
    return std::string("{\"type\":\"") + type + "\",\"t_ns\":" + std::to_string(t_ns) + ",\"t_utc_ns\":" +
           std::to_string(t_utc) + ",\"map_id\":" + std::to_string(map_id) + ",\"p_W_m\":[" +
           num(T.translation().x(), 4) + "," + num(T.translation().y(), 4) + "," + num(T.translation().z(), 4) +
           "],\"q_W_B\":[" + num(q.x(), 6) + "," + num(q.y(), 6) + "," + num(q.z(), 6) + "," + num(q.w(), 6) +
           "],\"v_W_m_s\":[" + num(x.v_W.x(), 4) + "," + num(x.v_W.y(), 4) + "," + num(x.v_W.z(), 4) + "]" +
           (gp.has_position ? ",\"lat_deg\":" + num(gp.lat_deg, 9) + ",\"lon_deg\":" + num(gp.lon_deg, 9) +
                                  ",\"h_ellipsoid_m\":" + num(gp.h_ellipsoid_m, 4) + ",\"heading_deg\":" +
                                  num(gp.heading_deg.value_or(NAN), 3)
                            : std::string(",\"lat_deg\":null,\"lon_deg\":null,\"h_ellipsoid_m\":null,\"heading_deg\":null")) +
           ",\"point\":\"" + rc.publish.point + "\",\"speed_m_s\":" + num(gp.speed_m_s, 3) + ",\"quality\":" +
           std::to_string(static_cast<int>(gp.quality)) + ",\"hdop\":" + num(gp.hdop, 1);
  };

  // Every SLAM frame (from the worker): trajectory.tum, the frame-rate "pose" JSON line, the
  // latency from exposure, and the navigator reset to it.
  auto onFrame = [&](const SlamWorker::FrameDone& d) {
    const slam::FramePose& f = d.pose;
    last_tracking = trackingName(f.tracking);
    if (f.tracking == slam::TrackingState::kWaitingForImu || !f.state.allFinite()) return;
    last_map_id = f.map_id;
    const auto& geo = d.geo;
    nav.addFrame(f, geo);
    traj.write(tumLine(hil_clock ? hil_clock->toSeq(f.t_ns) : f.t_ns, f.state.T_W_B));
    ++report.poses_published;
    const TimeNs now = monotonicNowNs();
    // from the exposure as the camera stamped it (the SLAM's frame time is less the offset)
    const double lat_ms = static_cast<double>(now - (f.t_ns + rig.cam_time_offset_ns)) * 1e-6;
    recent_latency.add(lat_ms);
    all_latency.push_back(lat_ms);
    if (udp) {
      const auto nav_now = nav.current();  // the body rate of the newest IMU sample
      GeoPose gp = geoPose(f.t_ns, f.state, nav_now ? nav_now->omega_B : Vec3<double>::Zero(),
                           geo && geo->map_id == f.map_id ? geo : std::nullopt);
      quality(gp, f.t_ns, f.tracking == slam::TrackingState::kOk || f.tracking == slam::TrackingState::kImuOnly,
              f.tracking == slam::TrackingState::kOk);
      udp->send(poseJson("pose", f.t_ns, utc.utcFromMono(f.t_ns), f.state, f.map_id, gp) + ",\"tracking\":\"" +
                trackingName(f.tracking) + "\",\"keyframe\":" + (f.keyframe ? "true" : "false") + ",\"latency_ms\":" +
                num(lat_ms, 3) + "}");
    }
  };

  // After IMU data: the navigator's pose as NMEA (publish.nmea_rate_hz) and "nav" JSON lines
  // (publish.nav_rate_hz), stamped with the newest IMU sample; a mode change is logged.
  auto publishNav = [&]() {
    const std::optional<NavOutput> out = nav.current();
    const NavMode m = out ? out->mode : NavMode::kNone;
    if (m != nav_mode) {
      const TimeNs t = out ? out->t_ns : nav.imuTimeNs();
      log.write(slam::JsonLine("nav_mode")
                    .add("from", toString(nav_mode))
                    .add("to", toString(m))
                    .add("t_ns", t)
                    .add("t_rec_ns", static_cast<std::int64_t>(hil_clock ? hil_clock->toSeq(t) : t))  // as trajectory.tum
                    .add("tracking", last_tracking));
      nav_mode = m;
    }
    // NMEA epochs on the grid of the period (a late call does not shift the following ones);
    // without a pose (none yet, or lost) GGA says so (quality 0, no position) as a receiver
    // without a fix does. (No IMU: no epoch at all; the health line says why.)
    const TimeNs t_now = out ? out->t_ns : nav.imuTimeNs();
    const bool nmea_due = t_now > 0 && t_now >= next_nmea_ns;
    const bool nav_due = out && udp && nav_period_ns > 0 && out->t_ns >= next_nav_ns;
    if (!nmea_due && !nav_due) return;
    bool published = false;  // a pose went out (an NMEA epoch or a "nav" line): its lag counts
    GeoPose gp;
    gp.t_ns = t_now;
    if (out) {
      gp = geoPose(out->t_ns, out->state, out->omega_B, out->geo);
      quality(gp, out->t_ns, true, m == NavMode::kVisual || m == NavMode::kGnssInertial);
    }
    const std::int64_t t_utc = utc.utcFromMono(t_now);
    if (nmea_due) {
      next_nmea_ns = next_nmea_ns == std::numeric_limits<TimeNs>::min() || t_now - next_nmea_ns > nmea_period_ns
                         ? t_now + nmea_period_ns
                         : next_nmea_ns + nmea_period_ns;
      // HIL: the sequence's UTC is not the system's; no sentence until GNSS gave the time
      if (!o.hil_dir || utc.fromGnss()) {
        const std::string sentences = formatPose(gp, t_utc, nmea_opt);
        nmea_sink.write(sentences);
        nmea_log.write(sentences);
        for (char c : sentences) report.nmea_sentences += c == '\n';
        ++report.nmea_epochs;
        if (gp.quality != NmeaQuality::kInvalid) ++report.geo_poses;
        published = true;
      }
      if (out) nav_traj.write(tumLine(hil_clock ? hil_clock->toSeq(out->t_ns) : out->t_ns, out->state.T_W_B));
    }
    if (nav_due) {
      next_nav_ns = next_nav_ns == std::numeric_limits<TimeNs>::min() || out->t_ns - next_nav_ns > nav_period_ns
                        ? out->t_ns + nav_period_ns
                        : next_nav_ns + nav_period_ns;
      udp->send(poseJson("nav", out->t_ns, t_utc, out->state, out->map_id, gp) + ",\"mode\":\"" + toString(m) +
                "\",\"since_correction_s\":" + num(out->since_correction_s, 3) + "}");
      ++report.nav_published;
      published = true;
    }
    if (published && out) {
      const double lag_ms = static_cast<double>(monotonicNowNs() - out->t_ns) * 1e-6;
      recent_nav_lag.add(lag_ms);
      nav_lag.add(lag_ms);
    }
  };

  std::deque<StereoItem> pending;
  TimeNs last_imu_ns = std::numeric_limits<TimeNs>::min();  // newest sample taken from the reader
  TimeNs slam_imu_ns = std::numeric_limits<TimeNs>::min();  // newest sample the SLAM took (covers frames)
  const TimeNs health_period_ns = static_cast<TimeNs>(rc.publish.health_period_s * 1e9);
  TimeNs next_health = t_start + health_period_ns;
  constexpr TimeNs kImuWaitNs = 500'000'000;  // a frame not covered by IMU data after this is dropped
  std::uint64_t frames_dropped_stale = 0;

  auto feedGnss = [&](const drivers::gnss::Solution& s) {
    gnss_rate.addStamped(s.fix.t_ns, monotonicNowNs());
    if (!s.has_position || s.fix.quality == gnss::FixQuality::kNone) return;
    gnss::Fix fix = s.fix;
    if (fix.t_utc_ns) {
      utc.observe(s.fix.t_ns, *fix.t_utc_ns, gnss_latency_ns);
      fix.t_ns = utc.monoFromUtc(*fix.t_utc_ns);
    } else {
      fix.t_ns = s.fix.t_ns - gnss_latency_ns;
    }
    nav.addGnss(fix);
    if (!worker.addGnss(fix)) return;  // refused for room (counted): not fed, not recorded
    // its outcome comes back as a FixDone (drainSlam)
    ++report.gnss_fixes;
    if (recorder) {
      gnss::Fix r = fix;
      r.t_ns = recT(fix.t_ns);
      recorder->gnss(r);
    }
  };
  // What the worker gave back: tracked frames (published) and the SLAM's verdict on each fix
  // (an accepted one sets the GGA quality, satellites and HDOP of the published pose).
  auto drainSlam = [&]() {
    while (auto out = worker.pop()) {
      if (const auto* d = std::get_if<SlamWorker::FrameDone>(&*out)) {
        onFrame(*d);
      } else {
        const auto& fd = std::get<SlamWorker::FixDone>(*out);
        const gnss::Fix& fix = fd.fix;
        if (fd.accepted)
          last_fix = LastFix{fix.t_ns, ggaCode(fix.quality), std::sqrt(0.5 * (fix.cov_enu_m2(0, 0) + fix.cov_enu_m2(1, 1))),
                             fix.satellites};
      }
    }
  };

  auto feedImu = [&](const drivers::imu::ImuSample& s) {
    if (s.t_ns <= last_imu_ns) return;
    last_imu_ns = s.t_ns;
    // refused for room (counted in the SLAM queue's drops): the navigator still has it
    if (worker.addImu(imu::ImuSampled{s.t_ns, s.gyro_rad_s, s.accel_m_s2})) {
      slam_imu_ns = s.t_ns;
      ++report.imu_samples;
      if (recorder) recorder->imu(imu::ImuSampled{recT(s.t_ns), s.gyro_rad_s, s.accel_m_s2});
    }
    imu_rate.addStamped(s.t_ns, monotonicNowNs());
    nav.addImu(imu::ImuSampled{s.t_ns, s.gyro_rad_s, s.accel_m_s2});
    publishNav();
  };
  // A stereo pair from the queue waits in `pending` until the IMU data covers its time.
  auto takeStereo = [&](StereoItem&& st) {
    cam_rate.add(st.delivered_ns);
    pending.push_back(std::move(st));
    if (pending.size() > static_cast<std::size_t>(rc.queue.stereo)) {
      // drop the oldest (counted): waiting for IMU data that does not come, or the SLAM fell
      // behind the camera
      const bool covered = slam_imu_ns != std::numeric_limits<TimeNs>::min() && slam_imu_ns >= pending.front().images.t_ns;
      if (covered) ++frames_dropped_stale;
      else ++report.frames_without_imu;
      pending.pop_front();
    }
  };
  // Feeds the pending pairs the IMU covers, in order, as the worker can take them (one at a
  // time: the others wait here, under the drop policy above); drops (counted) the ones that
  // waited too long for IMU data, or, when `final` (no IMU sample can come any more), every one
  // not covered. `final` waits for the worker instead of leaving a covered pair.
  auto feedPending = [&](bool final) {
    while (!pending.empty()) {
      StereoItem& f = pending.front();
      // covered by samples the SLAM has (not ones it refused for room)
      if (slam_imu_ns != std::numeric_limits<TimeNs>::min() && slam_imu_ns >= f.images.t_ns) {
        if (!worker.canTakeStereo()) {
          if (!final || worker.failed()) break;
          drainSlam();
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
          continue;
        }
        if (!worker.addStereo(f.images)) {  // the SLAM failed: the loop ends
          pending.pop_front();
          ++frames_dropped_stale;
          continue;
        }
        ++report.stereo_frames;
        if (recorder) {
          slam::StereoImages r = f.images;  // shares the pixels; the recorder copies them
          r.t_ns = recT(f.images.t_ns);
          recorder->stereo(r);
        }
        pending.pop_front();
      } else if (final || monotonicNowNs() - f.delivered_ns > kImuWaitNs) {
        ++report.frames_without_imu;
        pending.pop_front();
      } else {
        break;
      }
    }
  };

  // `arrivals_until` [ns]: the end of the period of the rates (the readers' stop at shutdown)
  auto healthLine = [&](TimeNs now, TimeNs arrivals_until) {
    HealthSnapshot h;
    h.t_ns = now;
    const QueueStats qi = imu_q.stats(), qg = gnss_q.stats(), qs = stereo_q.stats();
    const TimeNs min_ns = health_period_ns / 2;
    h.sensors.push_back({"imu", imu_rate.rate(qi.pushed, arrivals_until, min_ns), qi.pushed, qi.dropped,
                         qi.high_water, qi.capacity, imu_rate.silent(now, t_start)});
    h.sensors.push_back({"gnss", gnss_rate.rate(qg.pushed, arrivals_until, min_ns), qg.pushed, qg.dropped,
                         qg.high_water, qg.capacity, gnss_rate.silent(now, t_start)});
    h.sensors.push_back({"stereo", cam_rate.rate(qs.pushed, arrivals_until, min_ns), qs.pushed,
                         qs.dropped + frames_dropped_stale, qs.high_water, qs.capacity, cam_rate.silent(now, t_start)});
    const bool imu_silent = h.sensors[0].silent_s > 0.5;
    const bool gnss_silent = h.sensors[1].silent_s > 3.0 / std::max(rc.gnss.rate_hz, 0.1) + 1.0;
    const bool cam_silent = h.sensors[2].silent_s > 1.0;
    // what the published pose is (the navigator's mode), and why when degraded
    // the geo-reference of the map being tracked (after a reset the older map's does not apply)
    const SlamWorker::Snapshot snap = worker.snapshot();
    const auto& geo = snap.geo;
    const bool geo_current = geo && last_map_id && geo->map_id == *last_map_id;
    const std::string why = std::string(cam_silent ? "camera silent" : "visual tracking lost") +
                            (gnss_silent ? ", gnss silent" : "");
    if (imu_silent) h.mode = "no_imu: pose not published";
    else if (nav_mode == NavMode::kGnssInertial) h.mode = "gnss_inertial (" + why + ")";
    else if (nav_mode == NavMode::kInertial) h.mode = "inertial (" + why + "; at most " + num(rc.nav.max_inertial_s, 1) + " s)";
    else if (nav_mode == NavMode::kNone) h.mode = last_tracking == "waiting_for_imu" ? "starting" : "no_pose: pose not published (" + why + ")";
    else if (mode == slam::FusionMode::kVi) h.mode = "stereo_inertial";
    else if (gnss_silent) h.mode = "stereo_inertial (gnss silent)";
    else if (!geo_current)  // no position is published until the map is aligned with the fixes
      h.mode = geo ? "stereo_inertial (new map waiting for its geo-reference)" : "stereo_inertial (waiting for the GNSS alignment)";
    else h.mode = "gnss_stereo_inertial";
    h.tracking = last_tracking;
    const slam::System::Stats& st = snap.stats;
    h.frames = st.frames, h.keyframes = st.keyframes, h.map_resets = st.resets;
    h.gnss_fixes = st.gnss_fixes, h.gnss_rejected = st.gnss_rejected, h.gnss_attached = st.gnss_attached;
    h.gnss_factor_uses = st.gnss_factor_uses;
    h.geo_referenced = geo_current;
    h.latency_ms = recent_latency.stats();
    h.nav_lag_ms = recent_nav_lag.stats();
    h.slam_backlog = worker.inputStats().size;
    h.poses_published = report.poses_published;
    h.nmea_sentences = report.nmea_sentences;
    h.udp_failed = udp ? udp->failed() : 0;
    h.cpu_s = processCpuSeconds();
    if (recorder) h.record_json = recorderStatsJson(recorder->stats());
    const std::string line = healthJson(h);
    health_log.write(line + "\n");
    if (udp) udp->send(line);
    if (o.verbose) std::cerr << line << "\n";
  };

  bool stopped = false;
  for (;;) {
    if (o.stop && o.stop->load()) {
      stopped = true;
      break;
    }
    if (quit.load()) break;  // a reader failed (reader_error)
    if (worker.failed()) break;  // the SLAM threw (rethrown after the shutdown)
    const TimeNs now0 = monotonicNowNs();
    if (now0 >= end_mono) break;
    if (o.hil_dir && imu_done.load() && cam_done.load() && nmea_player->done() && imu_q.size() == 0 &&
        stereo_q.size() == 0 && pending.empty())
      break;
    auto s = imu_q.pop(std::chrono::milliseconds(5));
    drainSlam();  // frames first: the samples after a frame are carried from it
    if (s) {
      do {
        feedImu(*s);
      } while ((s = imu_q.tryPop()));
    }
    while (auto g = gnss_q.tryPop()) feedGnss(*g);
    while (auto st = stereo_q.tryPop()) takeStereo(std::move(*st));
    feedPending(/*final=*/false);
    const TimeNs now = monotonicNowNs();
    if (now >= next_health) {
      healthLine(now, now);
      next_health += health_period_ns;
      if (next_health < now) next_health = now + health_period_ns;
    }
  }

  // ---- shutdown -------------------------------------------------------------------------------
  // Readers first: stopped and joined, so that nothing is pushed any more; then everything still
  // queued goes through the same feed code as in the loop (IMU first, so that it covers the
  // pending stereo pairs it can), then the SLAM worker processes all it was given and the SLAM
  // finishes, its last frames are published and the outputs are flushed.
  joiner();
  const TimeNs readers_stopped_ns = monotonicNowNs();
  imu_q.close();
  gnss_q.close();
  stereo_q.close();
  while (auto s = imu_q.tryPop()) feedImu(*s);
  while (auto g = gnss_q.tryPop()) feedGnss(*g);
  feedPending(/*final=*/true);
  while (auto st = stereo_q.tryPop()) {  // one at a time: none is dropped for the queue's capacity
    takeStereo(std::move(*st));
    feedPending(/*final=*/true);
  }
  std::exception_ptr slam_error;
  try {
    worker.finish();
  } catch (...) {
    slam_error = std::current_exception();
  }
  drainSlam();
  if (recorder) {
    report.recording = true;
    report.record = recorder->finish();  // drained, flushed, closed
    log.write(slam::JsonLine("record_end")
                  .add("imu", static_cast<std::int64_t>(report.record.imu))
                  .add("gnss", static_cast<std::int64_t>(report.record.gnss))
                  .add("stereo", static_cast<std::int64_t>(report.record.stereo))
                  .add("dropped", static_cast<std::int64_t>(report.record.imu_dropped + report.record.gnss_dropped +
                                                            report.record.stereo_dropped))
                  .add("write_errors", static_cast<std::int64_t>(report.record.write_errors))
                  .add("bytes", static_cast<std::int64_t>(report.record.bytes))
                  .add("complete", report.record.complete()));
  }
  healthLine(monotonicNowNs(), readers_stopped_ns);
  report.imu_queue = imu_q.stats();
  report.gnss_queue = gnss_q.stats();
  report.stereo_queue = stereo_q.stats();
  report.stereo_queue.dropped += frames_dropped_stale;
  report.latency_ms = percentiles(all_latency);
  report.nav_lag_ms = nav_lag.stats();
  report.slam_queue = worker.inputStats();
  report.slam_outputs_lost = worker.outputsLost();
  {
    std::lock_guard<std::mutex> lock(stats_m);
    report.imu_driver = imu_stats;
    report.gnss_epochs = asm_stats.epochs;
    report.gnss_serial = gnss_serial;
    report.gnss_checksum_failures = lexer_stats.nmea_checksum_failures;
    if (!imu_error.empty()) log.write(slam::JsonLine("imu_error").add("what", imu_error));
  }
  report.camera_errors = camera_errors.load();
  if (nmea_player) {
    report.hil_gnss_epochs_written = nmea_player->epochsWritten();
    report.hil_gnss_hangups = nmea_player->hangups();
  }
  report.hil_camera_frames_dropped = camera_frames_dropped.load();
  report.nmea_dropped_bytes = nmea_sink.droppedBytes();
  report.udp_sent = udp ? udp->sent() : 0;
  report.udp_failed = udp ? udp->failed() : 0;
  report.slam = slam.stats();
  report.nav = nav.stats();
  report.stopped_by_signal = stopped;
  report.wall_s = static_cast<double>(monotonicNowNs() - t_start) * 1e-9;
  const bool traj_ok = traj.close(), nmea_ok = nmea_log.close(), nav_ok = nav_traj.close();  // all closed
  const bool closed = traj_ok && nmea_ok && nav_ok;
  report.clean_shutdown = closed;
  health_log.write(reportJson(report) + "\n");
  report.clean_shutdown = health_log.close() && closed;
  if (slam_error) {
    try {
      std::rethrow_exception(slam_error);
    } catch (const std::exception& e) {
      // beside a reader's error (rethrown below) the SLAM's is logged, not lost
      if (reader_error) log.write(slam::JsonLine("slam_error").add("what", e.what()));
      else throw Error(std::string("furrow-run: the SLAM failed: ") + e.what() + " (outputs were flushed up to that point)");
    } catch (...) {
      if (reader_error) log.write(slam::JsonLine("slam_error").add("what", "unknown exception"));
      else throw;
    }
  }
  if (reader_error) {
    try {
      std::rethrow_exception(reader_error);
    } catch (const std::exception& e) {
      throw Error(std::string("furrow-run: the ") + reader_error_where + " reader failed: " + e.what() +
                  " (outputs were flushed up to that point)");
    }
  }
  return report;
}

}  // namespace furrow::live
