#pragma once
/// @file
/// Pure NMEA 0183 sentence parsers (NMEA 0183 v4.11 field layouts as documented by receiver
/// vendors: u-blox "Interface Description" §NMEA, Trimble, Quectel). No system calls, no
/// allocation: each parser takes the checksum-verified sentence text from `StreamLexer`
/// (from '$' up to, excluding, '*') and fills a typed record. Empty fields become empty
/// `std::optional`s. Malformed numbers make the parser return `std::nullopt` for the sentence.

#include <cstdint>
#include <optional>
#include <string_view>

namespace furrow::drivers::gnss::nmea {

/// Talker identifier (first two characters of the address field).
enum class Talker : std::uint8_t { kGP, kGN, kGL, kGA, kGB, kBD, kGQ, kGI, kOther };

/// Sentence type (last three characters of the address field).
enum class SentenceType : std::uint8_t { kGGA, kRMC, kGST, kGSA, kGNS, kVTG, kZDA, kGLL, kOther };

/// Address of a sentence, e.g. "$GNGGA" → {kGN, kGGA}.
struct Address {
  Talker talker = Talker::kOther;
  SentenceType type = SentenceType::kOther;
};

/// UTC time of day [ns since 00:00:00 UTC], from "hhmmss.sss".
using TimeOfDayNs = std::int64_t;

/// GGA: fix data.
struct Gga {
  std::optional<TimeOfDayNs> utc_tod_ns;  ///< UTC time of day [ns]
  std::optional<double> lat_deg;          ///< latitude [deg], north positive
  std::optional<double> lon_deg;          ///< longitude [deg], east positive
  int quality = 0;  ///< 0 invalid, 1 GPS, 2 DGPS, 3 PPS, 4 RTK fixed, 5 RTK float, 6 DR, 7 manual, 8 sim
  std::optional<int> satellites;      ///< satellites used [-]
  std::optional<double> hdop;         ///< horizontal dilution of precision [-]
  std::optional<double> alt_msl_m;    ///< antenna altitude above mean sea level [m]
  std::optional<double> geoid_sep_m;  ///< geoid separation N (ellipsoid − MSL) [m]
  std::optional<double> dgps_age_s;   ///< age of differential corrections [s]
  std::optional<int> dgps_station;    ///< differential reference station id [-]
};

/// RMC: recommended minimum data.
struct Rmc {
  std::optional<TimeOfDayNs> utc_tod_ns;  ///< UTC time of day [ns]
  bool valid = false;                     ///< status 'A' (true) or 'V'
  std::optional<double> lat_deg;          ///< latitude [deg]
  std::optional<double> lon_deg;          ///< longitude [deg]
  std::optional<double> speed_knots;      ///< speed over ground [knot]
  std::optional<double> course_deg;       ///< course over ground, true [deg]
  std::optional<int> day, month, year;    ///< UTC date (year with century) [-]
  std::optional<double> magvar_deg;       ///< magnetic variation, east positive [deg]
  char mode = 0;  ///< NMEA 2.3+ mode indicator (A, D, E, F, R, N, ...) or 0 if absent
};

/// GST: pseudorange error statistics (the receiver's own position accuracy).
struct Gst {
  std::optional<TimeOfDayNs> utc_tod_ns;  ///< UTC time of day [ns]
  std::optional<double> rms_m;            ///< RMS of the pseudorange residuals [m]
  std::optional<double> sd_major_m;       ///< 1σ semi-major axis of the error ellipse [m]
  std::optional<double> sd_minor_m;       ///< 1σ semi-minor axis [m]
  std::optional<double> orient_deg;       ///< orientation of the semi-major axis from true N [deg]
  std::optional<double> sd_lat_m;         ///< 1σ latitude error [m]
  std::optional<double> sd_lon_m;         ///< 1σ longitude error [m]
  std::optional<double> sd_alt_m;         ///< 1σ altitude error [m]
};

/// GSA: DOP and active satellites.
struct Gsa {
  char selection = 0;       ///< 'A' automatic or 'M' manual 2D/3D
  int fix_type = 0;         ///< 1 no fix, 2 2D, 3 3D (0 if empty)
  int satellites_used = 0;  ///< non-empty satellite id fields [-]
  std::optional<double> pdop, hdop, vdop;  ///< dilutions of precision [-]
  std::optional<int> system_id;            ///< NMEA 4.10 GNSS system id [-]
};

/// GNS: GNSS fix data (multi-constellation GGA).
struct Gns {
  std::optional<TimeOfDayNs> utc_tod_ns;  ///< UTC time of day [ns]
  std::optional<double> lat_deg;          ///< latitude [deg]
  std::optional<double> lon_deg;          ///< longitude [deg]
  /// Mode characters per constellation (N no fix, A autonomous, D differential, P precise,
  /// R RTK fixed, F RTK float, E estimated, M manual, S simulator); up to 8 kept.
  char mode[8] = {};
  std::optional<int> satellites;      ///< satellites used [-]
  std::optional<double> hdop;         ///< [-]
  std::optional<double> alt_msl_m;    ///< altitude above MSL [m]
  std::optional<double> geoid_sep_m;  ///< geoid separation [m]
  std::optional<double> dgps_age_s;   ///< [s]
  std::optional<int> dgps_station;    ///< [-]
  char nav_status = 0;                ///< NMEA 4.10 navigational status (S, C, U, V) or 0
};

/// VTG: course and speed over ground.
struct Vtg {
  std::optional<double> course_true_deg;  ///< [deg]
  std::optional<double> course_mag_deg;   ///< [deg]
  std::optional<double> speed_knots;      ///< [knot]
  std::optional<double> speed_kmh;        ///< [km/h]
  char mode = 0;                          ///< mode indicator or 0
};

/// ZDA: time and date.
struct Zda {
  std::optional<TimeOfDayNs> utc_tod_ns;  ///< UTC time of day [ns]
  std::optional<int> day, month, year;    ///< UTC date [-]
  std::optional<int> tz_hours, tz_minutes;  ///< local zone offset [h], [min]
};

/// GLL: geographic position, latitude/longitude.
struct Gll {
  std::optional<double> lat_deg;          ///< latitude [deg]
  std::optional<double> lon_deg;          ///< longitude [deg]
  std::optional<TimeOfDayNs> utc_tod_ns;  ///< UTC time of day [ns]
  bool valid = false;                     ///< status 'A'
  char mode = 0;                          ///< mode indicator or 0
};

/// Parse the address of a sentence ("$GPGGA,..." → {kGP, kGGA}); nullopt if not "$ttsss".
std::optional<Address> parseAddress(std::string_view sentence);

std::optional<Gga> parseGga(std::string_view sentence);
std::optional<Rmc> parseRmc(std::string_view sentence);
std::optional<Gst> parseGst(std::string_view sentence);
std::optional<Gsa> parseGsa(std::string_view sentence);
std::optional<Gns> parseGns(std::string_view sentence);
std::optional<Vtg> parseVtg(std::string_view sentence);
std::optional<Zda> parseZda(std::string_view sentence);
std::optional<Gll> parseGll(std::string_view sentence);

/// "ddmm.mmmm" + hemisphere → degrees (south/west negative); nullopt if empty or malformed.
std::optional<double> parseLatLon(std::string_view value, std::string_view hemisphere, bool is_lat);
/// "hhmmss[.sss]" → ns of the UTC day; nullopt if empty or out of range.
std::optional<TimeOfDayNs> parseTimeOfDay(std::string_view value);

}  // namespace furrow::drivers::gnss::nmea
