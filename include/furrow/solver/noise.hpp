#pragma once
/// @file
/// Gaussian noise models, kept apart from the factors (as in GTSAM): a factor returns the
/// unwhitened residual r, the solver whitens it with the square-root information L,
/// an upper-triangular matrix with Lᵀ L = Σ⁻¹ = Ω, so that ‖L r‖² = rᵀ Ω r is the Mahalanobis
/// norm (χ²) of r.
///
/// Every constructor validates its input: non-finite entries or a non-symmetric matrix throw
/// `furrow::InvalidInput`, a matrix that is not positive definite throws
/// `furrow::NotPositiveDefinite`.

#include <Eigen/Cholesky>
#include <cmath>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"

namespace furrow::solver {

namespace detail {
template <typename T, int N>
void checkSymmetricFinite(const Mat<T, N, N>& m, const char* what) {
  if (!m.allFinite()) throw InvalidInput(std::string("furrow::solver noise model: the ") + what + " has non-finite entries");
  const T scale = m.cwiseAbs().maxCoeff();
  const T tol = T(100) * Eigen::NumTraits<T>::epsilon() * (scale > T(0) ? scale : T(1));
  if (((m - m.transpose()).cwiseAbs().array() > tol).any())
    throw InvalidInput(std::string("furrow::solver noise model: the ") + what + " is not symmetric");
}
}  // namespace detail

/// A Gaussian noise model of dimension N: holds the upper-triangular square-root information.
template <typename T, int N>
class Gaussian {
 public:
  using Matrix = Mat<T, N, N>;
  using Vector = Mat<T, N, 1>;

  /// From a covariance Σ (symmetric positive definite): L = chol_upper(Σ⁻¹).
  static Gaussian fromCovariance(const Matrix& cov) {
    detail::checkSymmetricFinite<T, N>(cov, "covariance");
    Eigen::LLT<Matrix> llt(cov);
    if (llt.info() != Eigen::Success || !(llt.matrixLLT().diagonal().array() > T(0)).all())
      throw NotPositiveDefinite("furrow::solver noise model: the covariance is not positive definite");
    Matrix info = llt.solve(Matrix::Identity());
    info = (T(0.5) * (info + info.transpose())).eval();
    return fromInformationUnchecked(info, "inverse of the covariance");
  }
  /// From an information matrix Ω = Σ⁻¹ (symmetric positive definite): L = chol_upper(Ω).
  static Gaussian fromInformation(const Matrix& info) {
    detail::checkSymmetricFinite<T, N>(info, "information matrix");
    return fromInformationUnchecked(info, "information matrix");
  }
  /// From per-axis standard deviations σ_i > 0: L = diag(1/σ_i).
  static Gaussian fromSigmas(const Vector& sigmas) {
    if (!sigmas.allFinite() || !(sigmas.array() > T(0)).all())
      throw NotPositiveDefinite("furrow::solver noise model: every sigma must be finite and > 0");
    Gaussian g;
    g.L_ = sigmas.cwiseInverse().asDiagonal();
    return g;
  }
  /// Isotropic: L = I / σ, σ > 0.
  static Gaussian isotropic(T sigma) { return fromSigmas(Vector::Constant(sigma)); }
  /// Unit noise: L = I.
  static Gaussian unit() { return Gaussian(); }
  /// From a square-root information that is already known (upper triangular, positive diagonal).
  static Gaussian fromSqrtInformation(const Matrix& L) {
    if (!L.allFinite()) throw InvalidInput("furrow::solver noise model: non-finite square-root information");
    if (!(L.diagonal().array() > T(0)).all())
      throw NotPositiveDefinite("furrow::solver noise model: the square-root information needs a positive diagonal");
    if (!L.template triangularView<Eigen::StrictlyLower>().toDenseMatrix().isZero(T(0)))
      throw InvalidInput("furrow::solver noise model: the square-root information must be upper triangular");
    Gaussian g;
    g.L_ = L;
    return g;
  }

  /// The upper-triangular L with Lᵀ L = Σ⁻¹.
  const Matrix& sqrtInformation() const { return L_; }
  /// Ω = Lᵀ L.
  Matrix information() const { return L_.transpose() * L_; }
  /// Σ = L⁻¹ L⁻ᵀ.
  Matrix covariance() const {
    const Matrix Linv = L_.template triangularView<Eigen::Upper>().solve(Matrix::Identity());
    return Linv * Linv.transpose();
  }
  /// Whitened residual L r.
  Vector whiten(const Vector& r) const { return L_.template triangularView<Eigen::Upper>() * r; }
  /// rᵀ Ω r.
  T chi2(const Vector& r) const { return whiten(r).squaredNorm(); }

 private:
  Gaussian() : L_(Matrix::Identity()) {}
  static Gaussian fromInformationUnchecked(const Matrix& info, const char* what) {
    Eigen::LLT<Matrix, Eigen::Upper> llt(info);
    if (llt.info() != Eigen::Success || !(llt.matrixLLT().diagonal().array() > T(0)).all() ||
        !llt.matrixLLT().allFinite())
      throw NotPositiveDefinite(std::string("furrow::solver noise model: the ") + what +
                                " is not positive definite");
    Gaussian g;
    g.L_ = llt.matrixU();
    return g;
  }
  Matrix L_;
};

}  // namespace furrow::solver
