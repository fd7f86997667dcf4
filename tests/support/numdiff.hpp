#pragma once
// Central-difference Jacobians for the tests: every analytic Jacobian in furrow is checked
// against these, through the same ⊕ the solver uses.

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <random>

namespace furrow::test {

/// Step for central differences in scalar T: about cbrt(eps) (6e-6 double, 5e-3 float).
template <typename T>
T defaultStep() {
  return std::cbrt(std::numeric_limits<T>::epsilon());
}

/// Usage: numericJacobian<T, InDim>(g). J = d g(δ) / dδ at δ = 0 by central differences, where g already applies ⊕ to its input
/// (and ⊖ to its output if that lives on a manifold): g(δ) = f(x ⊕ δ) [⊖ f(x)].
template <typename T, int InDim, typename G>
auto numericJacobian(G&& g, T h = defaultStep<T>()) {
  using In = Eigen::Matrix<T, InDim, 1>;
  using OutVec = decltype(g(In::Zero().eval()));
  using Out = Eigen::Matrix<T, OutVec::RowsAtCompileTime, 1>;
  const Out y0 = g(In::Zero().eval());
  Eigen::Matrix<T, Out::RowsAtCompileTime, InDim> J(y0.rows(), InDim);
  for (int i = 0; i < InDim; ++i) {
    In d = In::Zero();
    d[i] = h;
    const Out yp = g(d);
    d[i] = -h;
    const Out ym = g(d);
    J.col(i) = (yp - ym) / (T(2) * h);
  }
  return J;
}

/// Relative difference |A - B| / max(1, |B|) in the max norm.
template <typename A, typename B>
double relErr(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  const double scale = std::max(1.0, double(b.template cast<double>().cwiseAbs().maxCoeff()));
  return double((a.template cast<double>() - b.template cast<double>()).cwiseAbs().maxCoeff()) / scale;
}

/// Jacobian tolerance for scalar T (central differences + rounding).
template <typename T>
double jacTol() {
  return std::is_same_v<T, float> ? 2e-2 : 1e-6;
}

/// A seeded random engine for reproducible tests.
inline std::mt19937& rng() {
  static std::mt19937 gen(12345u);
  return gen;
}
template <typename T, int N>
Eigen::Matrix<T, N, 1> randomVec(double scale = 1.0) {
  std::normal_distribution<double> nd(0.0, scale);
  Eigen::Matrix<T, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = T(nd(rng()));
  return v;
}

}  // namespace furrow::test
