// The GNSS-inertial error-state filter (furrow/imu/ins_filter.hpp): the propagation Jacobian F
// and the antenna Jacobian H against central differences through the NavState ⊕/⊖, in float and
// double, at generic and degenerate points (at rest, no rotation, near a half turn, no lever
// arm); the mechanisation equal to the preintegration's prediction; the propagated covariance
// against Monte-Carlo spreads (initial error and measurement noise); updates (a fix pulls the
// state, the gate, bad input refused with nothing changed); and a GNSS-inertial run with biased,
// noisy IMU data that stays within its covariance where dead reckoning drifts away.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "furrow/imu/ins_filter.hpp"
#include "furrow/imu/preintegration.hpp"
#include "numdiff.hpp"

using namespace furrow;
using furrow::test::jacTol;
using furrow::test::numericJacobian;
using furrow::test::randomVec;
using furrow::test::relErr;

namespace {

template <typename T>
using Filter = imu::InsFilter<T>;
template <typename T>
using Cov = typename Filter<T>::Cov;

template <typename T>
NavState<T> randomState(double rot_scale = 1.0) {
  NavState<T> x;
  x.T_W_B = SE3<T>(SO3<T>::exp(randomVec<T, 3>(rot_scale)), randomVec<T, 3>(3.0));
  x.v_W = randomVec<T, 3>(1.5);
  x.b_g = randomVec<T, 3>(0.01);
  x.b_a = randomVec<T, 3>(0.1);
  return x;
}

template <typename T>
typename Filter<T>::Options options() {
  typename Filter<T>::Options o;
  o.noise = imu::ImuNoise<T>{T(1.7e-4), T(2e-3), T(2e-5), T(3e-3)};
  return o;
}

// F at x for one step with the given measurements, analytic and by central differences of
// step(x ⊕ δ) ⊖ step(x).
template <typename T>
void checkF(const NavState<T>& x, const Vec3<T>& g0, const Vec3<T>& a0, const Vec3<T>& g1, const Vec3<T>& a1,
            T dt) {
  const Vec3<T> grav = imu::defaultGravity<T>();
  Cov<T> F;
  const NavState<T> y = Filter<T>::step(x, g0, a0, g1, a1, dt, grav, &F);
  const auto Fn = numericJacobian<T, 15>([&](const Vec15<T>& d) {
    return Filter<T>::step(x.plus(d), g0, a0, g1, a1, dt, grav).minus(y);
  });
  CHECK(relErr(F, Fn) < jacTol<T>());
}

}  // namespace

TEMPLATE_TEST_CASE("InsFilter: the propagation Jacobian matches central differences", "[ins][jacobian]", float,
                   double) {
  using T = TestType;
  for (int trial = 0; trial < 5; ++trial) {
    const NavState<T> x = randomState<T>();
    checkF<T>(x, randomVec<T, 3>(1.0), randomVec<T, 3>(3.0) + Vec3<T>(0, 0, 9.8), randomVec<T, 3>(1.0),
              randomVec<T, 3>(3.0) + Vec3<T>(0, 0, 9.8), T(0.05));
  }
  SECTION("degenerate: at rest, measurements equal to the biases (no rotation, no specific force)") {
    NavState<T> x = randomState<T>();
    x.v_W.setZero();
    checkF<T>(x, x.b_g, x.b_a, x.b_g, x.b_a, T(0.01));
  }
  SECTION("degenerate: attitude near a half turn, fast rotation over a long step") {
    NavState<T> x = randomState<T>();
    x.T_W_B = SE3<T>(SO3<T>::exp(Vec3<T>(T(0), T(3.1), T(0.02))), x.T_W_B.translation());
    checkF<T>(x, Vec3<T>(T(0.1), T(-2.5), T(3.0)), Vec3<T>(1, 2, 9), Vec3<T>(T(0.2), T(-2.4), T(3.1)), Vec3<T>(1, 2, 10),
              T(0.2));
  }
}

TEMPLATE_TEST_CASE("InsFilter: the antenna Jacobian matches central differences", "[ins][jacobian]", float,
                   double) {
  using T = TestType;
  const NavState<T> x = randomState<T>();
  for (const Vec3<T>& t_B_A : {Vec3<T>(T(0.3), T(-0.1), T(1.2)), Vec3<T>::Zero().eval()}) {
    Eigen::Matrix<T, 3, 15> H;
    const Vec3<T> h = Filter<T>::antennaPosition(x, t_B_A, &H);
    CHECK(relErr(h, x.T_W_B * t_B_A) < 1e-5);
    const auto Hn =
        numericJacobian<T, 15>([&](const Vec15<T>& d) { return Filter<T>::antennaPosition(x.plus(d), t_B_A); });
    CHECK(relErr(H, Hn) < jacTol<T>());
  }
}

TEST_CASE("InsFilter: the mechanisation equals the preintegration's prediction", "[ins]") {
  using T = double;
  // 2 s of a turning, accelerating body at 200 Hz
  std::vector<imu::ImuSampled> s;
  for (int k = 0; k <= 400; ++k) {
    const double t = 0.005 * k;
    s.push_back({static_cast<TimeNs>(k) * 5'000'000, Vec3<T>(0.1 * std::sin(t), 0.05, 0.4 * std::cos(2 * t)),
                 Vec3<T>(1.0 + std::sin(3 * t), 0.3, 9.81 + 0.2 * std::cos(t))});
  }
  NavState<T> x0 = randomState<T>();
  x0.t_ns = 0;
  Filter<T> f(options<T>());
  REQUIRE(f.reset(x0, Cov<T>::Identity() * 1e-4));
  for (std::size_t k = 1; k < s.size(); ++k)
    REQUIRE(f.propagate(s[k - 1].gyro, s[k - 1].accel, s[k].gyro, s[k].accel, s[k].t_ns - s[k - 1].t_ns));
  const auto pre = imu::ImuPreintegration<T>::fromSamples(s, 0, s.back().t_ns, options<T>().noise, x0.b_g, x0.b_a);
  const NavState<T> xp = pre.predict(x0);
  CHECK(f.state().t_ns == s.back().t_ns);
  CHECK(f.state().minus(xp).norm() < 1e-9);
}

TEST_CASE("InsFilter: the propagated covariance matches Monte-Carlo spreads", "[ins][covariance]") {
  using T = double;
  std::mt19937 gen(7);
  std::normal_distribution<double> nd;
  constexpr int kSteps = 100, kTrials = 3000;
  const TimeNs dt_ns = 10'000'000;  // 100 Hz, 1 s
  const Vec3<T> w(0.2, -0.1, 0.5), a(0.5, 0.2, 9.9);
  NavState<T> x0 = randomState<T>(0.5);
  auto run = [&](const NavState<T>& start, Filter<T>* f, auto&& noise) {
    NavState<T> x = start;
    for (int k = 0; k < kSteps; ++k) {
      const Vec3<T> wn = w + noise(0), an = a + noise(1);
      x = Filter<T>::step(x, wn, an, wn, an, 1e-2, imu::defaultGravity<T>());
      if (f) REQUIRE(f->propagate(w, a, w, a, dt_ns));
    }
    return x;
  };
  auto sampleCov = [](const std::vector<Vec15<T>>& d) {
    Cov<T> C = Cov<T>::Zero();
    for (const auto& e : d) C += e * e.transpose();
    return (C / static_cast<double>(d.size())).eval();
  };
  // Compares the diagonal and the correlations above 0.3 of the sample covariance with P.
  auto compare = [](const Cov<T>& C, const Cov<T>& P) {
    for (int i = 0; i < 15; ++i) {
      if (P(i, i) < 1e-14) continue;
      CHECK(C(i, i) / P(i, i) == Approx(1.0).margin(0.12));
      for (int j = 0; j < i; ++j) {
        if (P(j, j) < 1e-14) continue;
        const double rp = P(i, j) / std::sqrt(P(i, i) * P(j, j)), rc = C(i, j) / std::sqrt(C(i, i) * C(j, j));
        if (std::abs(rp) > 0.3) CHECK(rc == Approx(rp).margin(0.08));
      }
    }
  };
  SECTION("an initial error, no measurement noise") {
    Cov<T> P0 = Cov<T>::Zero();
    P0.diagonal() << 1e-4, 1e-4, 4e-4, 0.01, 0.01, 0.01, 0.0025, 0.0025, 0.0025, 1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3;
    typename Filter<T>::Options o = options<T>();
    o.noise = imu::ImuNoise<T>{};
    Filter<T> f(o);
    REQUIRE(f.reset(x0, P0));
    const NavState<T> nominal = run(x0, &f, [](int) { return Vec3<T>::Zero().eval(); });
    std::vector<Vec15<T>> d;
    for (int i = 0; i < kTrials; ++i) {
      Vec15<T> e;
      for (int j = 0; j < 15; ++j) e[j] = std::sqrt(P0(j, j)) * nd(gen);
      d.push_back(run(x0.plus(e), nullptr, [](int) { return Vec3<T>::Zero().eval(); }).minus(nominal));
    }
    compare(sampleCov(d), f.covariance());
  }
  SECTION("measurement noise and bias walk from an exact start") {
    typename Filter<T>::Options o = options<T>();
    o.noise = imu::ImuNoise<T>{1e-2, 5e-2, 0.0, 0.0};  // large, so that it dominates rounding
    Filter<T> f(o);
    REQUIRE(f.reset(x0, Cov<T>::Zero()));
    const NavState<T> nominal = run(x0, &f, [](int) { return Vec3<T>::Zero().eval(); });
    // the averaged measurement of an interval has the discrete white-noise σ_c/√δt
    const double sg = o.noise.gyroStd(1e-2), sa = o.noise.accelStd(1e-2);
    std::vector<Vec15<T>> d;
    for (int i = 0; i < kTrials; ++i) {
      d.push_back(run(x0, nullptr, [&](int which) {
                    const double s = which == 0 ? sg : sa;
                    return Vec3<T>(s * nd(gen), s * nd(gen), s * nd(gen));
                  }).minus(nominal));
    }
    compare(sampleCov(d), f.covariance());
  }
}

TEMPLATE_TEST_CASE("InsFilter: position updates, the gate and bad input", "[ins][update]", float, double) {
  using T = TestType;
  Filter<T> f(options<T>());
  const NavState<T> truth = randomState<T>();
  NavState<T> x = truth;
  x.T_W_B = SE3<T>(x.T_W_B.so3(), x.T_W_B.translation() + Vec3<T>(T(0.8), T(-0.5), T(0.3)));
  Cov<T> P = Cov<T>::Identity() * T(1e-4);
  P.template block<3, 3>(Filter<T>::kPos, Filter<T>::kPos) = Mat3<T>::Identity();
  const Vec3<T> t_B_A(T(0.2), T(0), T(1.0));
  SECTION("before reset nothing happens") {
    CHECK_FALSE(f.propagate(Vec3<T>::Zero(), Vec3<T>::Zero(), Vec3<T>::Zero(), Vec3<T>::Zero(), 1000));
    CHECK(f.updatePosition(Vec3<T>::Zero(), Mat3<T>::Identity(), t_B_A).status == Filter<T>::UpdateStatus::kInvalid);
  }
  REQUIRE(f.reset(x, P));
  SECTION("an exact fix pulls the position towards the truth and shrinks its variance") {
    const T before = (f.state().T_W_B.translation() - truth.T_W_B.translation()).norm();
    const auto r = f.updatePosition(truth.T_W_B * t_B_A, Mat3<T>::Identity() * T(0.01), t_B_A);
    CHECK(r.status == Filter<T>::UpdateStatus::kApplied);
    CHECK(r.nis > T(0));
    const T after = (f.state().T_W_B.translation() - truth.T_W_B.translation()).norm();
    CHECK(after < T(0.05) * before);
    CHECK(f.covariance()(Filter<T>::kPos, Filter<T>::kPos) < T(0.02));
    CHECK((f.covariance() - f.covariance().transpose()).cwiseAbs().maxCoeff() < T(1e-6));
  }
  SECTION("an outlier is gated and changes nothing") {
    const NavState<T> before = f.state();
    const auto r = f.updatePosition(truth.T_W_B * t_B_A + Vec3<T>(50, 0, 0), Mat3<T>::Identity() * T(0.01), t_B_A);
    CHECK(r.status == Filter<T>::UpdateStatus::kGated);
    CHECK(r.nis > T(16.27));
    CHECK(f.state().minus(before).norm() == T(0));
  }
  SECTION("a NaN fix, a covariance that is not positive definite, NaN IMU data, dt ≤ 0: refused") {
    const NavState<T> before = f.state();
    const Cov<T> P_before = f.covariance();
    const T nan = std::numeric_limits<T>::quiet_NaN();
    CHECK(f.updatePosition(Vec3<T>(nan, 0, 0), Mat3<T>::Identity(), t_B_A).status ==
          Filter<T>::UpdateStatus::kInvalid);
    Mat3<T> bad = Mat3<T>::Identity();
    bad(2, 2) = T(-1);
    CHECK(f.updatePosition(truth.T_W_B * t_B_A, bad, t_B_A).status == Filter<T>::UpdateStatus::kInvalid);
    CHECK(f.updatePosition(truth.T_W_B * t_B_A, Mat3<T>::Zero(), t_B_A).status == Filter<T>::UpdateStatus::kInvalid);
    const Vec3<T> g(T(0.1), T(0), T(0)), a(T(0), T(0), T(9.8));
    CHECK_FALSE(f.propagate(Vec3<T>(nan, 0, 0), a, g, a, 5'000'000));
    CHECK_FALSE(f.propagate(g, a, g, a, 0));
    CHECK_FALSE(f.propagate(g, a, g, a, -5'000'000));
    CHECK(f.state().minus(before).norm() == T(0));
    CHECK(f.state().t_ns == before.t_ns);
    CHECK((f.covariance() - P_before).norm() == T(0));
    NavState<T> nx = before;
    nx.v_W[0] = nan;
    CHECK_FALSE(f.reset(nx, P));
    Cov<T> asym = P;
    asym(0, 1) = T(0.5);
    CHECK_FALSE(f.reset(before, asym));
  }
}

TEST_CASE("InsFilter: GNSS-inertial navigation with a biased, noisy IMU stays within its covariance",
          "[ins][gnss]") {
  using T = double;
  std::mt19937 gen(3);
  std::normal_distribution<double> nd;
  // truth: the filter's own mechanisation driven by exact measurements of a field pass (forward
  // acceleration, a slow turn, a little vibration), 200 Hz for 60 s; a fix of the antenna every
  // 0.2 s with σ 0.3 m horizontally, 0.6 m vertically
  const TimeNs dt_ns = 5'000'000;
  const double dt = 5e-3;
  const Vec3<T> t_B_A(0.1, 0.0, 1.2), bg(0.002, -0.001, 0.003), ba(0.05, -0.04, 0.08);
  const double sh = 0.3, sv = 0.6;
  NavState<T> truth;
  truth.v_W = Vec3<T>(1.0, 0, 0);
  typename Filter<T>::Options o = options<T>();
  o.noise = imu::ImuNoise<T>{1e-3, 1e-2, 1e-5, 1e-3};  // a MEMS IMU
  Filter<T> ins(o), dead(o);
  Cov<T> P0 = Cov<T>::Zero();
  P0.diagonal() << 1e-5, 1e-5, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5, 0.01, 0.01, 0.01;
  REQUIRE(ins.reset(truth, P0));
  REQUIRE(dead.reset(truth, P0));
  Vec3<T> w_prev = Vec3<T>::Zero(), a_prev = -imu::defaultGravity<T>();
  Vec3<T> wm_prev = w_prev + bg, am_prev = a_prev + ba;
  int applied = 0, gated = 0, nees_n = 0;
  double nees_sum = 0;
  const Mat3<T> Sig = Vec3<T>(sh * sh, sh * sh, sv * sv).asDiagonal();
  for (int k = 1; k <= 12000; ++k) {
    const double t = k * dt;
    const Vec3<T> w(0.01 * std::sin(40 * t), 0.01 * std::cos(37 * t), 0.05 * std::sin(0.1 * t));
    const Vec3<T> a_true_body = truth.T_W_B.so3().inverse() * (-imu::defaultGravity<T>()) +
                                Vec3<T>(0.05 * std::sin(0.3 * t), 0, 0.2 * std::sin(25 * t));
    truth = Filter<T>::step(truth, w_prev, a_prev, w, a_true_body, dt, imu::defaultGravity<T>());
    truth.t_ns += dt_ns;
    const double sg = o.noise.gyroStd(dt), sa = o.noise.accelStd(dt);
    const Vec3<T> wm = w + bg + sg * Vec3<T>(nd(gen), nd(gen), nd(gen));
    const Vec3<T> am = a_true_body + ba + sa * Vec3<T>(nd(gen), nd(gen), nd(gen));
    REQUIRE(ins.propagate(wm_prev, am_prev, wm, am, dt_ns));
    REQUIRE(dead.propagate(wm_prev, am_prev, wm, am, dt_ns));
    w_prev = w, a_prev = a_true_body, wm_prev = wm, am_prev = am;
    if (k % 40 == 0) {
      const Vec3<T> z = truth.T_W_B * t_B_A + Vec3<T>(sh * nd(gen), sh * nd(gen), sv * nd(gen));
      const auto r = ins.updatePosition(z, Sig, t_B_A);
      applied += r.status == Filter<T>::UpdateStatus::kApplied;
      gated += r.status == Filter<T>::UpdateStatus::kGated;
      if (t > 20) {  // NEES of position and velocity once the biases have settled
        Vec6<T> e;
        e << ins.state().T_W_B.translation() - truth.T_W_B.translation(), ins.state().v_W - truth.v_W;
        Eigen::Matrix<T, 6, 6> C;
        const Mat3<T> R = ins.state().T_W_B.so3().matrix();
        // position block in world coordinates: δp_W = R δp_B
        Eigen::Matrix<T, 6, 6> M = Eigen::Matrix<T, 6, 6>::Zero();
        M.template block<3, 3>(0, 0) = R;
        M.template block<3, 3>(3, 3).setIdentity();
        C = M * ins.covariance().template block<6, 6>(Filter<T>::kPos, Filter<T>::kPos) * M.transpose();
        nees_sum += e.dot(C.ldlt().solve(e));
        ++nees_n;
      }
    }
  }
  const double err_ins = (ins.state().T_W_B.translation() - truth.T_W_B.translation()).norm();
  const double err_dead = (dead.state().T_W_B.translation() - truth.T_W_B.translation()).norm();
  INFO("GNSS-inertial error " << err_ins << " m, dead reckoning " << err_dead << " m, fixes applied " << applied
                              << ", gated " << gated << ", mean NEES (6 dof) " << nees_sum / nees_n);
  CHECK(err_ins < 0.5);
  CHECK(err_dead > 20 * err_ins);
  CHECK(applied >= 295);
  CHECK(gated <= 3);
  // the mean of a 6-dof NEES is 6; the fixes' noise is white, so the average over 200 fixes is tight
  CHECK(nees_sum / nees_n > 3.0);
  CHECK(nees_sum / nees_n < 10.0);
  // the accelerometer bias is observed through the fixes (horizontal axes while the body moves)
  CHECK((ins.state().b_a - ba).template head<2>().norm() < 0.05);
}
