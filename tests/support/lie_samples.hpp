#pragma once
// Test points on SO(3) and SE(3) shared by the Jacobian tests: the edge cases the standards name
// (identity, tiny and small angles, near π, at π) and random draws from the seeded engine of
// numdiff.hpp. Every draw goes through randomVec, in a fixed order (rotation vector first, then
// translation), so a test sees the same points wherever the helper lives.

#include <cmath>
#include <type_traits>
#include <vector>

#include "furrow/common/types.hpp"
#include "furrow/lie/se3.hpp"
#include "furrow/lie/so3.hpp"
#include "numdiff.hpp"

namespace furrow::test {

/// Random rotation vector φ ~ N(0, scale_rad² I₃) from rng(), scaled back to |φ| = max_rad (rad)
/// when longer, which keeps it inside the chart of Log.
template <typename T>
Vec3<T> randomRotationVector(double scale_rad, double max_rad) {
  Vec3<T> phi = randomVec<T, 3>(scale_rad);
  if (phi.norm() > T(max_rad)) phi *= T(max_rad) / phi.norm();
  return phi;
}

/// Random pose (Exp(φ), t): φ = randomRotationVector(rot_scale_rad, max_rad), then
/// t ~ N(0, t_scale_m² I₃) (m).
template <typename T>
SE3<T> randomPose(double rot_scale_rad, double t_scale_m, double max_rad = 3.0) {
  const Vec3<T> phi = randomRotationVector<T>(rot_scale_rad, max_rad);
  return SE3<T>(SO3<T>::exp(phi), randomVec<T, 3>(t_scale_m));
}

/// The non-identity edge rotations as rotation vectors (rad): tiny (|φ| ≈ 2e-9), small
/// (|φ| ≈ 4e-4), near π (π − 1e-3 in float, π − 1e-6 in double, about (0.6, 0, 0.8)) and at π
/// about z.
template <typename T>
std::vector<Vec3<T>> edgeRotationVectors() {
  const T near_pi = T(M_PI) - T(std::is_same_v<T, float> ? 1e-3 : 1e-6);
  return {Vec3<T>(T(1e-9), T(-2e-9), T(5e-10)), Vec3<T>(T(1e-4), T(2e-4), T(-3e-4)),
          Vec3<T>(T(0.6), T(0), T(0.8)) * near_pi, Vec3<T>(T(0), T(0), T(1)) * T(M_PI)};
}

/// Rotations: the identity, the edgeRotationVectors, then n_random random ones
/// (randomRotationVector(1.5, 3.1)).
template <typename T>
std::vector<SO3<T>> testRotations(int n_random) {
  std::vector<SO3<T>> out{SO3<T>::identity()};
  for (const Vec3<T>& phi : edgeRotationVectors<T>()) out.push_back(SO3<T>::exp(phi));
  for (int i = 0; i < n_random; ++i) out.push_back(SO3<T>::exp(randomRotationVector<T>(1.5, 3.1)));
  return out;
}

/// Poses: the identity, the edgeRotationVectors with translations of 0.1 m to 36 m, then n_random
/// random ones (randomPose(1.5, t_scale_m, 3.1)).
template <typename T>
std::vector<SE3<T>> testPoses(int n_random, double t_scale_m) {
  const std::vector<Vec3<T>> t{Vec3<T>(T(0.1), T(0), T(0)), Vec3<T>(T(3), T(-2), T(0.5)),
                               Vec3<T>(T(-10), T(4), T(1)), Vec3<T>(T(20), T(30), T(0.5))};
  const std::vector<Vec3<T>> phi = edgeRotationVectors<T>();
  std::vector<SE3<T>> out{SE3<T>::identity()};
  for (std::size_t k = 0; k < phi.size(); ++k) out.push_back(SE3<T>(SO3<T>::exp(phi[k]), t[k]));
  for (int i = 0; i < n_random; ++i) out.push_back(randomPose<T>(1.5, t_scale_m, 3.1));
  return out;
}

}  // namespace furrow::test
