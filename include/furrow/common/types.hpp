#pragma once
/// @file
/// Short Eigen aliases used across the core, templated on the scalar (float or double).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

namespace furrow {

template <typename T, int R, int C = 1>
using Mat = Eigen::Matrix<T, R, C>;
template <typename T>
using Vec2 = Eigen::Matrix<T, 2, 1>;
template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Vec6 = Eigen::Matrix<T, 6, 1>;
template <typename T>
using Vec9 = Eigen::Matrix<T, 9, 1>;
template <typename T>
using Vec15 = Eigen::Matrix<T, 15, 1>;
template <typename T>
using Mat3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Mat6 = Eigen::Matrix<T, 6, 6>;
template <typename T>
using Mat9 = Eigen::Matrix<T, 9, 9>;
template <typename T>
using Mat15 = Eigen::Matrix<T, 15, 15>;

/// Time stamps are signed 64-bit nanoseconds everywhere (`t_ns`).
using TimeNs = std::int64_t;

/// Seconds from a nanosecond difference.
template <typename T = double>
constexpr T nsToSeconds(TimeNs dt_ns) {
  return static_cast<T>(dt_ns) * static_cast<T>(1e-9);
}

/// True when every coefficient is finite (no NaN, no Inf).
template <typename Derived>
bool allFinite(const Eigen::MatrixBase<Derived>& m) {
  return m.allFinite();
}

}  // namespace furrow
