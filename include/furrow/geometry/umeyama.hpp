#pragma once
/// @file
/// Least-squares alignment of two corresponding point sets.
///
/// - `umeyama`: similarity or rigid alignment, S. Umeyama, "Least-squares estimation of
///   transformation parameters between two point patterns", IEEE TPAMI 13(4), 1991.
/// - `alignPositionYaw`: the 4-DoF variant (rotation about z + translation) for two frames that
///   are both gravity-aligned (z up), e.g. a local ENU frame and a visual-inertial world frame.
///
/// Both find the transform that maps `src` onto `dst`: dst_i ≈ s R src_i + t, and report rather
/// than silently return a meaningless answer when the geometry does not determine it.

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <string>

#include "furrow/common/types.hpp"

namespace furrow::geometry {

/// Why an alignment was (not) computed.
enum class AlignStatus {
  kOk = 0,
  kSizeMismatch,   ///< src and dst have different numbers of points
  kTooFewPoints,   ///< fewer points than the model needs (3 for umeyama, 2 for position+yaw)
  kNonFinite,      ///< a coordinate is NaN or Inf
  kDegenerate,     ///< the points are (nearly) coincident or collinear for the model used
};

inline const char* toString(AlignStatus s) {
  switch (s) {
    case AlignStatus::kOk: return "ok";
    case AlignStatus::kSizeMismatch: return "size mismatch";
    case AlignStatus::kTooFewPoints: return "too few points";
    case AlignStatus::kNonFinite: return "non-finite coordinate";
    case AlignStatus::kDegenerate: return "degenerate geometry";
  }
  return "unknown";
}

/// Result of an alignment: dst ≈ scale * R * src + t.
template <typename T>
struct Alignment {
  AlignStatus status = AlignStatus::kTooFewPoints;
  std::string reason;                       ///< human-readable explanation when not ok
  Mat3<T> R = Mat3<T>::Identity();          ///< rotation src → dst
  Vec3<T> t = Vec3<T>::Zero();              ///< translation [units of dst]
  T scale = T(1);                           ///< similarity scale (1 when not estimated)
  T rms = T(0);                             ///< sqrt(mean ||dst_i - (s R src_i + t)||²)
  int n = 0;                                ///< number of pairs used
  /// Singular values of the centred source cloud divided by sqrt(n), descending [units of src]:
  /// the spread of the points along their principal axes.
  Vec3<T> spread = Vec3<T>::Zero();
  bool ok() const { return status == AlignStatus::kOk; }
  /// Apply the transform to a source point.
  Vec3<T> apply(const Vec3<T>& p) const { return scale * (R * p) + t; }
};

/// Default relative threshold on the spread below which an axis counts as absent.
template <typename T>
constexpr T defaultDegeneracyRatio() {
  return std::is_same_v<T, float> ? T(1e-4) : T(1e-8);
}

namespace detail {

template <typename T>
bool checkInput(const Eigen::Matrix<T, 3, Eigen::Dynamic>& src,
                const Eigen::Matrix<T, 3, Eigen::Dynamic>& dst, int min_points, Alignment<T>& out) {
  out.n = static_cast<int>(src.cols());
  if (src.cols() != dst.cols()) {
    out.status = AlignStatus::kSizeMismatch;
    out.reason = "src has " + std::to_string(src.cols()) + " points, dst " +
                 std::to_string(dst.cols());
    return false;
  }
  if (src.cols() < min_points) {
    out.status = AlignStatus::kTooFewPoints;
    out.reason = "need at least " + std::to_string(min_points) + " point pairs, got " +
                 std::to_string(src.cols());
    return false;
  }
  if (!src.allFinite() || !dst.allFinite()) {
    out.status = AlignStatus::kNonFinite;
    out.reason = "a point coordinate is NaN or Inf";
    return false;
  }
  return true;
}

template <typename T>
T residualRms(const Eigen::Matrix<T, 3, Eigen::Dynamic>& src,
              const Eigen::Matrix<T, 3, Eigen::Dynamic>& dst, const Alignment<T>& a) {
  Eigen::Matrix<T, 3, Eigen::Dynamic> pred = (a.scale * a.R) * src;
  pred.colwise() += a.t;
  return std::sqrt((dst - pred).squaredNorm() / T(src.cols()));
}


}  // namespace detail

/// Umeyama (1991) alignment: argmin over (s, R, t) of Σ ||dst_i - (s R src_i + t)||².
///
/// With μ and σ² the means and the source variance and Σ = 1/n Σ (dst_i - μ_d)(src_i - μ_s)ᵀ = U D Vᵀ:
/// R = U S Vᵀ with S = diag(1, 1, det(U)det(V)), s = tr(D S) / σ²_s (or 1), t = μ_d - s R μ_s.
///
/// Refuses (status ≠ kOk, R = I) with fewer than 3 pairs, NaN/Inf, or a source cloud whose
/// second principal spread is below `degeneracy_ratio` times the first (coincident or collinear
/// points: the rotation about the line is then undetermined).
template <typename T>
Alignment<T> umeyama(const Eigen::Matrix<T, 3, Eigen::Dynamic>& src,
                     const Eigen::Matrix<T, 3, Eigen::Dynamic>& dst, bool with_scale,
                     T degeneracy_ratio = defaultDegeneracyRatio<T>()) {
  Alignment<T> out;
  if (!detail::checkInput(src, dst, 3, out)) return out;
  const T n = T(src.cols());
  const Vec3<T> mu_s = src.rowwise().mean();
  const Vec3<T> mu_d = dst.rowwise().mean();
  const Eigen::Matrix<T, 3, Eigen::Dynamic> xs = src.colwise() - mu_s;
  const Eigen::Matrix<T, 3, Eigen::Dynamic> xd = dst.colwise() - mu_d;

  const Mat3<T> Css = xs * xs.transpose() / n;
  Eigen::SelfAdjointEigenSolver<Mat3<T>> es(Css);
  const Vec3<T> ev = es.eigenvalues().cwiseMax(T(0)).cwiseSqrt();  // ascending
  out.spread = Vec3<T>(ev[2], ev[1], ev[0]);
  if (!(out.spread[0] > T(0)) || out.spread[1] <= degeneracy_ratio * out.spread[0]) {
    out.status = AlignStatus::kDegenerate;
    out.reason = out.spread[0] > T(0)
                     ? "source points are collinear (spread " + std::to_string(double(out.spread[0])) +
                           " along the line, " + std::to_string(double(out.spread[1])) + " across)"
                     : "source points coincide";
    return out;
  }

  const Mat3<T> Sigma = xd * xs.transpose() / n;
  Eigen::JacobiSVD<Mat3<T>> svd(Sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3<T>& U = svd.matrixU();
  const Mat3<T>& V = svd.matrixV();
  Vec3<T> S = Vec3<T>::Ones();
  if (U.determinant() * V.determinant() < T(0)) S[2] = T(-1);
  out.R = U * S.asDiagonal() * V.transpose();
  const T var_s = xs.squaredNorm() / n;
  out.scale = with_scale ? svd.singularValues().dot(S) / var_s : T(1);
  out.t = mu_d - out.scale * (out.R * mu_s);
  out.rms = detail::residualRms(src, dst, out);
  out.status = AlignStatus::kOk;
  return out;
}

/// 4-DoF alignment of two gravity-aligned frames: argmin over (ψ, t) of
/// Σ ||dst_i - (Rz(ψ) src_i + t)||². Closed form: with centred points a_i, b_i,
/// ψ = atan2(Σ (a_x b_y - a_y b_x), Σ (a_x b_x + a_y b_y)), t = μ_d - Rz(ψ) μ_s.
///
/// Well posed as soon as the source points have a horizontal extent (a straight crop row is
/// enough). Refuses with fewer than 2 pairs, NaN/Inf, or when the horizontal spread is below
/// `degeneracy_ratio` times max(1, |μ_s|) (all points on one vertical).
template <typename T>
Alignment<T> alignPositionYaw(const Eigen::Matrix<T, 3, Eigen::Dynamic>& src,
                              const Eigen::Matrix<T, 3, Eigen::Dynamic>& dst,
                              T degeneracy_ratio = defaultDegeneracyRatio<T>()) {
  Alignment<T> out;
  if (!detail::checkInput(src, dst, 2, out)) return out;
  const T n = T(src.cols());
  const Vec3<T> mu_s = src.rowwise().mean();
  const Vec3<T> mu_d = dst.rowwise().mean();
  const Eigen::Matrix<T, 3, Eigen::Dynamic> xs = src.colwise() - mu_s;
  const Eigen::Matrix<T, 3, Eigen::Dynamic> xd = dst.colwise() - mu_d;

  const Mat3<T> Css = xs * xs.transpose() / n;
  Eigen::SelfAdjointEigenSolver<Mat3<T>> es(Css);
  const Vec3<T> ev = es.eigenvalues().cwiseMax(T(0)).cwiseSqrt();
  out.spread = Vec3<T>(ev[2], ev[1], ev[0]);
  const T horizontal = std::sqrt(xs.topRows(2).squaredNorm() / n);
  const T scale_ref = std::max(T(1), mu_s.norm());
  if (!(horizontal > degeneracy_ratio * scale_ref)) {
    out.status = AlignStatus::kDegenerate;
    out.reason = "source points have no horizontal extent (spread " +
                 std::to_string(double(horizontal)) + "): yaw is unobservable";
    return out;
  }
  T c = T(0), s = T(0);
  for (Eigen::Index i = 0; i < xs.cols(); ++i) {
    c += xs(0, i) * xd(0, i) + xs(1, i) * xd(1, i);
    s += xs(0, i) * xd(1, i) - xs(1, i) * xd(0, i);
  }
  const T yaw = std::atan2(s, c);
  out.R = Eigen::AngleAxis<T>(yaw, Vec3<T>::UnitZ()).toRotationMatrix();
  out.t = mu_d - out.R * mu_s;
  out.scale = T(1);
  out.rms = detail::residualRms(src, dst, out);
  out.status = AlignStatus::kOk;
  return out;
}

/// Horizontal spread of a point set about its centroid, sqrt(1/n Σ (x_c² + y_c²)) [units of p].
template <typename T>
T horizontalSpread(const Eigen::Matrix<T, 3, Eigen::Dynamic>& p) {
  if (p.cols() == 0) return T(0);
  const Eigen::Matrix<T, 2, Eigen::Dynamic> c = p.topRows(2).colwise() - p.topRows(2).rowwise().mean();
  return std::sqrt(c.squaredNorm() / T(p.cols()));
}

/// First-order standard deviation of the yaw of an alignment [rad], for isotropic position noise
/// of σ per axis on the pairs: σ_ψ ≈ σ / sqrt(Σ ρ_i²), ρ_i the horizontal distance of source point
/// i from the centroid (Fisher information of ψ in the 4-DoF problem). With `sigma_m` ≤ 0 the
/// noise is estimated from the residual: σ² = n·rms² / (3n - 4). Infinite when ρ = 0.
template <typename T>
T yawStdDev(const Eigen::Matrix<T, 3, Eigen::Dynamic>& src, const Alignment<T>& a, T sigma_m = T(-1)) {
  const T n = T(src.cols());
  const T rho2 = horizontalSpread(src) * horizontalSpread(src) * n;
  T sigma = sigma_m;
  if (!(sigma > T(0))) {
    const T dof = T(3) * n - T(4);
    sigma = dof > T(0) ? std::sqrt(n * a.rms * a.rms / dof) : T(0);
  }
  if (!(rho2 > T(0))) return std::numeric_limits<T>::infinity();
  return sigma / (a.scale * std::sqrt(rho2));
}

}  // namespace furrow::geometry
