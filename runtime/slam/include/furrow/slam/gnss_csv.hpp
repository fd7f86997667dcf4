#pragma once
/// @file
/// Reader of the GNSS fix files `furrow-sim` writes (`gnss.csv`, `gnss_rtk.csv`): one fix per
/// line, comma-separated, a `#` header line naming the 16 columns
///
///     #t_ns,lat_deg,lon_deg,h_ellipsoid_m,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_ne_m2,cov_nn_m2,
///      cov_nu_m2,cov_ue_m2,cov_un_m2,cov_uu_m2,quality,satellites,hdop
///
/// t_ns: stamp on the sensor time base [ns]; lat/lon: WGS84 [deg]; h: ellipsoidal height [m];
/// then the 3x3 covariance of the fix in the local E, N, U frame, row-major [m²]; the fix
/// quality (`gnss::FixQuality` as a number, 0..5), the number of satellites and the HDOP.
///
/// The reader is strict: a line with another number of columns, a field that is not a number, a
/// non-finite value, a latitude/longitude out of range, a negative variance, an asymmetric
/// covariance, an unknown quality code or a stamp earlier than the previous line's is a
/// `furrow::InvalidInput` (`furrow::TimeOrderError` for the stamp) whose message starts with
/// `file:line:`. Lines starting with `#` and empty lines are skipped. Whether a fix is good
/// enough to use is the SLAM's own decision (its GNSS gating), not the reader's.

#include <filesystem>
#include <string>
#include <vector>

#include "furrow/gnss/fix.hpp"

namespace furrow::slam {

/// Parses one data line of a `gnss.csv` file. `where` ("file:line") prefixes every error
/// message. The fix's `cov_source` is `kReceiver` (the file carries the receiver's covariance).
gnss::Fix parseGnssCsvLine(const std::string& line, const std::string& where);

/// Reads a whole `gnss.csv` file (see the file comment for the format and the checks), in file
/// order, which must be non-decreasing in `t_ns`. Throws `furrow::InvalidInput` naming the file
/// when it cannot be opened.
std::vector<gnss::Fix> loadGnssCsv(const std::filesystem::path& file);

}  // namespace furrow::slam
