#pragma once
/// @file
/// A GNSS position fix as furrow uses it: time, geodetic position, covariance in the local ENU
/// tangent plane at the fix, and the receiver's quality indicators. Produced by the drivers
/// (NMEA/UBX parsers), the dataset readers and the field generator; consumed by the SLAM.

#include <cstdint>
#include <optional>

#include "furrow/common/types.hpp"

namespace furrow::gnss {

/// Fix quality, ordered from worst to best position quality except dead reckoning.
enum class FixQuality : std::uint8_t {
  kNone = 0,           ///< no fix
  kSingle = 1,         ///< autonomous single-point (SPS)
  kDgps = 2,           ///< differential (DGPS/SBAS)
  kRtkFloat = 3,       ///< RTK with float ambiguities
  kRtkFixed = 4,       ///< RTK with fixed ambiguities
  kDeadReckoning = 5,  ///< receiver's own dead reckoning / estimated
};

/// Where a fix's covariance came from (in order of preference).
enum class CovarianceSource : std::uint8_t {
  kReceiver = 0,  ///< the receiver's own accuracy (NMEA GST, UBX hAcc/vAcc or NAV-COV)
  kHdop = 1,      ///< diag(HDOP², HDOP², (2·HDOP)²) m², as the Rosario dataset does
  kDefault = 2,   ///< a configured default
};

struct Fix {
  TimeNs t_ns = 0;             ///< time stamp on the sensor time base [ns]
  double lat_deg = 0.0;        ///< WGS84 latitude [deg], north positive
  double lon_deg = 0.0;        ///< WGS84 longitude [deg], east positive
  double h_ellipsoid_m = 0.0;  ///< height above the WGS84 ellipsoid [m]
  std::optional<double> h_msl_m;  ///< height above mean sea level [m], if reported
  Mat3<double> cov_enu_m2 = Mat3<double>::Identity();  ///< covariance in local E, N, U [m²]
  CovarianceSource cov_source = CovarianceSource::kDefault;
  FixQuality quality = FixQuality::kNone;
  int satellites = 0;          ///< satellites used in the solution (0 if unknown)
  double hdop = 0.0;           ///< horizontal dilution of precision (0 if unknown)
  std::optional<TimeNs> t_utc_ns;  ///< receiver UTC time since the Unix epoch [ns], if known
};

}  // namespace furrow::gnss
