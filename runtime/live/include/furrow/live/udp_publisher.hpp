#pragma once
/// @file
/// JSON lines over UDP (one datagram per line, newline-terminated) to a configured IPv4
/// address, and the line formats furrow-run publishes: the pose and the health line.
///
/// Pose line:
///   {"type":"pose","t_ns":..,"t_utc_ns":..,"map_id":..,"tracking":"ok|imu_only|lost|waiting_for_imu",
///    "keyframe":false,"p_W_m":[x,y,z],"q_W_B":[qx,qy,qz,qw],"v_W_m_s":[..],
///    "lat_deg":..|null,"lon_deg":..|null,"h_ellipsoid_m":..|null,"heading_deg":..|null,
///    "speed_m_s":..,"quality":0..6,"hdop":..,"latency_ms":..}
/// Health line: see `HealthSnapshot` and `healthJson`.
#include <cstdint>
#include <string>
#include <vector>

#include "furrow/common/types.hpp"

namespace furrow::live {

/// Sends JSON lines as UDP datagrams.
class UdpPublisher {
 public:
  /// `address` a numeric IPv4 address (e.g. 127.0.0.1), `port` 1..65535. Throws
  /// furrow::InvalidInput for a bad address and furrow::Error if the socket cannot be made.
  UdpPublisher(const std::string& address, int port);
  ~UdpPublisher();
  UdpPublisher(const UdpPublisher&) = delete;
  UdpPublisher& operator=(const UdpPublisher&) = delete;

  /// Sends one line (a '\n' is appended when missing). Never blocks and never throws: a
  /// datagram the kernel refuses (no listener: ECONNREFUSED, a full buffer) is counted.
  bool send(const std::string& line);
  /// Datagrams sent.
  std::uint64_t sent() const { return sent_; }
  /// Datagrams the kernel refused.
  std::uint64_t failed() const { return failed_; }

 private:
  int fd_ = -1;
  std::uint64_t sent_ = 0, failed_ = 0;
};

/// Median and 99th percentile of a sample window (latencies).
struct Percentiles {
  std::size_t n = 0;                           ///< samples
  double median = 0.0, p99 = 0.0, max = 0.0;   ///< in the samples' unit (ms for latencies)
};
/// Nearest-rank percentiles of `v` (copied and sorted). n = 0 for an empty input.
Percentiles percentiles(std::vector<double> v);
/// {"n":..,"median":..,"p99":..,"max":..} with 3 decimals (null when not finite).
std::string percentilesJson(const Percentiles& p);

/// A fixed-size window of the latest values (latency from exposure to publication).
class LatencyWindow {
 public:
  /// Keeps the latest `capacity` values.
  explicit LatencyWindow(std::size_t capacity = 4096) : cap_(capacity) { v_.reserve(capacity); }
  /// Adds a value (a latency [ms]), replacing the oldest once full.
  void add(double x) {
    if (v_.size() < cap_) v_.push_back(x);
    else v_[next_] = x;
    next_ = (next_ + 1) % cap_;
    ++total_;
  }
  /// Percentiles of the window.
  Percentiles stats() const { return percentiles(v_); }
  /// Values added since construction.
  std::uint64_t total() const { return total_; }

 private:
  std::size_t cap_;
  std::vector<double> v_;
  std::size_t next_ = 0;
  std::uint64_t total_ = 0;
};

/// Per-sensor counters of one health period.
struct SensorHealth {
  std::string name;           ///< imu, gnss, stereo
  /// Events the reader queued per second over the period, counted as they arrived (not when
  /// the SLAM took them); the last line's period ends when the readers stopped, together with
  /// the one before when shorter than half a health period [Hz]
  double rate_hz = 0.0;
  std::uint64_t total = 0;    ///< events the reader queued since the start (the queue's `pushed`)
  std::uint64_t dropped = 0;  ///< queue drops since the start
  std::size_t queue_high_water = 0;  ///< most items queued at once [items]
  std::size_t queue_capacity = 0;    ///< [items]
  double silent_s = 0.0;      ///< time since the last event [s]
};

/// One health line (published every `health_period_s` and written to the health log).
struct HealthSnapshot {
  TimeNs t_ns = 0;  ///< CLOCK_MONOTONIC [ns]
  std::vector<SensorHealth> sensors;
  std::string tracking = "waiting_for_imu";
  std::string mode;         ///< announced operating mode (e.g. gnss_stereo_inertial, stereo_inertial)
  std::int64_t frames = 0, keyframes = 0, map_resets = 0;
  std::int64_t gnss_fixes = 0, gnss_rejected = 0, gnss_attached = 0, gnss_factor_uses = 0;
  /// The map being tracked is aligned with the fixes (after a reset false until the new map
  /// is, even while gnss_inertial publishes positions in the older map's frame).
  bool geo_referenced = false;
  Percentiles latency_ms;   ///< exposure → publication [ms] over the latest poses
  /// IMU sample stamp → publication of the navigator's pose for it (NMEA epoch or "nav" line)
  /// [ms] over the latest publications
  Percentiles nav_lag_ms;
  std::size_t slam_backlog = 0;  ///< inputs handed to the SLAM thread and not yet processed
  std::uint64_t poses_published = 0;
  std::uint64_t nmea_sentences = 0;
  std::uint64_t udp_failed = 0;
  double cpu_s = 0.0;       ///< process CPU time since the start [s]
  std::string record_json;  ///< the recorder's counters (recorderStatsJson), empty when not recording
};
/// The health line as JSON ({"type":"health",...}, no newline).
std::string healthJson(const HealthSnapshot& h);

/// Process CPU time (user + system) [s].
double processCpuSeconds();

}  // namespace furrow::live
