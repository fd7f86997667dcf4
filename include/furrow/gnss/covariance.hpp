#pragma once
/// @file
/// The covariance of a GNSS fix in its local ENU tangent plane, from the best source available:
///   1. the receiver's own accuracy: NMEA GST (σ_lat, σ_lon, σ_alt), UBX NAV-PVT hAcc/vAcc, or
///      UBX NAV-COV (full NED position covariance);
///   2. the HDOP heuristic of the Rosario dataset (Pire et al., IJRR 2019):
///      diag(HDOP², HDOP², (2·HDOP)²) m²;
///   3. a configured default.
/// A configurable floor on the standard deviations is always applied (eigenvalues clamped to
/// floor²), so a reported zero never becomes an infinite weight in the bundle adjustment.

#include <Eigen/Eigenvalues>
#include <cmath>
#include <optional>
#include <string>
#include <utility>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"
#include "furrow/gnss/fix.hpp"

namespace furrow::gnss {

/// Configuration of the covariance choice.
struct CovarianceConfig {
  double default_sigma_h_m = 5.0;   ///< default horizontal σ per axis when nothing is reported [m]
  double default_sigma_v_m = 10.0;  ///< default vertical σ [m]
  double floor_sigma_h_m = 0.01;    ///< smallest horizontal σ ever used [m]
  double floor_sigma_v_m = 0.02;    ///< smallest vertical σ ever used [m]
};

/// What the receiver reported about its accuracy (any subset; the first present wins in the
/// order full covariance, GST, hAcc/vAcc).
struct ReceiverAccuracy {
  std::optional<Mat3<double>> cov_ned_m2;  ///< UBX NAV-COV position covariance, N-E-D axes [m²]
  std::optional<double> sigma_lat_m, sigma_lon_m, sigma_alt_m;  ///< NMEA GST σ [m]
  std::optional<double> h_acc_m, v_acc_m;  ///< UBX NAV-PVT hAcc / vAcc [m]
};

/// NED covariance → ENU covariance (E = N-row/col swap, U = -D).
inline Mat3<double> nedToEnuCovariance(const Mat3<double>& ned) {
  Mat3<double> P;  // p_enu = P p_ned
  P << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return P * ned * P.transpose();
}

/// Clamp the covariance's eigenvalues from below at the horizontal/vertical floors (applied to
/// the E-N block's and the U axis' variances respectively) and symmetrise.
/// Throws InvalidInput on NaN/Inf and NotPositiveDefinite on a clearly indefinite matrix
/// (an eigenvalue below -1e-9 times the largest).
inline Mat3<double> applyFloor(const Mat3<double>& cov, const CovarianceConfig& cfg) {
  if (!cov.allFinite()) throw InvalidInput("GNSS covariance has a NaN/Inf entry");
  if (!(cfg.floor_sigma_h_m > 0.0) || !(cfg.floor_sigma_v_m > 0.0))
    throw InvalidInput("GNSS covariance floor must be positive");
  const Mat3<double> S = 0.5 * (cov + cov.transpose());
  if ((S - cov).cwiseAbs().maxCoeff() > 1e-9 * std::max(1.0, cov.cwiseAbs().maxCoeff()))
    throw NotPositiveDefinite("GNSS covariance is not symmetric");
  Eigen::SelfAdjointEigenSolver<Mat3<double>> es(S);
  Vec3<double> lam = es.eigenvalues();
  const double lam_max = std::max(0.0, lam.maxCoeff());
  if (lam.minCoeff() < -1e-9 * std::max(lam_max, 1e-12))
    throw NotPositiveDefinite("GNSS covariance has a negative eigenvalue " +
                              std::to_string(lam.minCoeff()));
  const Mat3<double>& V = es.eigenvectors();
  for (int i = 0; i < 3; ++i) {
    // Floor interpolated by how vertical the eigenvector is: u² f_v² + (1 - u²) f_h².
    const double u2 = V(2, i) * V(2, i);
    const double f2 = u2 * cfg.floor_sigma_v_m * cfg.floor_sigma_v_m +
                      (1.0 - u2) * cfg.floor_sigma_h_m * cfg.floor_sigma_h_m;
    lam[i] = std::max(lam[i], f2);
  }
  return V * lam.asDiagonal() * V.transpose();
}

/// The covariance to use for a fix and where it came from (see the file comment for the order).
/// Non-finite or negative σ from the receiver are ignored (the next source is used).
inline std::pair<Mat3<double>, CovarianceSource> resolveCovariance(const ReceiverAccuracy& rx,
                                                                   double hdop,
                                                                   const CovarianceConfig& cfg) {
  auto good = [](const std::optional<double>& s) { return s && std::isfinite(*s) && *s >= 0.0; };
  if (rx.cov_ned_m2 && rx.cov_ned_m2->allFinite())
    return {applyFloor(nedToEnuCovariance(*rx.cov_ned_m2), cfg), CovarianceSource::kReceiver};
  if (good(rx.sigma_lat_m) && good(rx.sigma_lon_m) && good(rx.sigma_alt_m)) {
    const Vec3<double> s(*rx.sigma_lon_m, *rx.sigma_lat_m, *rx.sigma_alt_m);  // E = lon, N = lat
    return {applyFloor(s.cwiseProduct(s).asDiagonal().toDenseMatrix(), cfg), CovarianceSource::kReceiver};
  }
  if (good(rx.h_acc_m) && good(rx.v_acc_m)) {
    // hAcc is u-blox's horizontal accuracy estimate; used as σ on each horizontal axis
    // (conservative: the 2-D error is then √2 hAcc at 1σ).
    const Vec3<double> s(*rx.h_acc_m, *rx.h_acc_m, *rx.v_acc_m);
    return {applyFloor(s.cwiseProduct(s).asDiagonal().toDenseMatrix(), cfg), CovarianceSource::kReceiver};
  }
  if (std::isfinite(hdop) && hdop > 0.0) {
    const Vec3<double> v(hdop * hdop, hdop * hdop, 4.0 * hdop * hdop);
    return {applyFloor(v.asDiagonal().toDenseMatrix(), cfg), CovarianceSource::kHdop};
  }
  const Vec3<double> v(cfg.default_sigma_h_m * cfg.default_sigma_h_m,
                       cfg.default_sigma_h_m * cfg.default_sigma_h_m,
                       cfg.default_sigma_v_m * cfg.default_sigma_v_m);
  return {applyFloor(v.asDiagonal().toDenseMatrix(), cfg), CovarianceSource::kDefault};
}

/// Fill `fix.cov_enu_m2` and `fix.cov_source` from the receiver's accuracy and `fix.hdop`.
inline void assignCovariance(Fix& fix, const ReceiverAccuracy& rx, const CovarianceConfig& cfg) {
  auto [cov, src] = resolveCovariance(rx, fix.hdop, cfg);
  fix.cov_enu_m2 = cov;
  fix.cov_source = src;
}

}  // namespace furrow::gnss
