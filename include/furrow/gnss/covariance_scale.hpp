#pragma once
/// @file
/// How much a receiver understates its covariance, estimated online from the innovations of its
/// fixes against a prediction that has not used them (the fault "understated covariance" of
/// issue 7, e.g. σ 0.3 m reported for an error of 0.5 m). An innovation against an estimate
/// already fitted to the fix is too small: it must be scored before the fit.
///
/// A fix of dimension m with innovation ν and innovation covariance S = H P Hᵀ + k Σ_z (Σ_z the
/// reported covariance, k the scale in use) has the normalised innovation squared
/// NIS = νᵀ S⁻¹ ν, E[NIS] = m when the model is right. When the receiver's true covariance is
/// k* Σ_z and H P Hᵀ is small against it, E[NIS] ≈ m k*/k, so k · NIS/m is an unbiased sample
/// of k*. The estimate is their exponentially weighted mean over about `time_constant` fixes,
/// a plain mean over the first ones (n: samples so far, this one included),
///   k ← k + α (k · NIS/m - k),  α = max(1/time_constant, 1/n),
/// clamped to [min_scale, max_scale]: with min_scale 1 the reported covariance is a floor (a
/// receiver that overstates its error is left as it is; that costs information, not
/// consistency). With H P Hᵀ not small against k* Σ_z the sample is biased low; an S that
/// leaves out some of the state's uncertainty biases it high. Outliers must not be given to it
/// (the caller gates them, e.g. on this NIS).
/// This is the variance-scale part of an adaptive Kalman filter (Mehra 1972; a Sage-Husa
/// estimator restricted to one scale of R).

#include <algorithm>
#include <cmath>

namespace furrow::gnss {

template <typename T>
class CovarianceScale {
 public:
  struct Options {
    T time_constant = T(200);  ///< fixes in the weighted mean (α = 1/time_constant) [-]
    T min_scale = T(1);        ///< lower clamp of k [-] (1: the reported covariance is a floor)
    T max_scale = T(100);      ///< upper clamp of k [-] (σ at most 10 × the reported)
  };

  CovarianceScale() : CovarianceScale(Options{}) {}
  /// Options with max_scale below min_scale take max_scale = min_scale; a time_constant below
  /// 1 (or NaN) is 1.
  explicit CovarianceScale(const Options& o) : opt_(checked(o)), k_(std::clamp(T(1), opt_.min_scale, opt_.max_scale)) {}

  /// The scale k to multiply the reported covariance by [-].
  T scale() const { return k_; }
  /// Fixes taken into the estimate.
  long samples() const { return n_; }

  /// One fix's NIS [-] computed with the current scale, of dimension `dof`. Ignored (returns
  /// false) when not finite, negative or dof < 1.
  bool add(T nis, int dof) {
    if (!std::isfinite(double(nis)) || nis < T(0) || dof < 1) return false;
    const T sample = k_ * nis / T(dof);
    // The first fixes weigh 1/n (a plain mean) until n reaches the time constant.
    ++n_;
    const T alpha = std::max(T(1) / opt_.time_constant, T(1) / T(n_));
    k_ = std::clamp(k_ + alpha * (sample - k_), opt_.min_scale, opt_.max_scale);
    return true;
  }

 private:
  static Options checked(Options o) {
    if (!(o.max_scale >= o.min_scale)) o.max_scale = o.min_scale;
    if (!(o.time_constant >= T(1))) o.time_constant = T(1);
    return o;
  }
  Options opt_;
  T k_;
  long n_ = 0;
};

}  // namespace furrow::gnss
