#pragma once
/// @file
/// WGS84 geodetic ↔ ECEF ↔ local ENU conversions through GeographicLib's Geocentric and
/// LocalCartesian classes (C. F. F. Karney; the ECEF → geodetic step is Vermeille's closed form,
/// J. Geodesy 76, 2002, accurate to round-off).
///
/// `LocalEnu` is the GNSS frame A0 of Cremona et al. (2023): an east-north-up tangent frame
/// anchored at a chosen fix (the first fix associated with a keyframe after IMU initialisation).
/// It can be re-anchored when the map is reset.

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/LocalCartesian.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"
#include "furrow/gnss/fix.hpp"

namespace furrow::gnss {

/// A WGS84 geodetic position.
struct Geodetic {
  double lat_deg = 0.0;  ///< latitude [deg], north positive, in [-90, 90]
  double lon_deg = 0.0;  ///< longitude [deg], east positive
  double h_m = 0.0;      ///< height above the ellipsoid [m]
};

/// Throws InvalidInput unless lat/lon/h are finite and |lat| ≤ 90°.
inline void validateGeodetic(const Geodetic& g, const char* what = "geodetic position") {
  if (!std::isfinite(g.lat_deg) || !std::isfinite(g.lon_deg) || !std::isfinite(g.h_m))
    throw InvalidInput(std::string(what) + ": non-finite latitude, longitude or height");
  if (std::abs(g.lat_deg) > 90.0)
    throw InvalidInput(std::string(what) + ": latitude " + std::to_string(g.lat_deg) +
                       " deg outside [-90, 90]");
}

/// Geodetic (WGS84) → ECEF [m].
inline Vec3<double> geodeticToEcef(const Geodetic& g) {
  validateGeodetic(g);
  Vec3<double> x;
  GeographicLib::Geocentric::WGS84().Forward(g.lat_deg, g.lon_deg, g.h_m, x[0], x[1], x[2]);
  return x;
}

/// ECEF [m] → geodetic (WGS84). Throws InvalidInput on NaN/Inf.
inline Geodetic ecefToGeodetic(const Vec3<double>& x) {
  if (!x.allFinite()) throw InvalidInput("ECEF position: non-finite coordinate");
  Geodetic g;
  GeographicLib::Geocentric::WGS84().Reverse(x[0], x[1], x[2], g.lat_deg, g.lon_deg, g.h_m);
  return g;
}

/// Rotation R_ecef_enu whose columns are the east, north and up unit vectors at (lat, lon).
inline Mat3<double> rotationEcefEnu(double lat_deg, double lon_deg) {
  constexpr double kDeg = M_PI / 180.0;
  const double sl = std::sin(lat_deg * kDeg), cl = std::cos(lat_deg * kDeg);
  const double so = std::sin(lon_deg * kDeg), co = std::cos(lon_deg * kDeg);
  Mat3<double> R;
  R << -so, -sl * co, cl * co,  //
      co, -sl * so, cl * so,    //
      0.0, cl, sl;
  return R;
}

/// Local east-north-up frame anchored at a WGS84 point (GeographicLib::LocalCartesian).
class LocalEnu {
 public:
  LocalEnu() = default;
  explicit LocalEnu(const Geodetic& anchor) { reset(anchor); }
  /// Anchored at a fix's position (the paper's A0).
  static LocalEnu atFix(const Fix& f) { return LocalEnu(Geodetic{f.lat_deg, f.lon_deg, f.h_ellipsoid_m}); }

  /// Re-anchor (e.g. when the map is reset). Throws InvalidInput on a bad anchor.
  void reset(const Geodetic& anchor) {
    validateGeodetic(anchor, "ENU anchor");
    anchor_ = anchor;
    lc_.Reset(anchor.lat_deg, anchor.lon_deg, anchor.h_m);
    anchored_ = true;
  }
  bool anchored() const { return anchored_; }
  const Geodetic& anchor() const { return anchor_; }

  /// Geodetic → ENU [m] in this frame.
  Vec3<double> toEnu(const Geodetic& g) const {
    requireAnchor();
    validateGeodetic(g);
    Vec3<double> p;
    lc_.Forward(g.lat_deg, g.lon_deg, g.h_m, p[0], p[1], p[2]);
    return p;
  }
  Vec3<double> toEnu(const Fix& f) const { return toEnu(Geodetic{f.lat_deg, f.lon_deg, f.h_ellipsoid_m}); }

  /// ENU [m] in this frame → geodetic.
  Geodetic toGeodetic(const Vec3<double>& p_enu) const {
    requireAnchor();
    if (!p_enu.allFinite()) throw InvalidInput("ENU position: non-finite coordinate");
    Geodetic g;
    lc_.Reverse(p_enu[0], p_enu[1], p_enu[2], g.lat_deg, g.lon_deg, g.h_m);
    return g;
  }

  /// ECEF ↔ ENU in this frame [m].
  Vec3<double> ecefToEnu(const Vec3<double>& x) const { return toEnu(ecefToGeodetic(x)); }
  Vec3<double> enuToEcef(const Vec3<double>& p) const { return geodeticToEcef(toGeodetic(p)); }

  /// Rotation taking a vector in the local ENU tangent frame at `g` into this frame's axes.
  /// A fix's covariance (given in ENU at the fix) is Σ_A0 = R Σ_fix Rᵀ in this frame; the
  /// difference from identity is about the angular distance from the anchor (1e-5 rad per 64 m).
  Mat3<double> rotationFromEnuAt(const Geodetic& g) const {
    requireAnchor();
    return rotationEcefEnu(anchor_.lat_deg, anchor_.lon_deg).transpose() *
           rotationEcefEnu(g.lat_deg, g.lon_deg);
  }

  /// A fix's position and covariance in this frame.
  struct Measurement {
    Vec3<double> p_m;       ///< ENU position [m]
    Mat3<double> cov_m2;    ///< covariance in this frame's axes [m²]
  };
  Measurement measure(const Fix& f) const {
    const Geodetic g{f.lat_deg, f.lon_deg, f.h_ellipsoid_m};
    const Mat3<double> R = rotationFromEnuAt(g);
    return {toEnu(g), R * f.cov_enu_m2 * R.transpose()};
  }

  /// Express a point given in another ENU frame in this one (for re-anchoring a map).
  Vec3<double> fromOther(const LocalEnu& other, const Vec3<double>& p_other) const {
    return toEnu(other.toGeodetic(p_other));
  }

 private:
  void requireAnchor() const {
    if (!anchored_) throw InvalidInput("LocalEnu used before it was anchored");
  }
  GeographicLib::LocalCartesian lc_{GeographicLib::Geocentric::WGS84()};
  Geodetic anchor_;
  bool anchored_ = false;
};

}  // namespace furrow::gnss
