#pragma once
/// @file
/// The 6-D bias random-walk residual between consecutive keyframes i and j
/// (Forster et al., T-RO 2017, the bias-evolution residual; ORB-SLAM3's EdgeGyroRW / EdgeAccRW in one):
///
///   r = [ b_g,j - b_g,i ;  b_a,j - b_a,i ],   Cov(r) = diag(σ_bg² Δt I₃, σ_ba² Δt I₃)
///
/// with σ_bg [rad/s²/√Hz], σ_ba [m/s³/√Hz] the random-walk densities and Δt [s] the time between
/// the keyframes (a Wiener process accumulates σ² Δt; see imu/imu_sample.hpp).
/// Blocks: (b_g,i, b_a,i, b_g,j, b_a,j), all kEuclidean3; Jacobians -I, -I, I, I.

#include <array>
#include <string>

#include "furrow/imu/preintegration.hpp"
#include "furrow/solver/cost.hpp"

namespace furrow::residuals {

template <typename T>
class BiasRandomWalkResidual {
 public:
  using Scalar = T;
  using Manifold = solver::Manifold;
  static constexpr int kResidualDim = 6;
  static constexpr std::array<Manifold, 4> kBlocks{Manifold::kEuclidean3, Manifold::kEuclidean3,
                                                   Manifold::kEuclidean3, Manifold::kEuclidean3};
  enum Block : int { kBgI = 0, kBaI = 1, kBgJ = 2, kBaJ = 3 };
  using Mat63 = Mat<T, 6, 3>;

  /// From the noise densities and Δt [s]. Throws InvalidInput for a non-finite or non-positive
  /// Δt, NotPositiveDefinite when a random-walk density is zero.
  BiasRandomWalkResidual(const imu::ImuNoise<T>& noise, T dt_s) {
    noise.validate();
    if (!std::isfinite(double(dt_s)) || !(dt_s > T(0))) {
      throw InvalidInput("BiasRandomWalkResidual: dt must be finite and > 0, got " +
                         std::to_string(double(dt_s)) + " s");
    }
    if (!(noise.gyro_random_walk > T(0)) || !(noise.accel_random_walk > T(0))) {
      throw NotPositiveDefinite("BiasRandomWalkResidual: random-walk densities must be > 0");
    }
    cov_diag_ = covariance(noise, dt_s).diagonal();
    for (int k = 0; k < 6; ++k) {
      if (!(cov_diag_[k] > T(0)) || !std::isfinite(double(T(1) / cov_diag_[k]))) {
        throw NotPositiveDefinite("BiasRandomWalkResidual: covariance not representable");
      }
    }
  }
  /// Over the window of a preintegration (its noise and Δt).
  explicit BiasRandomWalkResidual(const imu::ImuPreintegration<T>& pre)
      : BiasRandomWalkResidual(pre.noise(), pre.dtSeconds()) {}

  /// diag(σ_bg² Δt I₃, σ_ba² Δt I₃) [(rad/s)², (m/s²)²].
  static Mat6<T> covariance(const imu::ImuNoise<T>& noise, T dt_s) {
    return imu::ImuPreintegration<T>::biasWalkCovariance(noise, dt_s);
  }

  /// Typed evaluation; Jacobians are -I (i) and I (j) in the matching rows.
  bool evaluate(const Vec3<T>& bg_i, const Vec3<T>& ba_i, const Vec3<T>& bg_j, const Vec3<T>& ba_j,
                Vec6<T>* residual, Mat63* d_r_d_bg_i = nullptr, Mat63* d_r_d_ba_i = nullptr,
                Mat63* d_r_d_bg_j = nullptr, Mat63* d_r_d_ba_j = nullptr) const {
    Vec6<T> r;
    r.template head<3>() = bg_j - bg_i;
    r.template tail<3>() = ba_j - ba_i;
    if (residual) *residual = r;
    if (!r.allFinite()) return false;
    auto fill = [](Mat63* J, int row, T sign) {
      if (!J) return;
      J->setZero();
      J->template block<3, 3>(row, 0).diagonal().setConstant(sign);
    };
    fill(d_r_d_bg_i, 0, T(-1));
    fill(d_r_d_ba_i, 3, T(-1));
    fill(d_r_d_bg_j, 0, T(1));
    fill(d_r_d_ba_j, 3, T(1));
    return true;
  }

  /// Cost-functor evaluation (solver/cost.hpp): params = {bg_i, ba_i, bg_j, ba_j}.
  bool evaluate(const Scalar* const* params, Scalar* residual, Scalar** jacobians) const {
    using CV3 = Eigen::Map<const Vec3<T>>;
    Eigen::Map<Vec6<T>> r(residual);
    r.template head<3>() = CV3(params[kBgJ]) - CV3(params[kBgI]);
    r.template tail<3>() = CV3(params[kBaJ]) - CV3(params[kBaI]);
    if (!r.allFinite()) return false;
    if (jacobians) {
      static constexpr int kRow[4] = {0, 3, 0, 3};
      static constexpr int kSign[4] = {-1, -1, 1, 1};
      for (int b = 0; b < 4; ++b) {
        if (!jacobians[b]) continue;
        Eigen::Map<Mat63> J(jacobians[b]);
        J.setZero();
        J.template block<3, 3>(kRow[b], 0).diagonal().setConstant(T(kSign[b]));
      }
    }
    return true;
  }

  Mat6<T> covariance() const { return cov_diag_.asDiagonal(); }
  /// Λ = Cov⁻¹ (diagonal).
  Mat6<T> information() const { return cov_diag_.cwiseInverse().asDiagonal(); }
  /// S with SᵀS = Λ (diagonal 1/σ).
  Mat6<T> sqrtInformation() const { return cov_diag_.cwiseSqrt().cwiseInverse().asDiagonal(); }

 private:
  Vec6<T> cov_diag_;
};

static_assert(solver::CostFunctor<BiasRandomWalkResidual<double>>);
static_assert(solver::CostFunctor<BiasRandomWalkResidual<float>>);

}  // namespace furrow::residuals
