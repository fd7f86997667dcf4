#pragma once
/// @file
/// NMEA 0183 output of the SLAM pose, so that a navigation or auto-steer controller can use
/// furrow as if it were a GNSS receiver: GGA (fix), RMC (recommended minimum, with speed and
/// course) and HDT (true heading), each "$<talker><type>,...*HH\r\n" with the XOR checksum of
/// the characters between '$' and '*'.
///
/// Field formats (what receivers such as u-blox F9 and Emlid Reach send):
///   time hhmmss.ss (UTC, rounded to 10 ms); latitude ddmm.mmmmmmm,N|S; longitude
///   dddmm.mmmmmmm,E|W (7 decimals of a minute: 0.2 mm); altitude above MSL and geoid
///   separation with 4 decimals [m] (altitude = ellipsoidal height − geoid separation, so a
///   parser recovers the ellipsoidal height as their sum); HDOP 1 decimal; satellites 2 digits;
///   speed over ground 3 decimals [knot]; course and heading 2 decimals [deg], true north;
///   date ddmmyy.
/// A pose without a position (no fix) gives GGA with empty position fields and quality 0,
/// RMC with status V and mode N, and no HDT.
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>

#include "furrow/common/types.hpp"

namespace furrow::live {

/// GGA fix-quality codes furrow publishes.
enum class NmeaQuality : int {
  kInvalid = 0,        ///< no pose (waiting, lost, IMU failed)
  kGps = 1,            ///< fused with single-point GNSS fixes
  kDgps = 2,           ///< fused with DGPS/SBAS fixes
  kRtkFixed = 4,       ///< fused with RTK fixed fixes
  kRtkFloat = 5,       ///< fused with RTK float fixes
  kDeadReckoning = 6,  ///< geo-referenced but without recent GNSS, or visual tracking lost
};

/// A pose on the Earth as the NMEA sentences carry it.
struct GeoPose {
  TimeNs t_ns = 0;               ///< CLOCK_MONOTONIC time of the pose [ns]
  bool has_position = false;     ///< lat/lon/height valid
  double lat_deg = 0.0;          ///< WGS84 latitude [deg], north positive
  double lon_deg = 0.0;          ///< WGS84 longitude [deg], east positive
  double h_ellipsoid_m = 0.0;    ///< height above the WGS84 ellipsoid [m]
  std::optional<double> heading_deg;  ///< true heading of the vehicle [deg], [0, 360)
  double speed_m_s = 0.0;        ///< horizontal speed over ground [m/s]
  std::optional<double> course_deg;   ///< course over ground, true [deg] (none when standing still)
  NmeaQuality quality = NmeaQuality::kInvalid;
  int satellites = 0;            ///< satellites of the GNSS fixes used (0..99)
  double hdop = 99.9;            ///< horizontal dilution of precision reported [-]
};

/// What `formatPose` writes and how.
struct NmeaOptions {
  std::string talker = "GP";   ///< two-character talker id (GP, GN, ...)
  double geoid_sep_m = 0.0;    ///< geoid separation N written in GGA [m]
  bool gga = true, rmc = true, hdt = true;  ///< sentences written by formatPose
};

/// "$" + body + "*HH\r\n" with the checksum of body (body excludes '$' and '*').
std::string nmeaSentence(std::string_view body);
/// XOR of the bytes of `body`.
std::uint8_t nmeaChecksum(std::string_view body);

/// GGA of one pose at UTC time `utc_ns` [ns since 1970-01-01 UTC].
std::string formatGga(const GeoPose& p, std::int64_t utc_ns, const NmeaOptions& o = {});
/// RMC of one pose at UTC time `utc_ns` [ns since 1970-01-01 UTC].
std::string formatRmc(const GeoPose& p, std::int64_t utc_ns, const NmeaOptions& o = {});
/// Empty when the pose has no heading or no position.
std::string formatHdt(const GeoPose& p, const NmeaOptions& o = {});
/// GGA + RMC + HDT as enabled in `o`, at UTC time `utc_ns` [ns since 1970-01-01 UTC].
std::string formatPose(const GeoPose& p, std::int64_t utc_ns, const NmeaOptions& o = {});

/// What the published quality and HDOP are derived from.
struct QualityInputs {
  bool pose_valid = false;        ///< tracking gave a finite pose (not waiting / lost / no IMU)
  bool visual_ok = false;         ///< tracked against the map (not IMU-only)
  bool geo_referenced = false;    ///< the map has a GNSS geo-reference
  std::optional<double> since_gnss_s;  ///< time since the last GNSS fix the SLAM accepted [s]
  int gnss_quality_code = 0;      ///< GGA code of that fix (1, 2, 4, 5)
  double gnss_sigma_h_m = 1.0;    ///< its horizontal 1σ [m] (sqrt of the mean of cov_ee, cov_nn)
  int gnss_satellites = 0;        ///< satellites of that fix
};

/// Thresholds of `deriveQuality`.
struct QualityPolicy {
  double gnss_recent_s = 2.0;     ///< a fix older than this is no longer "recent" [s]
  double drift_m_per_s = 0.05;    ///< horizontal σ growth without GNSS [m/s]
  double uere_m = 1.0;            ///< σ_h = HDOP × uere: the HDOP reported is σ_h / uere [m]
};

/// Quality, satellites and HDOP of a published pose:
/// - no valid pose or no geo-reference → kInvalid (no position is published);
/// - visual tracking lost (IMU only) or no GNSS fix for `gnss_recent_s` → kDeadReckoning;
/// - otherwise the GGA code of the GNSS fixes being fused.
/// HDOP = (gnss_sigma_h_m + drift_m_per_s × since_gnss_s) / uere_m, clamped to [0.1, 99.9].
struct DerivedQuality {
  NmeaQuality quality = NmeaQuality::kInvalid;  ///< GGA fix quality
  int satellites = 0;                           ///< satellites written in GGA
  double hdop = 99.9;                           ///< HDOP written in GGA [-]
};
DerivedQuality deriveQuality(const QualityInputs& in, const QualityPolicy& policy = {});

/// UTC ↔ CLOCK_MONOTONIC offset. Until GNSS gives one, it is the system's
/// CLOCK_REALTIME − CLOCK_MONOTONIC. From GNSS epochs: each epoch's first byte arrives at host
/// time t_host = t_utc − offset + lag (offset = UTC − monotonic), lag ≥ the configured latency;
/// the estimate is max(t_utc − t_host) + latency over the epochs of the last `kWindowNs` of host
/// time: the least-delayed epoch is the best one, and the window lets the estimate follow a
/// drift of the monotonic clock against UTC (20 ppm is 0.7 s in 10 h) instead of holding it.
class UtcClock {
 public:
  UtcClock();
  /// One GNSS epoch: host monotonic arrival time and receiver UTC [ns]; `latency_ns` the
  /// receiver's configured output latency [ns].
  void observe(std::int64_t t_host_ns, std::int64_t t_utc_ns, std::int64_t latency_ns);
  /// UTC [ns since 1970] of a monotonic time [ns].
  std::int64_t utcFromMono(std::int64_t t_mono_ns) const { return t_mono_ns + utc_minus_mono_ns_; }
  /// Monotonic time [ns] of a UTC time [ns since 1970].
  std::int64_t monoFromUtc(std::int64_t t_utc_ns) const { return t_utc_ns - utc_minus_mono_ns_; }
  /// The offset comes from GNSS epochs (not from the system clock).
  bool fromGnss() const { return from_gnss_; }
  std::int64_t offsetNs() const { return utc_minus_mono_ns_; }  ///< UTC − monotonic [ns]

 private:
  static constexpr std::int64_t kWindowNs = 30'000'000'000;  ///< [ns] of host time
  std::int64_t utc_minus_mono_ns_ = 0;
  bool from_gnss_ = false;
  // (t_host_ns, candidate offset [ns]) of the window, candidates strictly decreasing
  std::deque<std::pair<std::int64_t, std::int64_t>> window_;
};

}  // namespace furrow::live
