#pragma once
/// @file
/// Pure parsers for the u-blox UBX navigation messages furrow uses (layouts from the u-blox 8 /
/// M8 and F9 HPG "Interface Description"). Input: the payload of a checksum-verified frame from
/// `StreamLexer`. Integers are assembled byte by byte (little endian), so no alignment or host
/// byte order is assumed. A payload of the wrong length returns `std::nullopt`.

#include <cstdint>
#include <optional>
#include <span>

namespace furrow::drivers::gnss::ubx {

inline constexpr std::uint8_t kClassNav = 0x01;
inline constexpr std::uint8_t kIdNavStatus = 0x03;
inline constexpr std::uint8_t kIdNavDop = 0x04;
inline constexpr std::uint8_t kIdNavPvt = 0x07;
inline constexpr std::uint8_t kIdNavHpposllh = 0x14;
inline constexpr std::uint8_t kIdNavCov = 0x36;
inline constexpr std::uint8_t kIdNavRelposned = 0x3C;
inline constexpr std::uint8_t kIdNavEoe = 0x61;

/// GNSS fix type as UBX reports it (NAV-PVT fixType, NAV-STATUS gpsFix).
enum class FixType : std::uint8_t { kNoFix = 0, kDeadReckoning = 1, k2D = 2, k3D = 3, kGnssDr = 4, kTimeOnly = 5 };

/// UBX-NAV-PVT (0x01 0x07, 92 bytes): navigation position velocity time solution.
struct NavPvt {
  std::uint32_t itow_ms = 0;  ///< GPS time of week of the epoch [ms]
  std::uint16_t year = 0;     ///< UTC year [-]
  std::uint8_t month = 0, day = 0, hour = 0, min = 0, sec = 0;  ///< UTC [-]
  std::uint8_t valid = 0;     ///< bit0 validDate, bit1 validTime, bit2 fullyResolved
  std::uint32_t t_acc_ns = 0;  ///< time accuracy estimate [ns]
  std::int32_t nano_ns = 0;    ///< fraction of second, −1e9..1e9 [ns]
  std::uint8_t fix_type = 0;   ///< see FixType
  std::uint8_t flags = 0;      ///< bit0 gnssFixOK, bit1 diffSoln, bits 6-7 carrSoln (1 float, 2 fixed)
  std::uint8_t flags2 = 0;     ///< bit5 confirmedAvai, bit6 confirmedDate, bit7 confirmedTime
  std::uint8_t num_sv = 0;     ///< satellites used [-]
  std::int32_t lon_1e7deg = 0;  ///< longitude [1e-7 deg]
  std::int32_t lat_1e7deg = 0;  ///< latitude [1e-7 deg]
  std::int32_t height_mm = 0;   ///< height above ellipsoid [mm]
  std::int32_t hmsl_mm = 0;     ///< height above mean sea level [mm]
  std::uint32_t h_acc_mm = 0;   ///< horizontal accuracy estimate [mm]
  std::uint32_t v_acc_mm = 0;   ///< vertical accuracy estimate [mm]
  std::int32_t vel_n_mm_s = 0, vel_e_mm_s = 0, vel_d_mm_s = 0;  ///< NED velocity [mm/s]
  std::int32_t g_speed_mm_s = 0;    ///< ground speed [mm/s]
  std::int32_t head_mot_1e5deg = 0;  ///< heading of motion [1e-5 deg]
  std::uint32_t s_acc_mm_s = 0;      ///< speed accuracy [mm/s]
  std::uint32_t head_acc_1e5deg = 0;  ///< heading accuracy [1e-5 deg]
  std::uint16_t pdop_1e2 = 0;         ///< position DOP [0.01]
  std::uint8_t flags3 = 0;            ///< bit0 invalidLlh

  bool gnssFixOk() const { return flags & 0x01; }
  bool diffSoln() const { return flags & 0x02; }
  int carrSoln() const { return (flags >> 6) & 0x03; }
  bool validDate() const { return valid & 0x01; }
  bool validTime() const { return valid & 0x02; }
  bool invalidLlh() const { return flags3 & 0x01; }
};

/// UBX-NAV-HPPOSLLH (0x01 0x14, 36 bytes): high-precision geodetic position.
struct NavHpposllh {
  std::uint8_t version = 0;
  std::uint8_t flags = 0;     ///< bit0 invalidLlh (version ≥ 1)
  std::uint32_t itow_ms = 0;  ///< [ms]
  std::int32_t lon_1e7deg = 0, lat_1e7deg = 0;  ///< [1e-7 deg]
  std::int32_t height_mm = 0, hmsl_mm = 0;      ///< [mm]
  std::int8_t lon_hp_1e9deg = 0, lat_hp_1e9deg = 0;  ///< high-precision parts [1e-9 deg], −99..99
  std::int8_t height_hp_0p1mm = 0, hmsl_hp_0p1mm = 0;  ///< [0.1 mm], −9..9
  std::uint32_t h_acc_0p1mm = 0, v_acc_0p1mm = 0;      ///< accuracy estimates [0.1 mm]

  double latDeg() const { return lat_1e7deg * 1e-7 + lat_hp_1e9deg * 1e-9; }
  double lonDeg() const { return lon_1e7deg * 1e-7 + lon_hp_1e9deg * 1e-9; }
  double heightM() const { return height_mm * 1e-3 + height_hp_0p1mm * 1e-4; }
  double hmslM() const { return hmsl_mm * 1e-3 + hmsl_hp_0p1mm * 1e-4; }
  bool invalidLlh() const { return flags & 0x01; }
};

/// UBX-NAV-COV (0x01 0x36, 64 bytes): position and velocity covariance in NED.
struct NavCov {
  std::uint32_t itow_ms = 0;  ///< [ms]
  std::uint8_t version = 0;
  bool pos_cov_valid = false, vel_cov_valid = false;
  float pos_nn = 0, pos_ne = 0, pos_nd = 0, pos_ee = 0, pos_ed = 0, pos_dd = 0;  ///< [m²]
  float vel_nn = 0, vel_ne = 0, vel_nd = 0, vel_ee = 0, vel_ed = 0, vel_dd = 0;  ///< [m²/s²]
};

/// UBX-NAV-STATUS (0x01 0x03, 16 bytes): receiver navigation status.
struct NavStatus {
  std::uint32_t itow_ms = 0;  ///< [ms]
  std::uint8_t gps_fix = 0;   ///< see FixType
  std::uint8_t flags = 0;     ///< bit0 gpsFixOk, bit1 diffSoln, bit2 wknSet, bit3 towSet
  std::uint8_t fix_stat = 0;  ///< bit0 diffCorr, bit1 carrSolnValid
  std::uint8_t flags2 = 0;    ///< bits 6-7 carrSoln (1 float, 2 fixed)
  std::uint32_t ttff_ms = 0;  ///< time to first fix [ms]
  std::uint32_t msss_ms = 0;  ///< milliseconds since start-up [ms]
};

/// UBX-NAV-DOP (0x01 0x04, 18 bytes): dilutions of precision [0.01].
struct NavDop {
  std::uint32_t itow_ms = 0;  ///< [ms]
  std::uint16_t gdop = 0, pdop = 0, tdop = 0, vdop = 0, hdop = 0, ndop = 0, edop = 0;  ///< [0.01]
};

/// UBX-NAV-RELPOSNED (0x01 0x3C; version 0: 40 bytes, version 1: 64 bytes): relative position
/// of the rover antenna from the reference station (or the moving base).
struct NavRelposned {
  std::uint8_t version = 0;
  std::uint16_t ref_station_id = 0;
  std::uint32_t itow_ms = 0;  ///< [ms]
  std::int32_t rel_pos_n_cm = 0, rel_pos_e_cm = 0, rel_pos_d_cm = 0;  ///< [cm]
  std::int32_t rel_pos_length_cm = 0;   ///< [cm], version 1 only
  std::int32_t rel_pos_heading_1e5deg = 0;  ///< [1e-5 deg], version 1 only
  std::int8_t rel_pos_hp_n_0p1mm = 0, rel_pos_hp_e_0p1mm = 0, rel_pos_hp_d_0p1mm = 0;  ///< [0.1 mm]
  std::int8_t rel_pos_hp_length_0p1mm = 0;  ///< [0.1 mm], version 1 only
  std::uint32_t acc_n_0p1mm = 0, acc_e_0p1mm = 0, acc_d_0p1mm = 0;  ///< [0.1 mm]
  std::uint32_t acc_length_0p1mm = 0;  ///< [0.1 mm], version 1 only
  std::uint32_t acc_heading_1e5deg = 0;  ///< [1e-5 deg], version 1 only
  std::uint32_t flags = 0;  ///< bit0 gnssFixOK, bit1 diffSoln, bit2 relPosValid, bits 3-4 carrSoln

  double nM() const { return rel_pos_n_cm * 1e-2 + rel_pos_hp_n_0p1mm * 1e-4; }
  double eM() const { return rel_pos_e_cm * 1e-2 + rel_pos_hp_e_0p1mm * 1e-4; }
  double dM() const { return rel_pos_d_cm * 1e-2 + rel_pos_hp_d_0p1mm * 1e-4; }
  bool relPosValid() const { return flags & 0x04; }
  int carrSoln() const { return (flags >> 3) & 0x03; }
};

std::optional<NavPvt> parseNavPvt(std::span<const std::uint8_t> payload);
std::optional<NavHpposllh> parseNavHpposllh(std::span<const std::uint8_t> payload);
std::optional<NavCov> parseNavCov(std::span<const std::uint8_t> payload);
std::optional<NavStatus> parseNavStatus(std::span<const std::uint8_t> payload);
std::optional<NavDop> parseNavDop(std::span<const std::uint8_t> payload);
std::optional<NavRelposned> parseNavRelposned(std::span<const std::uint8_t> payload);

/// GPS time of week [ms] of any NAV message (all start with iTOW, except HPPOSLLH and
/// RELPOSNED where it is at byte 4); nullopt for other messages or short payloads.
std::optional<std::uint32_t> navItow(std::uint8_t cls, std::uint8_t id, std::span<const std::uint8_t> payload);

}  // namespace furrow::drivers::gnss::ubx
