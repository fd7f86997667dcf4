#pragma once
/// @file
/// Alignment of the GNSS frame A0 (local ENU at the anchor fix) with the SLAM world frame W.
///
/// Cremona et al. (2023), Sec. 3.2: once N fixes (default 20) are associated with keyframes,
/// T_W_A0 is estimated by Umeyama's method without scale on the pairs (p_A0 of the fix,
/// estimated antenna position p_W = R_WB t_BA + t_WB). W is gravity-aligned after the IMU
/// initialisation, as is ENU, so the 4-DoF variant (yaw + translation) is also offered: it is
/// well posed on a straight crop row, where the full rotation about the row is not.
///
/// Every alignment reports its residual RMS and yaw observability (horizontal spread of the
/// pairs and first-order yaw standard deviation) and refuses, with a reason, degenerate
/// geometry.

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"
#include "furrow/geometry/umeyama.hpp"
#include "furrow/gnss/association.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/lie/se3.hpp"

namespace furrow::gnss {

enum class AlignmentModel {
  kSe3,          ///< full rotation + translation (the paper)
  kPositionYaw,  ///< yaw + translation; roll and pitch from gravity (both frames z-up)
};

struct AlignmentConfig {
  AlignmentModel model = AlignmentModel::kSe3;
  int n_pairs = 20;                      ///< use the first N pairs (the paper: 20); ≤ 0 = all
  double min_horizontal_spread_m = 2.0;  ///< refuse below this horizontal spread [m]
  /// SE3 only: refuse when the spread across the main direction is below this [m] (rotation
  /// about a straight path is unobservable).
  double min_cross_spread_m = 0.5;
  double max_yaw_std_deg = 5.0;  ///< refuse when the first-order yaw σ exceeds this [deg]
  double max_rms_m = std::numeric_limits<double>::infinity();  ///< refuse above this residual RMS [m]
  /// Position noise per axis used for the σ estimates [m]; ≤ 0: estimated from the residual.
  double sigma_m = -1.0;
};

/// The estimated T_W_A0 and its quality.
struct GnssAlignment {
  bool ok = false;
  std::string reason;           ///< why it was refused (empty when ok)
  AlignmentModel model = AlignmentModel::kSe3;
  SE3<double> T_W_A0;           ///< maps A0 (ENU) coordinates into W
  double rms_m = 0;             ///< residual RMS of ||p_W - T_W_A0 p_A0|| [m]
  double horizontal_spread_m = 0;  ///< sqrt(mean horizontal squared distance to the centroid) [m]
  Vec3<double> spread_m = Vec3<double>::Zero();  ///< principal spreads of the A0 points [m]
  double yaw_std_deg = 0;       ///< first-order σ of the yaw [deg]
  /// SE3: first-order σ of the worst-determined rotation (about the main direction) [deg].
  double worst_rotation_std_deg = 0;
  int n_used = 0;
};

/// Antenna position in W: p_W = R_WB t_BA + t_WB, with t_BA the lever arm in the body frame [m].
inline Vec3<double> antennaPosition(const SE3<double>& T_W_B, const Vec3<double>& t_B_A) { return T_W_B * t_B_A; }

/// Estimate T_W_A0 from pairs (p_A0[i] fix position in A0, p_W[i] estimated antenna position in
/// W) with the model, thresholds and number of pairs of `cfg`.
inline GnssAlignment alignGnssToWorld(const std::vector<Vec3<double>>& p_A0,
                                      const std::vector<Vec3<double>>& p_W,
                                      const AlignmentConfig& cfg = {}) {
  GnssAlignment out;
  out.model = cfg.model;
  if (p_A0.size() != p_W.size()) {
    out.reason = "different numbers of fix and antenna positions";
    return out;
  }
  const std::size_t n = cfg.n_pairs > 0 ? std::min<std::size_t>(std::size_t(cfg.n_pairs), p_A0.size())
                                        : p_A0.size();
  Eigen::Matrix<double, 3, Eigen::Dynamic> src(3, n), dst(3, n);
  for (std::size_t i = 0; i < n; ++i) {
    src.col(Eigen::Index(i)) = p_A0[i];
    dst.col(Eigen::Index(i)) = p_W[i];
  }
  out.n_used = int(n);
  const geometry::Alignment<double> a = cfg.model == AlignmentModel::kSe3
                                            ? geometry::umeyama<double>(src, dst, false)
                                            : geometry::alignPositionYaw<double>(src, dst);
  out.spread_m = a.spread;
  out.horizontal_spread_m = geometry::horizontalSpread<double>(src);
  if (!a.ok()) {
    out.reason = std::string(geometry::toString(a.status)) + ": " + a.reason;
    return out;
  }
  out.T_W_A0 = SE3<double>(SO3<double>::fromMatrix(a.R), a.t);
  out.rms_m = a.rms;
  const double rad2deg = 180.0 / M_PI;
  out.yaw_std_deg = geometry::yawStdDev<double>(src, a, cfg.sigma_m) * rad2deg;
  if (cfg.model == AlignmentModel::kSe3) {
    // Information about a rotation about the main axis: Σ distance² to that axis = n (s1² + s2²).
    double sigma = cfg.sigma_m;
    if (!(sigma > 0)) {
      const double dof = 3.0 * double(n) - 6.0;
      sigma = dof > 0 ? std::sqrt(double(n) * a.rms * a.rms / dof) : 0.0;
    }
    const double info = double(n) * (a.spread[1] * a.spread[1] + a.spread[2] * a.spread[2]);
    out.worst_rotation_std_deg = info > 0 ? sigma / std::sqrt(info) * rad2deg
                                          : std::numeric_limits<double>::infinity();
  }
  auto refuse = [&](std::string why) {
    out.ok = false;
    out.reason = std::move(why);
    return out;
  };
  if (out.horizontal_spread_m < cfg.min_horizontal_spread_m)
    return refuse("horizontal spread " + std::to_string(out.horizontal_spread_m) + " m below " +
                  std::to_string(cfg.min_horizontal_spread_m) + " m: yaw is not observable");
  if (cfg.model == AlignmentModel::kSe3 && a.spread[1] < cfg.min_cross_spread_m)
    return refuse("pairs nearly collinear (spread across the path " + std::to_string(a.spread[1]) +
                  " m below " + std::to_string(cfg.min_cross_spread_m) +
                  " m): rotation about the path is not observable; use the position+yaw model");
  if (!(out.yaw_std_deg <= cfg.max_yaw_std_deg))
    return refuse("yaw standard deviation " + std::to_string(out.yaw_std_deg) + " deg above " +
                  std::to_string(cfg.max_yaw_std_deg) + " deg");
  if (!(out.rms_m <= cfg.max_rms_m))
    return refuse("residual RMS " + std::to_string(out.rms_m) + " m above " + std::to_string(cfg.max_rms_m) + " m");
  out.ok = true;
  return out;
}

/// The paper's A0: the ENU frame anchored at the first fix (in time) that was associated with a
/// keyframe. Throws InvalidInput when the association has no links.
inline LocalEnu anchorAtFirstLink(const std::vector<Fix>& fixes, const Association& assoc) {
  if (assoc.links.empty()) throw InvalidInput("cannot anchor A0: no fix is associated with a keyframe");
  const FixLink* first = &assoc.links.front();
  for (const auto& l : assoc.links)
    if (fixes.at(l.fix).t_ns < fixes.at(first->fix).t_ns) first = &l;
  return LocalEnu::atFix(fixes.at(first->fix));
}

/// Pairs for alignGnssToWorld, in fix time order.
struct AlignmentPairs {
  std::vector<Vec3<double>> p_A0;    ///< fix positions in A0 [m]
  std::vector<Vec3<double>> p_W;     ///< estimated antenna positions in W [m]
  std::vector<std::size_t> fix;      ///< index of the fix of each pair
};

/// Build (fix in A0, antenna in W) pairs from an association: the body pose is the link's own
/// (propagated association) or else its keyframe's `T_W_B_kf[link.keyframe]`; the antenna is at
/// `t_B_A` [m] in the body frame. Throws InvalidInput on an out-of-range keyframe index.
inline AlignmentPairs makeAlignmentPairs(const std::vector<Fix>& fixes, const Association& assoc,
                                         std::span<const SE3<double>> T_W_B_kf, const Vec3<double>& t_B_A,
                                         const LocalEnu& A0) {
  std::vector<const FixLink*> links;
  for (const auto& l : assoc.links) links.push_back(&l);
  std::stable_sort(links.begin(), links.end(),
                   [&](const FixLink* a, const FixLink* b) { return fixes.at(a->fix).t_ns < fixes.at(b->fix).t_ns; });
  AlignmentPairs out;
  for (const FixLink* l : links) {
    if (!l->T_W_B && l->keyframe >= T_W_B_kf.size())
      throw InvalidInput("alignment pairs: keyframe index " + std::to_string(l->keyframe) + " out of range");
    const SE3<double>& T = l->T_W_B ? *l->T_W_B : T_W_B_kf[l->keyframe];
    out.p_A0.push_back(A0.toEnu(fixes.at(l->fix)));
    out.p_W.push_back(antennaPosition(T, t_B_A));
    out.fix.push_back(l->fix);
  }
  return out;
}

}  // namespace furrow::gnss
