#pragma once
/// @file
/// Groups the NMEA sentences and UBX messages of one receiver navigation epoch and turns them
/// into a `furrow::gnss::Fix`.
///
/// Epoch boundaries: every NMEA sentence with a time field carries the UTC time of day of its
/// epoch, every UBX NAV message the GPS time of week (iTOW). A message whose time differs from
/// the open epoch's closes it. UBX-NAV-EOE closes an epoch at once, and the assembler learns the
/// receiver's last message of a cycle (the same message type ended the two previous epochs) so
/// it can close an epoch without waiting for the next one; a message arriving after such an
/// early close for the same epoch un-learns it. Timeless sentences (GSA) join the open epoch.
///
/// Field precedence within an epoch (best first):
///   position: NAV-HPPOSLLH, NAV-PVT, GGA, GNS, RMC, GLL;
///   heights:  UBX height/hMSL; GGA/GNS MSL altitude with h_ellipsoid = MSL + geoid separation;
///   quality:  NAV-PVT (carrSoln, diffSoln, gnssFixOK), NAV-STATUS, GGA quality, GNS mode,
///             RMC/GLL status and mode; a fix the receiver marks invalid (gnssFixOK = 0) is kNone;
///   covariance (ENU): NAV-COV; UBX hAcc/vAcc as diag(hAcc², hAcc², vAcc²); GST
///             diag(σ_lon², σ_lat², σ_alt²); HDOP heuristic diag(HDOP², HDOP², (2·HDOP)²).
///   UTC date: NAV-PVT (validDate), RMC, ZDA; the last date seen is carried over (and advanced
///             past midnight) for epochs that have only a time of day.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "furrow/drivers/gnss/nmea.hpp"
#include "furrow/drivers/gnss/stream_lexer.hpp"
#include "furrow/drivers/gnss/ubx.hpp"
#include "furrow/gnss/fix.hpp"

namespace furrow::drivers::gnss {

/// One assembled epoch: the fix plus what a consumer may want besides it.
struct Solution {
  furrow::gnss::Fix fix;  ///< t_ns = host CLOCK_MONOTONIC time of the epoch's first byte [ns]
  /// 0 unknown, 1 no fix, 2 two-dimensional, 3 three-dimensional (the receiver's own mode).
  int mode = 0;
  bool has_position = false;      ///< lat/lon are valid
  bool has_h_ellipsoid = false;   ///< fix.h_ellipsoid_m is valid (else it holds 0)
  std::optional<double> geoid_sep_m;     ///< geoid separation used [m]
  std::optional<double> speed_m_s;       ///< speed over ground [m/s]
  std::optional<double> course_deg;      ///< course over ground, true [deg]
  std::optional<std::int64_t> utc_tod_ns;  ///< UTC time of day of the epoch [ns]
  std::optional<std::uint32_t> itow_ms;    ///< GPS time of week, if UBX reported it [ms]
  std::optional<ubx::NavRelposned> relposned;  ///< RTK baseline, if reported
  std::uint32_t messages = 0;  ///< messages that contributed
};

/// Counters of the assembler.
struct AssemblerStats {
  std::uint64_t epochs = 0;          ///< solutions emitted
  std::uint64_t parse_failures = 0;  ///< checksum-valid messages with malformed content
  std::uint64_t late_messages = 0;   ///< messages of an epoch that had already been emitted
};

class EpochAssembler {
 public:
  using Sink = std::function<void(const Solution&)>;
  explicit EpochAssembler(Sink sink) : sink_(std::move(sink)) {}

  /// Add one verified frame whose first byte arrived at host time `t_host_ns` [ns].
  void add(const Frame& frame, std::int64_t t_host_ns);
  /// Emit the open epoch, if any (end of a file, or a timeout on a live stream).
  void flush();

  const AssemblerStats& stats() const { return stats_; }

 private:
  struct Epoch {
    bool open = false;
    std::int64_t t_host_ns = 0;
    std::optional<std::int64_t> tod_ns;
    std::optional<std::uint32_t> itow_ms;
    std::optional<nmea::Gga> gga;
    std::optional<nmea::Rmc> rmc;
    std::optional<nmea::Gst> gst;
    std::optional<nmea::Gsa> gsa;
    std::optional<nmea::Gns> gns;
    std::optional<nmea::Vtg> vtg;
    std::optional<nmea::Zda> zda;
    std::optional<nmea::Gll> gll;
    std::optional<ubx::NavPvt> pvt;
    std::optional<ubx::NavHpposllh> hp;
    std::optional<ubx::NavCov> cov;
    std::optional<ubx::NavStatus> status;
    std::optional<ubx::NavDop> dop;
    std::optional<ubx::NavRelposned> relpos;
    std::uint32_t messages = 0;
    std::uint32_t last_key = 0;
    bool last_timed = false;  // the last message carried a time
  };

  /// Make room for a message with these times: closes the open epoch when they conflict.
  /// Returns false when the message belongs to an epoch already emitted (late).
  bool admit(std::optional<std::int64_t> tod_ns, std::optional<std::uint32_t> itow_ms,
             std::int64_t t_host_ns);
  void afterMessage(std::uint32_t key, bool timed);
  void emit();
  Solution build() const;

  Sink sink_;
  Epoch e_;
  AssemblerStats stats_;
  // date carried across epochs
  std::optional<std::int64_t> day_count_;  // days since 1970-01-01
  std::optional<std::int64_t> date_tod_ns_;  // time of day when the date was last confirmed
  // learning the last message of a cycle
  std::uint32_t ender_candidate_ = 0;
  int ender_votes_ = 0;
  std::uint32_t ender_ = 0;
  std::optional<std::int64_t> emitted_tod_ns_;
  std::optional<std::uint32_t> emitted_itow_ms_;
};

/// Days since 1970-01-01 of a proleptic Gregorian date (Howard Hinnant's civil algorithm).
std::int64_t daysFromCivil(int y, int m, int d);
/// Inverse of `daysFromCivil`.
void civilFromDays(std::int64_t days, int& y, int& m, int& d);

/// One JSON line (no newline) describing a solution, as `furrow-gnss-cat` prints it:
/// {"t_utc":"YYYY-MM-DDThh:mm:ss.sssZ"|null,"t_mono_ns":..,"lat":..,"lon":..,"h_ellipsoid_m":..|null,
///  "h_msl_m":..|null,"quality":"rtk_fixed|rtk_float|dgps|single|dr|none","mode":..,"sats":..,
///  "hdop":..,"cov_enu_m2":[9 numbers, row-major]|null,"cov_source":"receiver|hdop|default"}
std::string toJson(const Solution& s);

}  // namespace furrow::drivers::gnss
