// IMU preintegration: deltas against an analytic C² trajectory (and their O(δt²) convergence),
// covariance against a Monte Carlo of noisy runs, the first-order bias update against
// re-integration, bias Jacobians against central differences, merging, prediction, bad input.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include <Eigen/Eigenvalues>

#include "furrow/imu/preintegration.hpp"
#include "furrow/residuals/inertial.hpp"
#include "numdiff.hpp"

using namespace furrow;
using furrow::imu::ImuNoise;
using furrow::imu::ImuPreintegration;
using furrow::imu::ImuSample;
using namespace furrow::test;

namespace {

constexpr TimeNs kSecond = 1'000'000'000;

// A C∞ test trajectory: position and rotation vector are sums of sinusoids and a linear term, so
// body rates ω_B = J_r(φ) φ̇ and specific force f_B = Rᵀ(p̈ - g) are exact in closed form.
struct Trajectory {
  struct Axis {
    double amp, freq, phase, slope;  // amp·sin(freq·t + phase) + slope·t
    double f(double t) const { return amp * std::sin(freq * t + phase) + slope * t; }
    double d1(double t) const { return amp * freq * std::cos(freq * t + phase) + slope; }
    double d2(double t) const { return -amp * freq * freq * std::sin(freq * t + phase); }
  };
  Axis p[3] = {{2.0, 0.7, 0.0, 0.5}, {1.5, 0.9, 0.4, -0.2}, {0.4, 1.3, 1.0, 0.05}};
  Axis phi[3] = {{0.5, 1.1, 0.2, 0.0}, {0.4, 0.8, 0.7, 0.0}, {0.6, 0.5, 0.0, 0.3}};
  Vec3<double> gravity = imu::defaultGravity<double>();

  Vec3<double> rotvec(double t) const { return {phi[0].f(t), phi[1].f(t), phi[2].f(t)}; }
  NavStated state(double t) const {
    NavStated s;
    s.T_W_B = SE3d(SO3d::exp(rotvec(t)), Vec3<double>(p[0].f(t), p[1].f(t), p[2].f(t)));
    s.v_W = Vec3<double>(p[0].d1(t), p[1].d1(t), p[2].d1(t));
    return s;
  }
  // Error-free IMU reading at t (plus the given biases).
  ImuSample<double> sample(TimeNs t_ns, const Vec3<double>& bg, const Vec3<double>& ba) const {
    const double t = double(t_ns) * 1e-9;
    const Vec3<double> ph = rotvec(t);
    const Vec3<double> ph_dot(phi[0].d1(t), phi[1].d1(t), phi[2].d1(t));
    const Vec3<double> acc_W(p[0].d2(t), p[1].d2(t), p[2].d2(t));
    ImuSample<double> s;
    s.t_ns = t_ns;
    s.gyro = SO3d::rightJacobian(ph) * ph_dot + bg;
    s.accel = SO3d::exp(ph).inverse() * (acc_W - gravity) + ba;
    return s;
  }
  // Samples every `period_ns` covering [t0_ns, t1_ns] (grid starting at 0).
  template <typename T>
  std::vector<ImuSample<T>> samples(TimeNs t0_ns, TimeNs t1_ns, TimeNs period_ns, const Vec3<double>& bg,
                                    const Vec3<double>& ba) const {
    std::vector<ImuSample<T>> out;
    TimeNs t = (t0_ns / period_ns) * period_ns;
    for (; t < t1_ns + period_ns; t += period_ns) out.push_back(sample(t, bg, ba).cast<T>());
    return out;
  }
  // Truth deltas (eq. 33) between t_i and t_j.
  imu::PreintegratedDeltas<double> deltas(double ti, double tj) const {
    const NavStated a = state(ti), b = state(tj);
    const double dt = tj - ti;
    const Mat3<double> RiT = a.T_W_B.rotationMatrix().transpose();
    imu::PreintegratedDeltas<double> d;
    d.dR = a.T_W_B.so3().inverse() * b.T_W_B.so3();
    d.dv = RiT * (b.v_W - a.v_W - gravity * dt);
    d.dp = RiT * (b.T_W_B.translation() - a.T_W_B.translation() - a.v_W * dt - 0.5 * dt * dt * gravity);
    return d;
  }
};

struct DeltaErr {
  double rot, vel, pos;
};
template <typename T>
DeltaErr deltaError(const ImuPreintegration<T>& pre, const imu::PreintegratedDeltas<double>& truth) {
  return DeltaErr{pre.deltaR().template cast<double>().minus(truth.dR).norm(),
                  (pre.deltaV().template cast<double>() - truth.dv).norm(),
                  (pre.deltaP().template cast<double>() - truth.dp).norm()};
}

// The 9x6 matrix ∂[δφ, δv, δp]/∂[b_g, b_a] assembled from the five bias Jacobians.
template <typename T>
Mat<T, 9, 6> biasJacobian(const ImuPreintegration<T>& pre) {
  Mat<T, 9, 6> J = Mat<T, 9, 6>::Zero();
  J.template block<3, 3>(0, 0) = pre.d_R_d_bg();
  J.template block<3, 3>(3, 0) = pre.d_v_d_bg();
  J.template block<3, 3>(3, 3) = pre.d_v_d_ba();
  J.template block<3, 3>(6, 0) = pre.d_p_d_bg();
  J.template block<3, 3>(6, 3) = pre.d_p_d_ba();
  return J;
}

// Delta difference b ⊖ a in the order [δφ, δv, δp].
template <typename T>
Vec9<T> deltaMinus(const imu::PreintegratedDeltas<T>& b, const imu::PreintegratedDeltas<T>& a) {
  Vec9<T> d;
  d.template segment<3>(0) = b.dR.minus(a.dR);
  d.template segment<3>(3) = b.dv - a.dv;
  d.template segment<3>(6) = b.dp - a.dp;
  return d;
}
template <typename T>
imu::PreintegratedDeltas<T> deltasOf(const ImuPreintegration<T>& p) {
  return imu::PreintegratedDeltas<T>{p.deltaR(), p.deltaV(), p.deltaP()};
}

const Vec3<double> kBg(0.01, -0.02, 0.015);
const Vec3<double> kBa(0.1, -0.05, 0.2);

}  // namespace

TEMPLATE_TEST_CASE("Preintegrated deltas match an analytic trajectory", "[imu]", float, double) {
  using T = TestType;
  const Trajectory traj;
  // A window that starts and ends between samples (interpolation at both ends), 200 Hz.
  const TimeNs ti = 301'300'000, tj = ti + kSecond;
  const auto samples = traj.samples<T>(ti, tj, 5'000'000, kBg, kBa);
  const auto pre = ImuPreintegration<T>::fromSamples(samples, ti, tj, ImuNoise<T>::euroc(),
                                                     kBg.cast<T>(), kBa.cast<T>());
  CHECK(pre.tStartNs() == ti);
  CHECK(pre.tEndNs() == tj);
  CHECK(pre.intervals().size() == 201);  // 199 whole intervals + two partial ones
  const DeltaErr e = deltaError(pre, traj.deltas(ti * 1e-9, tj * 1e-9));
  // Mid-point error over T = 1 s at δt = 5 ms is ~T δt² max|f''|/24 with |f''| (the second
  // derivative of the integrands, angular acceleration·force and jerk terms) ≲ 20 here: ≲ 2e-5.
  // Float adds ~200 steps of 6e-8 relative rounding on |Δv| ≈ 10, |Δp| ≈ 5, i.e. ≲ 1e-4.
  const double tol = std::is_same_v<T, float> ? 3e-4 : 3e-5;
  INFO("rotation " << e.rot << " rad, velocity " << e.vel << " m/s, position " << e.pos << " m");
  CHECK(e.rot < tol);
  CHECK(e.vel < tol);
  CHECK(e.pos < tol);

  // predict() carries the true state i to the true state j.
  NavState<T> si = traj.state(ti * 1e-9).cast<T>();
  si.t_ns = ti;
  si.b_g = kBg.cast<T>();
  si.b_a = kBa.cast<T>();
  const NavState<T> sj = pre.predict(si, traj.gravity.cast<T>());
  const NavStated truth_j = traj.state(tj * 1e-9);
  CHECK(sj.t_ns == tj);
  CHECK(sj.T_W_B.so3().template cast<double>().minus(truth_j.T_W_B.so3()).norm() < tol);
  CHECK((sj.v_W.template cast<double>() - truth_j.v_W).norm() < 2 * tol);
  CHECK((sj.T_W_B.translation().template cast<double>() - truth_j.T_W_B.translation()).norm() < 2 * tol);
  CHECK(sj.b_g == si.b_g);
  CHECK(sj.b_a == si.b_a);

  // The inertial residual at the true states is zero to the same tolerance.
  NavState<T> sj_true = truth_j.cast<T>();
  sj_true.b_g = si.b_g;
  sj_true.b_a = si.b_a;
  const residuals::InertialResidual<T> res(pre, traj.gravity.cast<T>());
  Vec9<T> r;
  REQUIRE(res.evaluate(si, sj_true, &r));
  CHECK(double(r.cwiseAbs().maxCoeff()) < 2 * tol);
}

TEST_CASE("Mid-point integration error shrinks with dt squared", "[imu]") {
  const Trajectory traj;
  const TimeNs ti = 200'000'000, tj = ti + kSecond;  // on every grid below
  std::vector<DeltaErr> errs;
  for (TimeNs period : {TimeNs(10'000'000), TimeNs(5'000'000), TimeNs(2'500'000), TimeNs(1'250'000)}) {
    const auto samples = traj.samples<double>(ti, tj, period, kBg, kBa);
    const auto pre = ImuPreintegration<double>::fromSamples(samples, ti, tj, ImuNoise<double>::euroc(), kBg, kBa);
    errs.push_back(deltaError(pre, traj.deltas(ti * 1e-9, tj * 1e-9)));
  }
  for (std::size_t k = 1; k < errs.size(); ++k) {
    INFO("halving " << k << ": rotation " << errs[k - 1].rot << " -> " << errs[k].rot << ", velocity "
                    << errs[k - 1].vel << " -> " << errs[k].vel << ", position " << errs[k - 1].pos
                    << " -> " << errs[k].pos);
    // Second order: each halving of δt divides the error by 4 (3.5..4.5 allows for the
    // O(δt³) remainder).
    CHECK(errs[k - 1].rot / errs[k].rot == Approx(4.0).margin(0.5));
    CHECK(errs[k - 1].vel / errs[k].vel == Approx(4.0).margin(0.5));
    CHECK(errs[k - 1].pos / errs[k].pos == Approx(4.0).margin(0.5));
  }
}

TEST_CASE("Propagated covariance matches a Monte Carlo of noisy runs", "[imu][covariance]") {
  const Trajectory traj;
  // EuRoC's ADIS16448 densities x10, still deep in the linear regime (|δφ| ~ 1e-3 rad).
  ImuNoise<double> noise = ImuNoise<double>::euroc();
  noise.gyro_noise_density *= 10;
  noise.accel_noise_density *= 10;
  const TimeNs period = 5'000'000;
  const double dt_s = period * 1e-9;
  const TimeNs ti = 400'000'000, tj = ti + kSecond / 2;
  const auto clean = traj.samples<double>(ti, tj, period, kBg, kBa);
  const auto ref = ImuPreintegration<double>::fromSamples(clean, ti, tj, noise, kBg, kBa);
  const Mat9<double> P = ref.covariance();

  NavStated si = traj.state(ti * 1e-9), sj = traj.state(tj * 1e-9);
  si.b_g = sj.b_g = kBg;
  si.b_a = sj.b_a = kBa;

  std::mt19937 gen(2024u);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double sg = noise.gyroStd(dt_s), sa = noise.accelStd(dt_s);  // per-sample σ_c/√Δt
  const int runs = 4000;
  Mat9<double> S = Mat9<double>::Zero();
  double chi2_sum = 0;
  for (int run = 0; run < runs; ++run) {
    auto noisy = clean;
    for (auto& s : noisy) {
      for (int a = 0; a < 3; ++a) {
        s.gyro[a] += sg * nd(gen);
        s.accel[a] += sa * nd(gen);
      }
    }
    const auto pre = ImuPreintegration<double>::fromSamples(noisy, ti, tj, noise, kBg, kBa);
    const Vec9<double> e = deltaMinus(deltasOf(pre), deltasOf(ref));
    S += e * e.transpose();
    // The inertial residual at the true states, whitened with its own information: χ²(9).
    const residuals::InertialResidual<double> res(pre, traj.gravity);
    Vec9<double> r;
    REQUIRE(res.evaluate(si, sj, &r));
    chi2_sum += r.dot(res.information() * r);
  }
  S /= runs;
  INFO("propagated diag " << P.diagonal().transpose());
  INFO("Monte Carlo diag " << S.diagonal().transpose());
  for (int k = 0; k < 9; ++k) CHECK(S(k, k) / P(k, k) == Approx(1.0).margin(0.15));
  for (int b = 0; b < 3; ++b) {
    const double np = P.block<3, 3>(3 * b, 3 * b).norm(), ns = S.block<3, 3>(3 * b, 3 * b).norm();
    CHECK(ns / np == Approx(1.0).margin(0.15));
  }
  // Cross-covariance rotation-velocity and velocity-position blocks (Frobenius norms).
  CHECK(S.block<3, 3>(3, 0).norm() / P.block<3, 3>(3, 0).norm() == Approx(1.0).margin(0.15));
  CHECK(S.block<3, 3>(6, 3).norm() / P.block<3, 3>(6, 3).norm() == Approx(1.0).margin(0.15));
  // Whole matrix: eigenvalues of P^-1/2 S P^-1/2 (1 for a perfect match; the sampling spread
  // for 4000 runs in 9-D is about ±2·sqrt(9/4000) = ±0.09).
  const Eigen::LLT<Mat9<double>> llt(P);
  REQUIRE(llt.info() == Eigen::Success);
  const Mat9<double> Li = llt.matrixL().solve(Mat9<double>::Identity());
  const Eigen::SelfAdjointEigenSolver<Mat9<double>> es(Li * S * Li.transpose());
  INFO("whitened eigenvalues " << es.eigenvalues().transpose());
  CHECK(es.eigenvalues().minCoeff() > 0.85);
  CHECK(es.eigenvalues().maxCoeff() < 1.15);
  // Mean χ² is 9 (standard error sqrt(18/4000) = 0.07).
  CHECK(chi2_sum / runs == Approx(9.0).margin(0.5));

  // The bias random walk over the window.
  const Mat6<double> W = ref.biasWalkCovariance();
  CHECK(W(0, 0) == Approx(noise.gyro_random_walk * noise.gyro_random_walk * 0.5));
  CHECK(W(5, 5) == Approx(noise.accel_random_walk * noise.accel_random_walk * 0.5));
  CHECK(W(0, 3) == 0.0);
}

TEST_CASE("First-order bias update matches re-integration to second order", "[imu]") {
  const Trajectory traj;
  const TimeNs ti = 100'000'000, tj = ti + kSecond;
  const auto samples = traj.samples<double>(ti, tj, 5'000'000, kBg, kBa);
  const auto pre = ImuPreintegration<double>::fromSamples(samples, ti, tj, ImuNoise<double>::euroc(), kBg, kBa);
  const Vec3<double> dir_g(0.6, -0.3, 0.74), dir_a(-0.2, 0.5, 0.84);
  std::vector<double> err;
  double first_change = 0;
  for (double scale : {0.04, 0.02, 0.01, 0.005}) {
    const Vec3<double> bg = kBg + scale * dir_g, ba = kBa + 5 * scale * dir_a;
    auto re = pre;
    re.reintegrate(bg, ba);
    const imu::PreintegratedDeltas<double> lin = pre.corrected(bg, ba);
    const Vec9<double> e = deltaMinus(lin, deltasOf(re));
    err.push_back(e.norm());
    if (first_change == 0) first_change = deltaMinus(deltasOf(re), deltasOf(pre)).norm();
  }
  INFO("errors " << err[0] << " " << err[1] << " " << err[2] << " " << err[3] << ", change " << first_change);
  CHECK(err[0] < 0.02 * first_change);  // the update captures the change to first order
  for (std::size_t k = 1; k < err.size(); ++k) CHECK(err[k - 1] / err[k] == Approx(4.0).margin(0.4));
  // At the linearisation point the correction is exact.
  CHECK(deltaMinus(pre.corrected(kBg, kBa), deltasOf(pre)).norm() == 0.0);
}

namespace {
// IMU readings of the kinds the standards name: stationary (identity), tiny rates, generic,
// and a relative rotation close to π over the window.
enum class Motion { kStationary, kSmall, kGeneric, kNearPi };
template <typename T>
std::vector<ImuSample<T>> motionSamples(Motion m, TimeNs t0, TimeNs t1, TimeNs period) {
  std::vector<ImuSample<T>> out;
  const double T_s = (t1 - t0) * 1e-9;
  for (TimeNs t = t0; t <= t1; t += period) {
    const double s = (t - t0) * 1e-9;
    ImuSample<double> x;
    x.t_ns = t;
    switch (m) {
      case Motion::kStationary:
        x.gyro.setZero();
        x.accel = Vec3<double>(0, 0, 9.81);
        break;
      case Motion::kSmall:
        x.gyro = Vec3<double>(1e-4, -2e-4, 5e-5) * (1 + 0.3 * std::sin(3 * s));
        x.accel = Vec3<double>(0.01, -0.02, 9.81) + 0.05 * Vec3<double>(std::sin(2 * s), 0, 0);
        break;
      case Motion::kGeneric:
        x.gyro = Vec3<double>(0.5 * std::sin(2 * s), 0.8 * std::cos(1.5 * s), 0.3 + 0.2 * s);
        x.accel = Vec3<double>(1.0 + std::sin(3 * s), -0.5 * std::cos(s), 9.81 + 0.3 * s);
        break;
      case Motion::kNearPi: {
        // Constant-magnitude rotation about a fixed axis with a small wobble: angle π - 0.02.
        const Vec3<double> axis = Vec3<double>(0.48, -0.6, 0.64).normalized();
        x.gyro = axis * ((M_PI - 0.02) / T_s) + 0.01 * Vec3<double>(std::sin(5 * s), 0, -std::sin(5 * s));
        x.accel = Vec3<double>(0.3, 2.0 * std::sin(s), 9.81);
        break;
      }
    }
    out.push_back(x.cast<T>());
  }
  return out;
}
}  // namespace

TEMPLATE_TEST_CASE("Bias Jacobians of the deltas match central differences", "[imu][jacobian]", float,
                   double) {
  using T = TestType;
  const TimeNs t0 = 0, t1 = kSecond / 2, period = 5'000'000;
  const Vec3<T> bg(T(0.003), T(-0.002), T(0.001)), ba(T(0.05), T(0.02), T(-0.04));
  for (Motion m : {Motion::kStationary, Motion::kSmall, Motion::kGeneric, Motion::kNearPi}) {
    const auto samples = motionSamples<T>(m, t0, t1, period);
    // The window ends between samples, so the partial last interval is covered too.
    const TimeNs t_end = t1 - 2'345'678;
    const auto pre = ImuPreintegration<T>::fromSamples(samples, t0, t_end, ImuNoise<T>::euroc(), bg, ba);
    if (m == Motion::kNearPi) CHECK(double(pre.deltaR().log().norm()) > M_PI - 0.1);
    auto g = [&](const Vec6<T>& d) {
      auto re = pre;
      re.reintegrate(bg + d.template head<3>(), ba + d.template tail<3>());
      return deltaMinus(deltasOf(re), deltasOf(pre));
    };
    const Mat<T, 9, 6> Jn = numericJacobian<T, 6>(g, std::is_same_v<T, float> ? T(1e-2) : T(1e-5));
    INFO("motion " << int(m));
    CHECK(relErr(biasJacobian(pre), Jn) < jacTol<T>());
    // The first-order update uses the same Jacobians: corrected(b) ⊖ base = J δb.
    const Vec6<T> db = (Vec6<T>() << T(1e-3), T(-2e-3), T(5e-4), T(1e-2), T(0), T(-1e-2)).finished();
    const Vec9<T> lin = deltaMinus(pre.corrected(bg + db.template head<3>(), ba + db.template tail<3>()),
                                   deltasOf(pre));
    CHECK(relErr(lin, (biasJacobian(pre) * db).eval()) < (std::is_same_v<T, float> ? 1e-4 : 1e-9));
  }
}

TEMPLATE_TEST_CASE("Merging equals integrating the concatenation", "[imu][merge]", float, double) {
  using T = TestType;
  const Trajectory traj;
  const TimeNs period = 5'000'000;
  const TimeNs ti = 150'000'000, tj = ti + 3 * kSecond / 4;
  const auto samples = traj.samples<T>(ti, tj, period, kBg, kBa);
  const ImuNoise<T> noise = ImuNoise<T>::euroc();
  const Vec3<T> bg = kBg.cast<T>(), ba = kBa.cast<T>();
  const auto whole = ImuPreintegration<T>::fromSamples(samples, ti, tj, noise, bg, ba);
  const double tol = std::is_same_v<T, float> ? 2e-5 : 1e-12;
  auto compare = [&](const ImuPreintegration<T>& a, const ImuPreintegration<T>& b, double t) {
    CHECK(a.tStartNs() == b.tStartNs());
    CHECK(a.tEndNs() == b.tEndNs());
    CHECK(a.intervals().size() == b.intervals().size());
    CHECK(relErr(deltaMinus(deltasOf(a), deltasOf(b)), Vec9<T>::Zero().eval()) < t);
    // covariance relative to its own scale
    const double cs = double(b.covariance().cwiseAbs().maxCoeff());
    CHECK(double((a.covariance() - b.covariance()).cwiseAbs().maxCoeff()) < t * cs);
    CHECK(relErr(biasJacobian(a), biasJacobian(b)) < t);
  };

  SECTION("split at a sample") {
    const TimeNs tk = ti + 50 * period;
    auto a = ImuPreintegration<T>::fromSamples(samples, ti, tk, noise, bg, ba);
    const auto b = ImuPreintegration<T>::fromSamples(samples, tk, tj, noise, bg, ba);
    a.append(b);
    compare(a, whole, tol);
  }
  SECTION("split between samples: equals re-integrating the concatenated intervals") {
    const TimeNs tk = ti + 61 * period + 1'234'567;
    const auto a = ImuPreintegration<T>::fromSamples(samples, ti, tk, noise, bg, ba);
    const auto b = ImuPreintegration<T>::fromSamples(samples, tk, tj, noise, bg, ba);
    const auto m = ImuPreintegration<T>::merge(a, b);
    auto re = m;
    re.reintegrate(bg, ba);
    compare(m, re, tol);
    // and differs from the unsplit integration only by the extra interpolation node (O(δt²))
    CHECK(m.intervals().size() == whole.intervals().size() + 1);
    CHECK(double(deltaMinus(deltasOf(m), deltasOf(whole)).norm()) < 1e-4);
  }
  SECTION("three pieces, the last linearised at another bias") {
    const TimeNs tk = ti + 20 * period, tl = ti + 90 * period;
    auto a = ImuPreintegration<T>::fromSamples(samples, ti, tk, noise, bg, ba);
    const auto b = ImuPreintegration<T>::fromSamples(samples, tk, tl, noise, bg, ba);
    const Vec3<T> other_bg = bg + Vec3<T>(T(0.01), T(0), T(-0.01));
    const auto c = ImuPreintegration<T>::fromSamples(samples, tl, tj, noise, other_bg, ba);
    a.append(b);
    a.append(c);
    compare(a, whole, std::is_same_v<T, float> ? 5e-5 : 1e-11);
    CHECK(a.biasGyro() == bg);
  }
}

TEMPLATE_TEST_CASE("Zero-length preintegration, configurable gravity, predict", "[imu]", float, double) {
  using T = TestType;
  const ImuNoise<T> noise = ImuNoise<T>::euroc();
  const Vec3<T> bg(T(0.001), T(0.002), T(-0.003)), ba(T(0.01), T(0), T(0.02));
  std::vector<ImuSample<T>> samples;
  const Vec3<T> g(T(0.3), T(-0.2), T(-9.80665));  // a tilted world, non-default gravity
  for (int k = 0; k <= 40; ++k) {
    samples.push_back(ImuSample<T>{TimeNs(k) * 5'000'000, bg, Vec3<T>(-g + ba)});  // at rest, level body
  }
  SECTION("zero length: identity deltas, zero covariance, predict is the identity") {
    const auto pre = ImuPreintegration<T>::fromSamples(samples, 42'000'000, 42'000'000, noise, bg, ba);
    CHECK(pre.durationNs() == 0);
    CHECK(pre.intervals().empty());
    CHECK(pre.deltaR().log().norm() == T(0));
    CHECK(pre.deltaV().norm() == T(0));
    CHECK(pre.deltaP().norm() == T(0));
    CHECK(pre.covariance().norm() == T(0));
    CHECK(pre.d_R_d_bg().norm() == T(0));
    NavState<T> s;
    s.t_ns = 42'000'000;
    s.T_W_B = SE3<T>(SO3<T>::exp(Vec3<T>(T(0.1), T(0.2), T(0.3))), Vec3<T>(T(1), T(2), T(3)));
    s.v_W = Vec3<T>(T(1), T(0), T(0));
    const NavState<T> out = pre.predict(s, g);
    CHECK(out.t_ns == s.t_ns);
    CHECK(out.T_W_B.minus(s.T_W_B).norm() == T(0));
    CHECK(out.v_W == s.v_W);
    // a residual needs an SPD covariance
    CHECK_THROWS_AS(residuals::InertialResidual<T>(pre), NotPositiveDefinite);
  }
  SECTION("at rest under the configured gravity the state does not move") {
    const auto pre = ImuPreintegration<T>::fromSamples(samples, 12'000'000, 187'000'000, noise, bg, ba);
    NavState<T> s;
    s.t_ns = 12'000'000;
    s.b_g = bg;
    s.b_a = ba;
    const NavState<T> out = pre.predict(s, g);
    CHECK(out.t_ns == 187'000'000);
    const double tol = std::is_same_v<T, float> ? 1e-5 : 1e-12;
    CHECK(double(out.v_W.norm()) < tol);
    CHECK(double(out.T_W_B.translation().norm()) < tol);
    CHECK(double(out.T_W_B.so3().log().norm()) < tol);
    // with the default gravity instead, the mismatch shows up as g_diff·Δt
    const NavState<T> out_def = pre.predict(s);
    const Vec3<T> expect = (imu::defaultGravity<T>() - g) * pre.dtSeconds();
    CHECK(double((out_def.v_W - expect).norm()) < 10 * tol);
  }
}

TEMPLATE_TEST_CASE("Bad IMU input is rejected", "[imu][bad-input]", float, double) {
  using T = TestType;
  const ImuNoise<T> noise = ImuNoise<T>::euroc();
  const Vec3<T> z = Vec3<T>::Zero();
  std::vector<ImuSample<T>> samples;
  for (int k = 0; k <= 10; ++k) samples.push_back(ImuSample<T>{TimeNs(k) * 5'000'000, z, Vec3<T>(T(0), T(0), T(9.81))});
  const TimeNs end = 50'000'000;
  REQUIRE_NOTHROW(ImuPreintegration<T>::fromSamples(samples, 0, end, noise, z, z));

  auto bad = samples;
  bad[4].gyro[1] = std::numeric_limits<T>::quiet_NaN();
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(bad, 0, end, noise, z, z), InvalidInput);
  bad = samples;
  bad[7].accel[2] = std::numeric_limits<T>::infinity();
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(bad, 0, end, noise, z, z), InvalidInput);
  bad = samples;
  bad[5].t_ns = bad[4].t_ns;  // duplicate stamp
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(bad, 0, end, noise, z, z), TimeOrderError);
  CHECK_THROWS_WITH(ImuPreintegration<T>::fromSamples(bad, 0, end, noise, z, z), Catch::Contains("duplicate"));
  bad = samples;
  bad[6].t_ns = bad[4].t_ns - 1;  // backwards
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(bad, 0, end, noise, z, z), TimeOrderError);
  // the window going backwards
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(samples, 30'000'000, 20'000'000, noise, z, z), TimeOrderError);
  // samples not covering the window, or none at all
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(samples, 0, end + 1, noise, z, z), InvalidInput);
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples(samples, -1, end, noise, z, z), InvalidInput);
  CHECK_THROWS_AS(ImuPreintegration<T>::fromSamples({}, 0, end, noise, z, z), InvalidInput);
  // bad noise or bias
  ImuNoise<T> neg = noise;
  neg.accel_noise_density = T(-1);
  CHECK_THROWS_AS(ImuPreintegration<T>(neg, z, z), InvalidInput);
  neg = noise;
  neg.gyro_random_walk = std::numeric_limits<T>::quiet_NaN();
  CHECK_THROWS_AS(ImuPreintegration<T>(neg, z, z), InvalidInput);
  const Vec3<T> nan_bias(T(0), std::numeric_limits<T>::quiet_NaN(), T(0));
  CHECK_THROWS_AS(ImuPreintegration<T>(noise, nan_bias, z), InvalidInput);
  // single interval API
  ImuPreintegration<T> p(noise, z, z);
  CHECK_THROWS_AS(p.integrateInterval(z, z, z, z, -5), TimeOrderError);
  CHECK_THROWS_AS(p.integrateInterval(z, nan_bias, z, z, 5), InvalidInput);
  p.integrateInterval(z, z, z, z, 0);
  CHECK(p.durationNs() == 0);
  // merging needs contiguous windows and the same noise
  auto a = ImuPreintegration<T>::fromSamples(samples, 0, 20'000'000, noise, z, z);
  const auto gap = ImuPreintegration<T>::fromSamples(samples, 25'000'000, end, noise, z, z);
  CHECK_THROWS_AS(a.append(gap), TimeOrderError);
  ImuNoise<T> other = noise;
  other.gyro_noise_density *= T(2);
  const auto b_other = ImuPreintegration<T>::fromSamples(samples, 20'000'000, end, other, z, z);
  CHECK_THROWS_AS(a.append(b_other), InvalidInput);
  // predict with a non-finite state
  NavState<T> s;
  s.v_W[0] = std::numeric_limits<T>::quiet_NaN();
  CHECK_THROWS_AS(a.predict(s), InvalidInput);
}
