#pragma once
/// @file
/// Robust losses ρ(s) on the whitened squared residual norm s = ‖√Ω r‖² (cost = ½ Σ ρ(s)),
/// and the second-order correction that folds a loss into a residual and its Jacobian so that a
/// Gauss-Newton solver sees the robustified problem (Triggs et al., "Bundle Adjustment — A
/// Modern Synthesis", 2000, sec. 4.3; the same construction as Ceres's `Corrector`).
///
/// Thresholds are in units of sigma: a whitened residual of norm a is "a sigma" away, so the
/// Huber loss with a = 1.345 switches to linear growth beyond 1.345 σ, whatever the units of
/// the measurement.

#include <cmath>
#include <cstdint>

#include "furrow/common/error.hpp"

namespace furrow::solver {

enum class LossType : std::uint8_t {
  kTrivial,  ///< ρ(s) = s (plain least squares)
  kHuber,    ///< ρ(s) = s for s ≤ a², 2a√s - a² beyond
  kCauchy,   ///< ρ(s) = a² log(1 + s/a²)
};

/// A robust loss, a small value type (no virtual call in the solver's inner loop).
template <typename T>
class Loss {
 public:
  /// Plain least squares.
  Loss() = default;
  static Loss trivial() { return Loss(); }
  /// Huber loss with threshold `a_sigma` (> 0, finite) in units of sigma.
  static Loss huber(T a_sigma) { return Loss(LossType::kHuber, a_sigma); }
  /// Cauchy loss with scale `a_sigma` (> 0, finite) in units of sigma.
  static Loss cauchy(T a_sigma) { return Loss(LossType::kCauchy, a_sigma); }

  LossType type() const { return type_; }
  T threshold() const { return a_; }

  /// rho[0] = ρ(s), rho[1] = ρ'(s), rho[2] = ρ''(s) for s ≥ 0.
  ///
  /// Huber (b = a²):  s ≤ b: (s, 1, 0);  s > b: (2a√s - b, a/√s, -a/(2 s√s)).
  /// Cauchy (b = a²): (b log(1 + s/b), 1/(1 + s/b), -1/(b (1 + s/b)²)).
  void evaluate(T s, T rho[3]) const {
    switch (type_) {
      case LossType::kTrivial:
        break;
      case LossType::kHuber:
        if (s <= b_) {
          rho[0] = s, rho[1] = T(1), rho[2] = T(0);
        } else {
          const T r = std::sqrt(s);
          rho[0] = T(2) * a_ * r - b_;
          rho[1] = a_ / r;
          rho[2] = -rho[1] / (T(2) * s);
        }
        return;
      case LossType::kCauchy: {
        const T sum = T(1) + s / b_;
        const T inv = T(1) / sum;
        rho[0] = b_ * std::log1p(s / b_);
        rho[1] = inv;
        rho[2] = -inv * inv / b_;
        return;
      }
    }
    rho[0] = s, rho[1] = T(1), rho[2] = T(0);
  }
  /// ρ(s) only.
  T value(T s) const {
    T rho[3];
    evaluate(s, rho);
    return rho[0];
  }

 private:
  Loss(LossType type, T a) : type_(type), a_(a), b_(a * a) {
    if (!(std::isfinite(double(a)) && a > T(0)))
      throw InvalidInput("furrow::solver::Loss: the threshold must be finite and > 0 (in sigma)");
  }
  LossType type_ = LossType::kTrivial;
  T a_ = T(0);
  T b_ = T(0);
};

/// Second-order correction of a whitened residual r and its Jacobian J for a loss ρ at
/// s = ‖r‖²: with α the root of ½α² - α - (ρ''/ρ') s = 0 closest to 0, i.e.
/// α = 1 - √(1 + 2 s ρ''/ρ'),
///
///     r̃ = √ρ' / (1 - α) · r,     J̃ = √ρ' (I - α r rᵀ / ‖r‖²) J,
///
/// which gives exactly J̃ᵀ r̃ = ρ' Jᵀ r (the gradient of ½ρ) and
/// J̃ᵀ J̃ = Jᵀ (ρ' I + 2 ρ'' r rᵀ) J (its Gauss-Newton Hessian). When ρ'' ≤ 0 (Huber and
/// Cauchy, where that Hessian can be indefinite) or s = 0, the correction falls back to
/// α = 0: r̃ = √ρ' r, J̃ = √ρ' J, which keeps the gradient exact and the model convex.
template <typename T>
class Corrector {
 public:
  /// From s = ‖r‖² and rho = (ρ, ρ', ρ'') at s. Requires ρ' > 0.
  Corrector(T sq_norm, const T rho[3]) {
    sqrt_rho1_ = std::sqrt(rho[1]);
    if (sq_norm == T(0) || rho[2] <= T(0)) {
      residual_scaling_ = sqrt_rho1_;
      alpha_sq_norm_ = T(0);
      return;
    }
    const T alpha = T(1) - std::sqrt(T(1) + T(2) * sq_norm * rho[2] / rho[1]);
    residual_scaling_ = sqrt_rho1_ / (T(1) - alpha);
    alpha_sq_norm_ = alpha / sq_norm;
  }
  /// True when the correction is a plain scaling by √ρ' of r and J.
  bool isPlainScaling() const { return alpha_sq_norm_ == T(0); }
  T residualScaling() const { return residual_scaling_; }
  T jacobianScaling() const { return sqrt_rho1_; }

  /// r ← r̃. Call after correctJacobian (which needs the uncorrected r).
  template <typename R>
  void correctResidual(R& r) const {
    r *= residual_scaling_;
  }
  /// J ← J̃ = √ρ' (J - (α/‖r‖²) r (rᵀ J)), r the uncorrected whitened residual.
  template <typename R, typename J>
  void correctJacobian(const R& r, J& jac) const {
    if (alpha_sq_norm_ == T(0)) {
      jac *= sqrt_rho1_;
      return;
    }
    jac = sqrt_rho1_ * (jac - alpha_sq_norm_ * r * (r.transpose() * jac));
  }

 private:
  T sqrt_rho1_;
  T residual_scaling_;
  T alpha_sq_norm_;
};

}  // namespace furrow::solver
