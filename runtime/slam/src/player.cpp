#include "furrow/slam/player.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <thread>

#include "furrow/common/error.hpp"

namespace furrow::slam {
namespace {

using Clock = std::chrono::steady_clock;

std::string clockText(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const auto total = static_cast<long long>(std::llround(s));
  char b[32];
  if (total >= 3600)
    std::snprintf(b, sizeof b, "%lld:%02lld:%02lld", total / 3600, (total / 60) % 60, total % 60);
  else
    std::snprintf(b, sizeof b, "%lld:%02lld", total / 60, total % 60);
  return b;
}

/// Index of the sensor of an event for the per-sensor order check (-1: not checked).
int sensorIndex(const SensorEvent& e) {
  if (std::holds_alternative<imu::ImuSampled>(e)) return 0;
  if (std::holds_alternative<StereoImages>(e)) return 1;
  if (std::holds_alternative<gnss::Fix>(e)) return 2;
  return -1;
}
constexpr const char* kSensorNames[3] = {"IMU sample", "stereo pair", "GNSS fix"};

}  // namespace

Player::Player(SensorSource& source, Sink sink, const PlayerOptions& options, RunLog* log)
    : source_(source), sink_(std::move(sink)), opt_(options), log_(log) {
  if (!sink_) throw InvalidInput("Player: no sink");
  if (!(opt_.speed > 0.0) || !std::isfinite(opt_.speed))
    throw InvalidInput("Player: speed must be a positive number, got " + std::to_string(opt_.speed));
  if (opt_.realtime && opt_.frame_period_ns <= 0)
    throw InvalidInput("Player: real-time mode needs the frame period (Camera.fps > 0)");
  if (!opt_.progress_out) opt_.progress_out = &std::cerr;
  switch (opt_.progress) {
    case PlayerOptions::Progress::kAlways: show_bar_ = true; break;
    case PlayerOptions::Progress::kNever: show_bar_ = false; break;
    case PlayerOptions::Progress::kAuto: show_bar_ = opt_.progress_out == &std::cerr && isatty(STDERR_FILENO) == 1; break;
  }
}

void Player::problem(const char* kind, TimeNs t_ns, const std::string& message) {
  if (log_) log_->write(JsonLine("source_problem").add("kind", kind).add("t_ns", t_ns).add("message", message));
}

void Player::drawProgress(bool final_draw) {
  if (!show_bar_) return;
  if (!final_draw && last_draw_s_ >= 0 && elapsed_s_ - last_draw_s_ < 0.2) return;
  last_draw_s_ = elapsed_s_;
  const std::int64_t done = stats_.frames + stats_.frames_dropped;
  const double rate = elapsed_s_ > 0 ? static_cast<double>(stats_.frames) / elapsed_s_ : 0.0;
  const double done_rate = elapsed_s_ > 0 ? static_cast<double>(done) / elapsed_s_ : 0.0;
  const double left_s = expected_ > done && done_rate > 0 ? static_cast<double>(expected_ - done) / done_rate : 0.0;
  constexpr int kWidth = 30;
  const double frac = expected_ > 0 ? std::min(1.0, static_cast<double>(done) / static_cast<double>(expected_)) : 0.0;
  const int filled = static_cast<int>(frac * kWidth);
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(kWidth, '.');
  char b[192];
  if (expected_ > 0)
    std::snprintf(b, sizeof b, "\r[%s] %lld/%lld frames  %.1f frames/s  %s left", bar.c_str(),
                  static_cast<long long>(done), static_cast<long long>(expected_), rate, clockText(left_s).c_str());
  else
    std::snprintf(b, sizeof b, "\r%lld frames  %.1f frames/s", static_cast<long long>(done), rate);
  std::string line = b;
  if (stats_.frames_dropped > 0) line += "  " + std::to_string(stats_.frames_dropped) + " dropped";
  *opt_.progress_out << line << "\x1b[K" << (final_draw ? "\n" : "") << std::flush;
}

PlayerStats Player::run() {
  stats_ = PlayerStats{};
  expected_ = source_.expectedFrames();
  const Clock::time_point w0 = Clock::now();
  bool have_t0 = false;
  TimeNs t0 = 0, t_first = 0, t_last = 0;
  bool have_last[3] = {false, false, false};
  TimeNs last[3] = {0, 0, 0};

  while (!(opt_.stop && opt_.stop->load())) {
    std::optional<SensorEvent> e = source_.next();
    if (!e) break;
    ++stats_.events;
    elapsed_s_ = std::chrono::duration<double>(Clock::now() - w0).count();
    const TimeNs t = eventTime(*e);

    if (const auto* p = std::get_if<SourceProblem>(&*e)) {
      ++stats_.source_problems;
      problem("unreadable", p->t_ns, p->message);
      continue;
    }
    const int s = sensorIndex(*e);
    if (have_last[s] && t <= last[s]) {
      ++stats_.out_of_order;
      problem("out_of_order", t,
              std::string(kSensorNames[s]) + " at t_ns " + std::to_string(t) + " is not after the previous one (" +
                  std::to_string(last[s]) + "), skipped");
      continue;
    }
    have_last[s] = true;
    last[s] = t;
    if (!have_t0) {
      have_t0 = true;
      t0 = t;
      t_first = t;
    }

    if (opt_.realtime) {
      const double due_s = static_cast<double>(t - t0) * 1e-9 / opt_.speed;
      const double behind_s = elapsed_s_ - due_s;  // wall seconds
      if (behind_s < 0) {
        std::this_thread::sleep_until(w0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(due_s)));
      } else if (s == 1 && behind_s * opt_.speed > static_cast<double>(opt_.frame_period_ns) * 1e-9) {
        ++stats_.frames_dropped;
        if (log_) log_->write(JsonLine("frame_dropped").add("t_ns", t).add("behind_ms", behind_s * opt_.speed * 1e3));
        drawProgress(false);
        continue;
      }
    }

    try {
      sink_(*e);
    } catch (const InvalidInput& ex) {
      ++stats_.rejected;
      problem("rejected", t, std::string(kSensorNames[s]) + " rejected: " + ex.what());
      continue;
    }
    t_last = t;
    switch (s) {
      case 0: ++stats_.imu; break;
      case 1:
        ++stats_.frames;
        elapsed_s_ = std::chrono::duration<double>(Clock::now() - w0).count();
        drawProgress(false);
        break;
      default: ++stats_.gnss; break;
    }
  }
  stats_.stopped = opt_.stop && opt_.stop->load();
  stats_.wall_s = std::chrono::duration<double>(Clock::now() - w0).count();
  stats_.data_s = static_cast<double>(t_last - t_first) * 1e-9;
  elapsed_s_ = stats_.wall_s;
  drawProgress(true);
  if (log_) {
    JsonLine line("player");
    line.add("mode", opt_.realtime ? "realtime" : "deterministic");
    log_->write(addSummary(line, stats_));
  }
  *opt_.progress_out << summaryText(stats_, opt_.realtime) << '\n' << std::flush;
  return stats_;
}

JsonLine& addSummary(JsonLine& line, const PlayerStats& s) {
  return line.add("frames", s.frames)
      .add("frames_dropped", s.frames_dropped)
      .add("imu", s.imu)
      .add("gnss", s.gnss)
      .add("out_of_order", s.out_of_order)
      .add("source_problems", s.source_problems)
      .add("rejected", s.rejected)
      .add("stopped", s.stopped);
}

JsonLine& addSummary(JsonLine& line, const System::Stats& s) {
  return line.add("frames", s.frames)
      .add("keyframes", s.keyframes)
      .add("map_points", s.map_points)
      .add("resets", s.resets)
      .add("imu_initialised", s.imu_initialised)
      .add("gnss_fixes", s.gnss_fixes)
      .add("gnss_rejected", s.gnss_rejected)
      .add("gnss_attached", s.gnss_attached)
      .add("gnss_unattached", s.gnss_unattached)
      .add("gnss_factor_uses", s.gnss_factor_uses)
      .add("gnss_gated", s.gnss_gated)
      .add("points_created", s.points_created)
      .add("point_slots", s.point_slots)
      .add("keyframes_with_features", s.keyframes_with_features)
      .add("keyframes_with_preintegration", s.keyframes_with_preintegration);
}

std::string summaryText(const System::Stats& s, FusionMode mode) {
  std::string t = "map: " + std::to_string(s.keyframes) + " keyframes, " + std::to_string(s.map_points) +
                  " map points, " + std::to_string(s.resets) + " resets, IMU " +
                  (s.imu_initialised ? "initialised" : "not initialised");
  if (mode != FusionMode::kVi)
    t += ", GNSS " + std::to_string(s.gnss_attached) + "/" + std::to_string(s.gnss_fixes) + " fixes attached";
  return t;
}

std::string summaryText(const PlayerStats& s, bool realtime) {
  char b[256];
  const double rate = s.wall_s > 0 ? static_cast<double>(s.frames) / s.wall_s : 0.0;
  const double x_rt = s.wall_s > 0 ? s.data_s / s.wall_s : 0.0;
  std::snprintf(b, sizeof b,
                "%s: %lld frames in %.1f s (%.1f frames/s, %.2fx real time), %lld dropped, %lld IMU, %lld GNSS, "
                "%lld source problems, %lld out of order, %lld rejected%s",
                realtime ? "real-time" : "deterministic", static_cast<long long>(s.frames), s.wall_s, rate, x_rt,
                static_cast<long long>(s.frames_dropped), static_cast<long long>(s.imu), static_cast<long long>(s.gnss),
                static_cast<long long>(s.source_problems), static_cast<long long>(s.out_of_order),
                static_cast<long long>(s.rejected), s.stopped ? ", stopped" : "");
  return b;
}

}  // namespace furrow::slam
