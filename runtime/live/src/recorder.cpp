#include "furrow/live/recorder.hpp"

#include <cerrno>
#include <cinttypes>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "furrow/common/error.hpp"

namespace furrow::live {
namespace fs = std::filesystem;

namespace {

/// Wait of the writer for a sample when both queues are empty [ms].
constexpr int kIdleWaitMs = 20;

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

/// Writes a whole small file at once (the yaml files); throws furrow::Error naming it.
void writeSmallFile(const fs::path& p, const std::string& text) {
  std::FILE* f = std::fopen(p.c_str(), "we");
  if (!f) throw Error("--record: cannot write " + p.string() + ": " + std::strerror(errno));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0 && std::ferror(f) == 0;
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed) throw Error("--record: write failed: " + p.string());
}

std::string matrixRows(const Eigen::Matrix4d& M, const char* indent) {
  std::string s = "[";
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      s += g17(M(r, c));
      if (r < 3 || c < 3) s += ", ";
    }
    if (r < 3) s += std::string("\n") + indent;
  }
  return s + "]";
}

std::string cameraYaml(const slam::RigConfig& rig, const slam::PinholeCamera& cam, const SE3d& T_B_C, const char* what) {
  std::string s = "%YAML:1.0\nsensor_type: camera\ncomment: furrow-run recording, ";
  s += what;
  s += " (rectified, no distortion)\n\nT_BS:\n  cols: 4\n  rows: 4\n  data: " + matrixRows(T_B_C.matrix(), "         ") +
       "\n\nrate_hz: " + g17(rig.fps) + "\nresolution: [" + std::to_string(rig.width) + ", " +
       std::to_string(rig.height) + "]\ncamera_model: pinhole\nintrinsics: [" + g17(cam.fx) + ", " + g17(cam.fy) + ", " +
       g17(cam.cx) + ", " + g17(cam.cy) + "] #fu, fv, cu, cv\ndistortion_model: none\n";
  return s;
}

std::string imuYaml(const slam::RigConfig& rig) {
  const auto& n = rig.imu_noise;
  return "%YAML:1.0\nsensor_type: imu\ncomment: furrow-run recording (the rig's IMU noise and rate)\n\nT_BS:\n  cols: 4\n"
         "  rows: 4\n  data: [1, 0, 0, 0,\n         0, 1, 0, 0,\n         0, 0, 1, 0,\n         0, 0, 0, 1]\nrate_hz: " +
         g17(rig.imu_rate_hz) + "\n\ngyroscope_noise_density: " + g17(n.gyro_noise_density) +
         "     # [ rad / s / sqrt(Hz) ]\ngyroscope_random_walk: " + g17(n.gyro_random_walk) +
         "       # [ rad / s^2 / sqrt(Hz) ]\naccelerometer_noise_density: " + g17(n.accel_noise_density) +
         " # [ m / s^2 / sqrt(Hz) ]\naccelerometer_random_walk: " + g17(n.accel_random_walk) +
         "   # [ m / s^3 / sqrt(Hz) ]\n";
}

}  // namespace

std::string recorderStatsJson(const RecorderStats& s) {
  std::string e;
  for (char c : s.first_error) {
    if (c == '"' || c == '\\') e += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) e += c;
  }
  return "{\"imu\":" + std::to_string(s.imu) + ",\"gnss\":" + std::to_string(s.gnss) + ",\"stereo\":" +
         std::to_string(s.stereo) + ",\"imu_dropped\":" + std::to_string(s.imu_dropped) + ",\"gnss_dropped\":" +
         std::to_string(s.gnss_dropped) + ",\"stereo_dropped\":" + std::to_string(s.stereo_dropped) +
         ",\"gnss_out_of_order\":" + std::to_string(s.gnss_out_of_order) + ",\"write_errors\":" +
         std::to_string(s.write_errors) + ",\"bytes\":" + std::to_string(s.bytes) + ",\"samples_high_water\":" +
         std::to_string(s.samples_high_water) + ",\"frames_high_water\":" + std::to_string(s.frames_high_water) +
         ",\"first_error\":\"" + e + "\",\"complete\":" + (s.complete() ? "true" : "false") + "}";
}

Recorder::Recorder(const fs::path& dir, const slam::RigConfig& rig, const RecorderOptions& options, slam::RunLog* log)
    : dir_(dir),
      opt_(options),
      log_(log),
      samples_q_(std::max<std::size_t>(options.queue_samples, 1), DropPolicy::kDropNewest),
      frames_q_(std::max<std::size_t>(options.queue_frames, 1), DropPolicy::kDropNewest) {
  if (opt_.png_compression < 0 || opt_.png_compression > 9)
    throw InvalidInput("Recorder: png_compression must be 0..9, got " + std::to_string(opt_.png_compression));
  std::error_code ec;
  for (const char* sub : {"mav0/imu0", "mav0/cam0/data", "mav0/cam1/data"}) {
    fs::create_directories(dir / sub, ec);
    if (ec || !fs::is_directory(dir / sub))
      throw Error("--record " + dir.string() + ": cannot create the folder " + (dir / sub).string() +
                  (ec ? ": " + ec.message() : std::string()));
  }
  if (fs::exists(dir / "feed.csv") || fs::exists(dir / "mav0/imu0/data.csv"))
    throw Error("--record " + dir.string() + ": holds a recording already (remove it or record elsewhere)");
  // the rig: a copy of its file, so that a replay runs with the same one
  {
    std::ifstream in(rig.source, std::ios::binary);
    if (rig.source.empty() || !in) throw Error("--record: cannot read the rig file '" + rig.source.string() + "' to copy");
    std::ostringstream s;
    s << in.rdbuf();
    writeSmallFile(dir / "furrow.yaml", s.str());
  }
  writeSmallFile(dir / "mav0/imu0/sensor.yaml", imuYaml(rig));
  writeSmallFile(dir / "mav0/cam0/sensor.yaml", cameraYaml(rig, rig.left, rig.T_B_C, "left camera"));
  SE3d T_C0_C1;
  T_C0_C1.translation() = Vec3<double>(rig.baseline_m, 0, 0);
  writeSmallFile(dir / "mav0/cam1/sensor.yaml", cameraYaml(rig, rig.right.fx > 0 ? rig.right : rig.left,
                                                           rig.T_B_C * T_C0_C1, "right camera"));
  auto open = [&](File& file, const fs::path& p, const std::string& header) {
    file.path = p;
    file.f = std::fopen(p.c_str(), "we");
    if (!file.f) throw Error("--record: cannot write " + p.string() + ": " + std::strerror(errno));
    if (std::fputs(header.c_str(), file.f) < 0) throw Error("--record: write failed: " + p.string());
    stats_.bytes += header.size();
  };
  try {
    open(feed_, dir / "feed.csv",
         "# furrow-run recording: the SLAM thread's calls in order (imu: addImu, gnss: addGnss, stereo: addStereo),\n"
         "# t_ns on the recording's time base (" + opt_.time_base + ") [ns]; format: runtime/live/include/furrow/live/recorder.hpp\n"
         "#kind,t_ns\n");
    open(imu_, dir / "mav0/imu0/data.csv",
         "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m "
         "s^-2],a_RS_S_z [m s^-2]\n");
    open(cam0_, dir / "mav0/cam0/data.csv", "#timestamp [ns],filename\n");
    open(cam1_, dir / "mav0/cam1/data.csv", "#timestamp [ns],filename\n");
    open(gnss_, dir / "gnss.csv",
         "#t_ns,lat_deg,lon_deg,h_ellipsoid_m,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_ne_m2,cov_nn_m2,cov_nu_m2,cov_ue_m2,"
         "cov_un_m2,cov_uu_m2,quality,satellites,hdop\n");
    flushAll();
  } catch (...) {
    for (File* f : {&feed_, &imu_, &cam0_, &cam1_, &gnss_})
      if (f->f) std::fclose(f->f), f->f = nullptr;
    throw;
  }
  if (stats_.write_errors) throw Error("--record " + dir.string() + ": " + stats_.first_error);
}

Recorder::~Recorder() {
  try {
    finish();
  } catch (...) {
  }
}

void Recorder::start() {
  std::lock_guard<std::mutex> lock(finish_m_);
  if (finished_ || started_.exchange(true)) return;
  thread_ = std::thread([this] { run(); });
}

void Recorder::imu(const imu::ImuSampled& s) {
  const PushResult r = samples_q_.push(Sample(s));
  if (r == PushResult::kDroppedNewest || r == PushResult::kClosed) {
    std::lock_guard<std::mutex> lock(stats_m_);
    ++imu_dropped_;
  }
}

void Recorder::gnss(const gnss::Fix& f) {
  const PushResult r = samples_q_.push(Sample(f));
  if (r == PushResult::kDroppedNewest || r == PushResult::kClosed) {
    std::lock_guard<std::mutex> lock(stats_m_);
    ++gnss_dropped_;
  }
}

void Recorder::stereo(const slam::StereoImages& st) {
  // The images first: a marker whose pair was refused would name a pair not in the recording.
  // (A marker refused after its pair was queued leaves a pair feed.csv does not name; the replay
  // reports it and does not feed it.)
  slam::StereoImages copy;
  copy.t_ns = st.t_ns;
  copy.left = st.left.clone();
  copy.right = st.right.clone();
  PushResult r = frames_q_.push(std::move(copy));
  if (r == PushResult::kQueued) r = samples_q_.push(Sample(Marker{st.t_ns}));
  if (r != PushResult::kQueued) {
    std::lock_guard<std::mutex> lock(stats_m_);
    ++stereo_dropped_;
  }
}

void Recorder::error(const std::string& what) {
  std::uint64_t n = 0;
  {
    std::lock_guard<std::mutex> lock(stats_m_);
    n = ++stats_.write_errors;
    if (stats_.first_error.empty()) stats_.first_error = what;
  }
  if (log_ && (n & (n - 1)) == 0) {  // the 1st, 2nd, 4th, 8th, ...
    try {
      log_->write(slam::JsonLine("record_error").add("what", what).add("errors", static_cast<std::int64_t>(n)));
    } catch (...) {
      // the run log itself failing (same disk): counted above, nothing more to do
    }
  }
}

void Recorder::writeLine(File& file, const std::string& line) {
  if (!file.f) return;
  if (std::fputs(line.c_str(), file.f) < 0) {
    error("write failed: " + file.path.string() + ": " + std::strerror(errno));
    return;
  }
  std::lock_guard<std::mutex> lock(stats_m_);
  stats_.bytes += line.size();
}

bool Recorder::writePng(const fs::path& path, const cv::Mat& image) {
  std::vector<std::uint8_t> buf;
  try {
    if (!cv::imencode(".png", image, buf, {cv::IMWRITE_PNG_COMPRESSION, opt_.png_compression})) {
      error("PNG encoding failed: " + path.string());
      return false;
    }
  } catch (const std::exception& e) {
    error("PNG encoding failed: " + path.string() + ": " + e.what());
    return false;
  }
  std::FILE* f = std::fopen(path.c_str(), "we");
  if (!f) {
    error("cannot write " + path.string() + ": " + std::strerror(errno));
    return false;
  }
  const bool ok = std::fwrite(buf.data(), 1, buf.size(), f) == buf.size() && std::fflush(f) == 0;
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed) {
    error("write failed: " + path.string());
    std::error_code ec;
    fs::remove(path, ec);  // no truncated image in the recording
    return false;
  }
  std::lock_guard<std::mutex> lock(stats_m_);
  stats_.bytes += buf.size();
  return true;
}

void Recorder::writeSample(const Sample& s) {
  char b[512];
  if (const auto* m = std::get_if<imu::ImuSampled>(&s)) {
    std::snprintf(b, sizeof b, "%" PRId64 ",%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", static_cast<std::int64_t>(m->t_ns),
                  m->gyro.x(), m->gyro.y(), m->gyro.z(), m->accel.x(), m->accel.y(), m->accel.z());
    writeLine(imu_, b);
    std::snprintf(b, sizeof b, "imu,%" PRId64 "\n", static_cast<std::int64_t>(m->t_ns));
    writeLine(feed_, b);
    std::lock_guard<std::mutex> lock(stats_m_);
    ++stats_.imu;
  } else if (const auto* g = std::get_if<gnss::Fix>(&s)) {
    if (have_gnss_ && g->t_ns < last_gnss_ns_) {
      std::lock_guard<std::mutex> lock(stats_m_);
      ++stats_.gnss_out_of_order;
      return;
    }
    have_gnss_ = true;
    last_gnss_ns_ = g->t_ns;
    std::string line = std::to_string(g->t_ns) + "," + g17(g->lat_deg) + "," + g17(g->lon_deg) + "," + g17(g->h_ellipsoid_m);
    for (int k = 0; k < 9; ++k) line += "," + g17(g->cov_enu_m2(k / 3, k % 3));
    line += "," + std::to_string(static_cast<int>(g->quality)) + "," + std::to_string(g->satellites) + "," + g17(g->hdop) + "\n";
    writeLine(gnss_, line);
    std::snprintf(b, sizeof b, "gnss,%" PRId64 "\n", static_cast<std::int64_t>(g->t_ns));
    writeLine(feed_, b);
    std::lock_guard<std::mutex> lock(stats_m_);
    ++stats_.gnss;
  } else {
    const TimeNs t = std::get<Marker>(s).t_ns;
    std::snprintf(b, sizeof b, "stereo,%" PRId64 "\n", static_cast<std::int64_t>(t));
    writeLine(feed_, b);
  }
}

void Recorder::writeFrame(const slam::StereoImages& st) {
  const std::string name = std::to_string(st.t_ns) + ".png";
  const bool l = writePng(dir_ / "mav0/cam0/data" / name, st.left);
  const bool r = l && writePng(dir_ / "mav0/cam1/data" / name, st.right);
  if (!l || !r) {
    std::error_code ec;
    fs::remove(dir_ / "mav0/cam0/data" / name, ec);  // a pair is recorded whole or not at all
    lost_pairs_.insert(st.t_ns);
    return;
  }
  const std::string line = std::to_string(st.t_ns) + "," + name + "\n";
  writeLine(cam0_, line);
  writeLine(cam1_, line);
  std::lock_guard<std::mutex> lock(stats_m_);
  ++stats_.stereo;
}

void Recorder::flushAll() {
  for (File* f : {&feed_, &imu_, &cam0_, &cam1_, &gnss_})
    if (f->f && std::fflush(f->f) != 0) error("write failed: " + f->path.string() + ": " + std::strerror(errno));
}

void Recorder::run() {
  // Samples first (cheap lines, and the feed order), then one pair (the slow PNGs), again and
  // again; the CSV files are flushed after every round, so that a crash loses little. An
  // exception (out of memory) ends the recording, counted and logged, not the process; the
  // queues are then drained unwritten, so that the live loop never waits on them.
  try {
    runLoop();
  } catch (const std::exception& e) {
    error(std::string("recorder stopped: ") + e.what());
    while (samples_q_.tryPop() || frames_q_.tryPop()) {
    }
  }
}

void Recorder::runLoop() {
  for (;;) {
    bool any = false;
    while (auto s = samples_q_.tryPop()) {
      writeSample(*s);
      any = true;
    }
    if (auto f = frames_q_.tryPop()) {
      writeFrame(*f);
      any = true;
    }
    if (any) {
      flushAll();
      continue;
    }
    if (samples_q_.drained() && frames_q_.drained()) break;
    if (auto s = samples_q_.pop(std::chrono::milliseconds(kIdleWaitMs))) {
      writeSample(*s);
      flushAll();
    }
  }
}

void Recorder::dropLostPairsFromFeed() {
  // feed.csv without the "stereo,t" lines of the pairs that could not be written, so that the
  // rest of the recording still replays (written next to it, then renamed over it)
  const fs::path tmp = dir_ / "feed.csv.tmp";
  std::ifstream in(feed_.path);
  std::FILE* out = std::fopen(tmp.c_str(), "we");
  if (!in || !out) {
    if (out) std::fclose(out);
    error("cannot rewrite " + feed_.path.string() + " without the lost stereo pairs");
    return;
  }
  std::string line;
  bool ok = true;
  while (std::getline(in, line)) {
    if (line.rfind("stereo,", 0) == 0) {
      const TimeNs t = std::strtoll(line.c_str() + 7, nullptr, 10);
      if (lost_pairs_.count(t)) continue;
    }
    line += '\n';
    ok = ok && std::fputs(line.c_str(), out) >= 0;
  }
  ok = ok && std::fflush(out) == 0 && std::ferror(out) == 0;
  ok = std::fclose(out) == 0 && ok;
  std::error_code ec;
  if (ok) fs::rename(tmp, feed_.path, ec);
  if (!ok || ec) {
    fs::remove(tmp, ec);
    error("cannot rewrite " + feed_.path.string() + " without the lost stereo pairs");
  }
}

bool Recorder::closeFile(File& file) {
  if (!file.f) return true;
  const bool ok = std::fflush(file.f) == 0 && std::ferror(file.f) == 0;
  const bool closed = std::fclose(file.f) == 0;
  file.f = nullptr;
  if (!ok || !closed) error("write failed (close): " + file.path.string());
  return ok && closed;
}

RecorderStats Recorder::finish() {
  std::lock_guard<std::mutex> lock(finish_m_);
  if (finished_) return stats();
  finished_ = true;
  samples_q_.close();
  frames_q_.close();
  if (started_.load()) {
    if (thread_.joinable()) thread_.join();
  } else {
    run();  // never started: write what was queued on this thread
  }
  for (File* f : {&feed_, &imu_, &cam0_, &cam1_, &gnss_}) closeFile(*f);
  if (!lost_pairs_.empty()) dropLostPairsFromFeed();
  const RecorderStats s = stats();
  try {
    writeSmallFile(dir_ / "recording.json", "{\"time_base\":\"" + opt_.time_base + "\",\"stats\":" + recorderStatsJson(s) + "}\n");
  } catch (const std::exception& e) {
    error(e.what());
  }
  return stats();
}

RecorderStats Recorder::stats() const {
  std::lock_guard<std::mutex> lock(stats_m_);
  RecorderStats s = stats_;
  s.imu_dropped = imu_dropped_;
  s.gnss_dropped = gnss_dropped_;
  s.stereo_dropped = stereo_dropped_;
  s.samples_high_water = samples_q_.stats().high_water;
  s.frames_high_water = frames_q_.stats().high_water;
  return s;
}

}  // namespace furrow::live
