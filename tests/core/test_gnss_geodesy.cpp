// LLA ↔ ECEF ↔ ENU against independent values (RTKLIB's unit-test point, GeographicLib's
// CartConvert), re-anchoring, covariance rotation, and the covariance source/floor rules.
#include <catch2/catch.hpp>

#include <limits>

#include "furrow/gnss/covariance.hpp"
#include "furrow/gnss/enu.hpp"
#include "numdiff.hpp"

using namespace furrow;
using namespace furrow::gnss;

TEST_CASE("ECEF <-> geodetic on RTKLIB's test point", "[gnss]") {
  // RTKLIB's utest (pos2ecef/ecef2pos): ECEF (-3517319.7701, 4131667.9161, 3341265.1227) m
  // ↔ 31.796021375°, 130.40799917°, 68.863206206 m. RTKLIB's numbers carry ~0.3 mm rounding.
  const Vec3<double> x_ref(-3517319.7701, 4131667.9161, 3341265.1227);
  const Geodetic g = ecefToGeodetic(x_ref);
  CHECK(g.lat_deg == Approx(31.796021375).margin(1e-8));
  CHECK(g.lon_deg == Approx(130.40799917).margin(1e-8));
  CHECK(g.h_m == Approx(68.863206206).margin(1e-4));
  const Vec3<double> x = geodeticToEcef(Geodetic{31.796021375, 130.40799917, 68.863206206});
  CHECK((x - x_ref).norm() < 1e-3);
}

TEST_CASE("ENU and ECEF against GeographicLib CartConvert", "[gnss]") {
  // Numbers printed by GeographicLib 2.1.2's CartConvert, run once:
  //   CartConvert -p 9 -l -33 -60.65 30     (local ENU at the anchor)
  //   CartConvert -p 9                      (geocentric)
  // on the input lines "-33.000900 -60.649000 35.5", "-32.990000 -60.660000 28.0",
  // "-33.020000 -60.600000 100.0".
  const std::vector<Geodetic> pts{{-33.0009, -60.649, 35.5}, {-32.99, -60.66, 28.0}, {-33.02, -60.6, 100.0}};
  const std::vector<Vec3<double>> enu{{93.452785551, -99.815020378, 5.498532097},
                                      {-934.641650389, 1109.004140249, -2.165187099},
                                      {4671.678801155, -2219.237756627, 67.903313598}};
  const std::vector<Vec3<double>> ecef{{2624529.288558816, -4667117.195465846, -3454061.686983996},
                                       {2623952.703769848, -4668189.369667983, -3453043.711971381},
                                       {2627979.732341567, -4663912.673918688, -3455873.172533899}};
  const LocalEnu frame(Geodetic{-33.0, -60.65, 30.0});
  for (std::size_t i = 0; i < pts.size(); ++i) {
    CHECK((frame.toEnu(pts[i]) - enu[i]).norm() < 2e-9);
    CHECK((geodeticToEcef(pts[i]) - ecef[i]).norm() < 2e-9);
    CHECK((frame.ecefToEnu(ecef[i]) - enu[i]).norm() < 1e-8);
    CHECK((frame.enuToEcef(enu[i]) - ecef[i]).norm() < 1e-8);
    const Geodetic back = frame.toGeodetic(enu[i]);
    CHECK(back.lat_deg == Approx(pts[i].lat_deg).margin(1e-11));
    CHECK(back.lon_deg == Approx(pts[i].lon_deg).margin(1e-11));
    CHECK(back.h_m == Approx(pts[i].h_m).margin(1e-8));
  }
  // The anchor maps to the origin, and the ENU axes: north is +y, east is +x, up is +z.
  CHECK(frame.toEnu(frame.anchor()).norm() < 1e-9);
  CHECK(frame.toEnu(Geodetic{-32.9999, -60.65, 30.0}).y() > 11.0);
  CHECK(frame.toEnu(Geodetic{-33.0, -60.6499, 30.0}).x() > 9.0);
  CHECK(frame.toEnu(Geodetic{-33.0, -60.65, 40.0}).z() == Approx(10.0).margin(1e-6));
}

TEST_CASE("re-anchoring and covariance rotation between tangent planes", "[gnss]") {
  LocalEnu a(Geodetic{-33.0, -60.65, 30.0});
  const LocalEnu old_frame = a;
  const Vec3<double> p_old(250.0, -120.0, 3.0);
  a.reset(Geodetic{-33.01, -60.64, 31.0});
  const Vec3<double> p_new = a.fromOther(old_frame, p_old);
  // Same physical point in both frames.
  CHECK((a.enuToEcef(p_new) - old_frame.enuToEcef(p_old)).norm() < 1e-8);
  // The rotation between tangent planes is a rotation, identity at the anchor, and agrees with
  // finite differences of the ENU mapping.
  const Geodetic far{-33.05, -60.55, 30.0};
  const Mat3<double> R = a.rotationFromEnuAt(far);
  CHECK((R.transpose() * R - Mat3<double>::Identity()).norm() < 1e-12);
  CHECK((a.rotationFromEnuAt(a.anchor()) - Mat3<double>::Identity()).norm() < 1e-12);
  const LocalEnu at_far(far);
  for (int k = 0; k < 3; ++k) {
    Vec3<double> d = Vec3<double>::Zero();
    d[k] = 1.0;
    const Vec3<double> col = a.fromOther(at_far, d) - a.fromOther(at_far, Vec3<double>::Zero());
    CHECK((col - R.col(k)).norm() < 1e-6);
  }
  Fix f;
  f.lat_deg = far.lat_deg;
  f.lon_deg = far.lon_deg;
  f.h_ellipsoid_m = far.h_m;
  f.cov_enu_m2 = Vec3<double>(4.0, 1.0, 9.0).asDiagonal();
  const auto m = a.measure(f);
  CHECK(m.cov_m2.trace() == Approx(14.0));
  CHECK((m.p_m - a.toEnu(far)).norm() < 1e-12);
}

TEST_CASE("geodesy rejects bad input", "[gnss]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(geodeticToEcef(Geodetic{nan, 0, 0}), InvalidInput);
  CHECK_THROWS_AS(geodeticToEcef(Geodetic{91.0, 0, 0}), InvalidInput);
  CHECK_THROWS_AS(ecefToGeodetic(Vec3<double>(1, nan, 0)), InvalidInput);
  LocalEnu unanchored;
  CHECK_FALSE(unanchored.anchored());
  CHECK_THROWS_AS(unanchored.toEnu(Geodetic{0, 0, 0}), InvalidInput);
  CHECK_THROWS_AS(LocalEnu(Geodetic{0, std::numeric_limits<double>::infinity(), 0}), InvalidInput);
  const LocalEnu e(Geodetic{10, 10, 0});
  CHECK_THROWS_AS(e.toGeodetic(Vec3<double>(nan, 0, 0)), InvalidInput);
}

TEST_CASE("covariance source preference, HDOP heuristic and floor", "[gnss]") {
  CovarianceConfig cfg;
  ReceiverAccuracy rx;
  // Nothing reported, no HDOP: configured default.
  auto [c0, s0] = resolveCovariance(rx, 0.0, cfg);
  CHECK(s0 == CovarianceSource::kDefault);
  CHECK(c0(0, 0) == Approx(25.0));
  CHECK(c0(2, 2) == Approx(100.0));
  // HDOP heuristic of the Rosario dataset.
  auto [c1, s1] = resolveCovariance(rx, 1.5, cfg);
  CHECK(s1 == CovarianceSource::kHdop);
  CHECK(c1(0, 0) == Approx(2.25));
  CHECK(c1(1, 1) == Approx(2.25));
  CHECK(c1(2, 2) == Approx(9.0));
  // GST wins over HDOP; E takes σ_lon, N σ_lat.
  rx.sigma_lat_m = 0.02;
  rx.sigma_lon_m = 0.03;
  rx.sigma_alt_m = 0.05;
  auto [c2, s2] = resolveCovariance(rx, 1.5, cfg);
  CHECK(s2 == CovarianceSource::kReceiver);
  CHECK(c2(0, 0) == Approx(0.0009));
  CHECK(c2(1, 1) == Approx(0.0004));
  CHECK(c2(2, 2) == Approx(0.0025));
  // NAV-COV (NED) wins over all and is converted to ENU.
  Mat3<double> ned;
  ned << 4, 1, 0.5, 1, 9, -0.2, 0.5, -0.2, 16;
  rx.cov_ned_m2 = ned;
  auto [c3, s3] = resolveCovariance(rx, 1.5, cfg);
  CHECK(s3 == CovarianceSource::kReceiver);
  CHECK(c3(0, 0) == Approx(9.0));   // E = N-E-D's E
  CHECK(c3(1, 1) == Approx(4.0));   // N
  CHECK(c3(2, 2) == Approx(16.0));  // U
  CHECK(c3(0, 2) == Approx(0.2));   // cov(E, U) = -cov(E, D)
  CHECK(c3(1, 2) == Approx(-0.5));
  // A reported zero never becomes infinite weight: the floor applies.
  ReceiverAccuracy zero;
  zero.h_acc_m = 0.0;
  zero.v_acc_m = 0.0;
  auto [c4, s4] = resolveCovariance(zero, 0.8, cfg);
  CHECK(s4 == CovarianceSource::kReceiver);
  CHECK(c4(0, 0) == Approx(1e-4));
  CHECK(c4(2, 2) == Approx(4e-4));
  CHECK(c4.llt().info() == Eigen::Success);
  // NaN σ is ignored in favour of the next source; NaN matrix or indefinite matrix rejected.
  ReceiverAccuracy bad;
  bad.sigma_lat_m = std::numeric_limits<double>::quiet_NaN();
  bad.sigma_lon_m = 0.1;
  bad.sigma_alt_m = 0.1;
  CHECK(resolveCovariance(bad, 2.0, cfg).second == CovarianceSource::kHdop);
  Mat3<double> indefinite = Vec3<double>(1.0, -1.0, 1.0).asDiagonal();
  CHECK_THROWS_AS(applyFloor(indefinite, cfg), NotPositiveDefinite);
  Mat3<double> nanm = Mat3<double>::Identity();
  nanm(1, 1) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(applyFloor(nanm, cfg), InvalidInput);
  Fix f;
  f.hdop = 2.0;
  assignCovariance(f, ReceiverAccuracy{}, cfg);
  CHECK(f.cov_source == CovarianceSource::kHdop);
  CHECK(f.cov_enu_m2(2, 2) == Approx(16.0));
}
