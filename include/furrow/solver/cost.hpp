#pragma once
/// @file
/// The contract between residuals and the solver (furrow's "cost functor" concept).
///
/// A parameter block lives on one of three manifolds, each with the right perturbation:
///
///   | Manifold     | ambient storage                 | tangent | ⊕                                  |
///   |--------------|---------------------------------|---------|------------------------------------|
///   | kEuclidean3  | x y z                           | 3       | x + δ                              |
///   | kPose        | qx qy qz qw tx ty tz (SE3 data) | 6       | (R Exp(δφ), t + R δt), δ = [δφ;δt] |
///   | kRotation    | qx qy qz qw (SO3 data)          | 3       | R Exp(δ)                           |
///
/// A cost functor `C` (templated on or fixed to a scalar) provides:
///
/// ```
///   using Scalar = double;                                   // or float
///   static constexpr int kResidualDim = 3;
///   static constexpr std::array<Manifold, 2> kBlocks{Manifold::kPose, Manifold::kEuclidean3};
///   bool evaluate(const Scalar* const* params, Scalar* residual, Scalar** jacobians) const;
/// ```
///
/// - `params[i]` points at the ambient storage of block i (layout above);
/// - `residual` receives the **unwhitened** residual (the solver applies the square-root
///   information and the robust loss: noise models are separate from factors);
/// - `jacobians` is nullptr when only the residual is wanted; otherwise `jacobians[i]` is
///   nullptr or a **column-major** `kResidualDim x tangentDim(kBlocks[i])` array receiving
///   d residual / d δ_i for the block's ⊕ above;
/// - returns false when the residual cannot be evaluated at these values (e.g. a point behind
///   the camera). The solver then rejects a trial step that produced it, and leaves a residual
///   that fails at the starting point out of that solve (counted in the summary).

#include <array>
#include <cstdint>
#include <type_traits>

namespace furrow::solver {

enum class Manifold : std::uint8_t { kEuclidean3, kPose, kRotation };

constexpr int tangentDim(Manifold m) { return m == Manifold::kPose ? 6 : 3; }
constexpr int ambientDim(Manifold m) {
  return m == Manifold::kPose ? 7 : (m == Manifold::kRotation ? 4 : 3);
}

/// Compile-time check that C satisfies the cost functor contract.
template <typename C>
concept CostFunctor = requires(const C& c, const typename C::Scalar* const* p, typename C::Scalar* r,
                               typename C::Scalar** J) {
  { C::kResidualDim } -> std::convertible_to<int>;
  C::kBlocks.size();
  { c.evaluate(p, r, J) } -> std::same_as<bool>;
};

}  // namespace furrow::solver
