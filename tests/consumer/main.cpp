// Uses the installed furrow::core: an SE(3) exp/log round trip in float and double, the
// estimation ⊕/⊖ pair, and GeographicLib (which furrow::core brings in) for an ENU offset.
// Prints one line per check and "furrow-consumer: OK" when all hold; exits 1 otherwise.
#include <GeographicLib/LocalCartesian.hpp>
#include <cmath>
#include <cstdio>

#include "furrow/lie/se3.hpp"

namespace {

template <typename T>
bool roundTrip(const char* name, T tol) {
  furrow::Vec6<T> xi;
  xi << T(0.3), T(-0.2), T(0.1), T(1.0), T(2.0), T(-0.5);
  const furrow::SE3<T> pose = furrow::SE3<T>::exp(xi);
  const T log_err = (pose.log() - xi).norm();
  furrow::Vec6<T> delta;
  delta << T(0.01), T(0.02), T(-0.03), T(0.1), T(-0.1), T(0.05);
  const T plus_err = (pose.plus(delta).minus(pose) - delta).norm();
  const bool ok = std::isfinite(log_err) && std::isfinite(plus_err) && log_err < tol && plus_err < tol;
  std::printf("se3<%s>: |log(exp(xi)) - xi| = %.3g, |(T + d) - T - d| = %.3g  %s\n", name,
              static_cast<double>(log_err), static_cast<double>(plus_err), ok ? "ok" : "FAILED");
  return ok;
}

bool enuOffset() {
  // 100 m north of an origin near Rosario, Argentina: ENU ≈ (0, 100, 0) m.
  const double lat0_deg = -33.0, lon0_deg = -60.0, h0_m = 25.0;
  const GeographicLib::LocalCartesian enu(lat0_deg, lon0_deg, h0_m);
  const double north_deg = 100.0 / 110900.0;  // ≈ metres per degree of latitude there
  double e_m = 0, n_m = 0, u_m = 0;
  enu.Forward(lat0_deg + north_deg, lon0_deg, h0_m, e_m, n_m, u_m);
  const bool ok = std::abs(e_m) < 1e-6 && std::abs(n_m - 100.0) < 0.5 && std::abs(u_m) < 0.01;
  std::printf("geographiclib: ENU of +%.6f deg latitude = (%.4f, %.3f, %.4f) m  %s\n", north_deg, e_m,
              n_m, u_m, ok ? "ok" : "FAILED");
  return ok;
}

}  // namespace

int main() {
  std::printf("furrow-consumer: furrow %s\n", FURROW_FOUND_VERSION);
  bool ok = roundTrip<double>("double", 1e-12);
  ok = roundTrip<float>("float", 1e-5f) && ok;
  ok = enuOffset() && ok;
  std::printf("furrow-consumer: %s\n", ok ? "OK" : "FAILED");
  return ok ? 0 : 1;
}
