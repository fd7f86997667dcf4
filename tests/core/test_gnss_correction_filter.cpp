// The correction filter that keeps the GNSS information of a map's past for the local BA
// (furrow/gnss/correction_filter.hpp): its Jacobian against central differences of the exact
// correction ((1 + s) Exp(ω) about p_ref, then + ρ) in float and double, at a generic point and
// at the reference point itself; recovery of a known correction from noise-free fixes; sequential
// folding equal to one batch; the mean taken off by an applied move; a change of reference that
// changes coordinates only, and time adds the drift; the prior in a pose's right-perturbation
// coordinates; a consistent covariance on noisy fixes (NEES); bad terms skipped; the receiver's
// bias: its Gauss-Markov step, the prior given the bias (Schur complement), and a bias told apart
// from the map's drift by its dynamics. The innovations' NIS, and the covariance scale estimated
// from it (furrow/gnss/covariance_scale.hpp): its clamps, bad samples, and a receiver that
// understates its σ by 1.6 found in the closed loop.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "furrow/gnss/correction_filter.hpp"
#include "furrow/gnss/covariance_scale.hpp"
#include "furrow/residuals/priors.hpp"
#include "numdiff.hpp"

using namespace furrow;
using furrow::test::jacTol;
using furrow::test::numericJacobian;
using furrow::test::randomVec;
using furrow::test::relErr;

namespace {
template <typename T>
using State = typename gnss::RigidCorrectionFilter<T>::State;
template <typename T>
using Cov = typename gnss::RigidCorrectionFilter<T>::Cov;
constexpr int kDim = gnss::RigidCorrectionFilter<double>::kDim;
constexpr int kBias = gnss::RigidCorrectionFilter<double>::kBias;

// The correction alone: the bias held at 0 (zero variance), as with GNSS.bias_state 0.
template <typename T>
Cov<T> heldBias(Cov<T> P) {
  P.template rightCols<3>().setZero();
  P.template bottomRows<3>().setZero();
  return P;
}

// The exact correction of a point: p ↦ (1 + s) Exp(ω)(p - p_ref) + p_ref + ρ.
template <typename T>
Vec3<T> corrected(const Vec3<T>& p, const Vec3<T>& p_ref, const State<T>& c) {
  return (T(1) + c[6]) * (SO3<T>::exp(Vec3<T>(c.template head<3>())) * (p - p_ref)) + p_ref + c.template segment<3>(3);
}
// A field pass: 60 m of row, a U-turn and some of the way back, with antenna heights varying.
template <typename T>
std::vector<Vec3<T>> path(int n) {
  std::vector<Vec3<T>> p;
  for (int i = 0; i < n; ++i) {
    const double s = 100.0 * i / (n - 1);
    if (s < 60) p.emplace_back(T(s), T(0), T(0.1 * std::sin(s)));
    else p.emplace_back(T(60 + 3 * std::sin((s - 60) / 10)), T(6 - 6 * std::cos((s - 60) / 10)), T(0.05));
  }
  return p;
}
}  // namespace

TEMPLATE_TEST_CASE("correction filter: the Jacobian of a fix's residual against central differences", "[gnss][jacobian]", float,
                   double) {
  using T = TestType;
  const SO3<T> R_A_W = SO3<T>::exp(Vec3<T>(T(0.01), T(-0.02), T(1.1)));
  const Vec3<T> p_W_A(T(3), T(-2), T(0.5));
  const Vec3<T> z = randomVec<T, 3>(10.0);
  const Vec3<T> p_ref(T(12), T(4), T(0.3));
  for (const Vec3<T>& p : {Vec3<T>(T(20), T(-7), T(1.2)), p_ref}) {  // generic; at the reference (no lever)
    auto r = [&](const State<T>& c) {
      return Vec3<T>(z - R_A_W * (corrected<T>(p, p_ref, c) - p_W_A) - Vec3<T>(c.template tail<3>()));
    };
    const auto J_num = numericJacobian<T, kDim>(r);
    const Mat<T, 3, kDim> J = gnss::RigidCorrectionFilter<T>::jacobian(p, p_ref, R_A_W);
    CHECK(relErr(J, J_num) < jacTol<T>());
  }
}

TEMPLATE_TEST_CASE("correction filter: recovers a known correction from noise-free fixes", "[gnss]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 2e-3 : 1e-6;
  const SO3<T> R_A_W = SO3<T>::exp(Vec3<T>(T(0), T(0), T(0.7)));
  const Vec3<T> p_W_A(T(1), T(2), T(0));
  const std::vector<Vec3<T>> p = path<T>(200);
  const Vec3<T> p_ref = p[120];
  State<T> c_true;
  c_true << T(2e-4), T(-1e-4), T(3e-3), T(0.4), T(-0.25), T(0.1), T(0.008), T(0), T(0), T(0);  // small tilt, 0.17° yaw, dm, 0.8 %
  std::vector<gnss::CorrectionTerm<T>> terms;
  for (const auto& q : p) {
    gnss::CorrectionTerm<T> t;
    t.p_W = q;
    t.r_A = R_A_W * (corrected<T>(q, p_ref, c_true) - p_W_A) - R_A_W * (q - p_W_A);  // z - h(p)
    t.info_A = Mat3<T>::Identity() * T(4);                                           // σ 0.5 m
    terms.push_back(t);
  }
  gnss::RigidCorrectionFilter<T> f;
  f.reset(p_ref, heldBias<T>(Cov<T>::Identity()), 0);  // σ 1 rad, 1 m, 1: 1/800 of the fixes' information
  REQUIRE(f.absorb(terms, R_A_W) == 200);
  // First order in ω and s: the exact model differs by about |ω|(|ω| + s)·60 m ≈ 2e-3 m.
  // ω in mrad, so that the comparison is relative (relErr is absolute below 1).
  CHECK(relErr(Vec3<T>(f.mean().template head<3>() * T(1e3)), Vec3<T>(c_true.template head<3>() * T(1e3))) < 0.02 + tol);
  CHECK(relErr(Vec3<T>(f.mean().template segment<3>(3)), Vec3<T>(c_true.template segment<3>(3))) < 5e-3);
  CHECK(double(f.mean()[6]) == Approx(double(c_true[6])).margin(1e-4));
  // The covariance shrank from the prior's 1 m² to the fixes' information, about 0.25/200 m².
  CHECK(double(f.covariance()(3, 3)) < 0.25 / 200 * 3);
  CHECK(double(f.covariance()(3, 3)) > 0.25 / 200 / 3);
}

TEMPLATE_TEST_CASE("correction filter: the Kalman updates equal the batch Gauss-Newton step on prior and fixes", "[gnss]", float,
                   double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-3 : 1e-9;
  const SO3<T> R_A_W = SO3<T>::exp(Vec3<T>(T(0.002), T(0), T(-2.0)));
  const std::vector<Vec3<T>> p = path<T>(40);
  std::vector<gnss::CorrectionTerm<T>> terms;
  for (const auto& q : p) {
    gnss::CorrectionTerm<T> t{q, randomVec<T, 3>(0.5), Mat3<T>::Identity() * T(4), T(1)};
    t.info_A(2, 2) = T(1);
    terms.push_back(t);
  }
  terms[7].weight = T(0.3);
  Cov<T> P0 = Cov<T>::Identity() * T(0.01);
  P0(2, 2) = T(1e-4);
  P0(6, 6) = T(1e-4);
  gnss::RigidCorrectionFilter<T> batch;
  batch.reset(p[10], P0, 0);
  REQUIRE(batch.absorb(terms, R_A_W) == static_cast<int>(terms.size()));
  // The batch Gauss-Newton step on prior and fixes, in information form.
  Cov<T> H = P0.inverse();
  State<T> g = State<T>::Zero();
  for (const auto& t : terms) {
    const Mat<T, 3, kDim> J = gnss::RigidCorrectionFilter<T>::jacobian(t.p_W, p[10], R_A_W);
    H += t.weight * J.transpose() * t.info_A * J;
    g += t.weight * J.transpose() * t.info_A * t.r_A;
  }
  const State<T> c_gn = -H.ldlt().solve(g);
  CHECK(relErr(State<T>(batch.mean() * T(10)), State<T>(c_gn * T(10))) < tol * 10);
  CHECK(relErr(Cov<T>(batch.covariance() * T(1e3)), Cov<T>(H.inverse() * T(1e3))) < tol * 10);
}

TEMPLATE_TEST_CASE("correction filter: an applied move is taken off the mean; a new reference changes coordinates only", "[gnss]",
                   float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-12;
  gnss::RigidCorrectionFilter<T> f;
  Cov<T> P0 = Cov<T>::Identity() * T(0.04);
  P0.template topLeftCorner<3, 3>() = Mat3<T>::Identity() * T(1e-6);
  P0(6, 6) = T(1e-4);
  f.reset(Vec3<T>(T(5), T(1), T(0)), P0, 1'000'000'000);
  const SO3<T> R_A_W;
  std::vector<gnss::CorrectionTerm<T>> terms;
  for (const auto& q : path<T>(30)) terms.push_back({q, Vec3<T>(T(0.3), T(-0.1), T(0.05)), Mat3<T>::Identity() * T(4), T(1)});
  f.absorb(terms, R_A_W);
  const State<T> c = f.mean();
  REQUIRE(c.norm() > 0.01);

  // A move of the map: c ← c - Δ.
  Vec6<T> d;
  d << T(1e-4), T(0), T(-2e-4), T(0.1), T(0.05), T(0);
  f.applied(d);
  State<T> c_moved = c;
  c_moved.template head<6>() -= d;  // the scale stays: a rigid move does not do it
  CHECK(relErr(f.mean(), c_moved) < tol);
  // Δ from two poses: the rotation between them and the displacement of the first.
  const SE3<T> A(SO3<T>::exp(Vec3<T>(T(0.1), T(0.2), T(0.3))), Vec3<T>(T(1), T(2), T(3)));
  const SE3<T> B(SO3<T>::exp(d.template head<3>()) * A.so3(), A.translation() + d.template tail<3>());
  CHECK(relErr(gnss::RigidCorrectionFilter<T>::between(A, B), d) < (std::is_same_v<T, float> ? 1e-5 : 1e-12));
  f.applied(-d);

  // Moving the reference without time passing: every point's predicted displacement and its
  // covariance stay (ρ' = ρ + ω × (p_new - p_ref)).
  const SO3<T> I;
  const Vec3<T> q(T(40), T(-3), T(1));
  const Mat<T, 3, kDim> J0 = gnss::RigidCorrectionFilter<T>::jacobian(q, f.reference(), I);
  const Vec3<T> disp0 = -J0 * f.mean();
  const Mat3<T> cov0 = J0 * f.covariance() * J0.transpose();
  REQUIRE(f.moveReference(Vec3<T>(T(25), T(4), T(0.2)), 1'000'000'000, State<T>::Constant(T(0.1))));
  const Mat<T, 3, kDim> J1 = gnss::RigidCorrectionFilter<T>::jacobian(q, f.reference(), I);
  CHECK(relErr(Vec3<T>(-J1 * f.mean()), disp0) < (std::is_same_v<T, float> ? 1e-5 : 1e-12));
  CHECK(relErr(Mat3<T>(J1 * f.covariance() * J1.transpose() * T(100)), Mat3<T>(cov0 * T(100))) <
        (std::is_same_v<T, float> ? 1e-4 : 1e-10));
  // Time passing adds the drift q²·dt on the diagonal and leaves the mean.
  const Cov<T> P1 = f.covariance();
  const State<T> c1 = f.mean();
  State<T> qd;
  qd << T(1e-5), T(1e-5), T(2e-4), T(0.01), T(0.01), T(0.003), T(1e-3), T(0.02), T(0.02), T(0.05);  // bias: a random walk
  REQUIRE(f.moveReference(f.reference(), 5'000'000'000, qd));  // 4 s later
  const Cov<T> Q = Cov<T>(qd.cwiseProduct(qd).asDiagonal()) * T(4);
  CHECK(relErr(Cov<T>((f.covariance() - P1) * T(1e4)), Cov<T>(Q * T(1e4))) < tol * 100);
  CHECK(relErr(f.mean(), c1) < tol);
  // Time never goes back: an older stamp adds nothing.
  const Cov<T> P2 = f.covariance();
  REQUIRE(f.moveReference(f.reference(), 2'000'000'000, qd));
  CHECK(relErr(f.covariance(), P2) < tol);
  CHECK(f.referenceTime() == 5'000'000'000);
}

TEMPLATE_TEST_CASE("correction filter: the prior in a pose's right-perturbation coordinates", "[gnss]", float, double) {
  using T = TestType;
  const SE3<T> X(SO3<T>::exp(Vec3<T>(T(0.3), T(-0.2), T(2.5))), Vec3<T>(T(7), T(-3), T(0.4)));
  gnss::RigidCorrectionFilter<T> f;
  Cov<T> P0 = Cov<T>::Identity() * T(0.01);
  P0(2, 5) = P0(5, 2) = T(0.002);
  P0(6, 3) = P0(3, 6) = T(0.001);
  f.reset(X.translation(), P0, 0);
  Vec6<T> d;
  d << T(-1e-3), T(2e-3), T(5e-3), T(0.2), T(-0.1), T(0.05);
  f.applied(-d);  // mean = d
  Vec6<T> m;
  Mat6<T> S;
  f.inBody(X.so3(), m, S);
  // X ⊕ m = (R Exp(δφ), t + R δt) is X corrected by d: Exp(ω) R and t + ρ, and the solver's
  // PosePrior centred at X.plus(m) is zero there.
  const SE3<T> centre = X.plus(m);
  CHECK(residuals::PosePrior<T>(centre)(SE3<T>(SO3<T>::exp(Vec3<T>(d.template head<3>())) * X.so3(),
                                               Vec3<T>(X.translation() + d.template tail<3>())))
            .norm() < (std::is_same_v<T, float> ? 1e-5 : 1e-12));
  const SO3<T> R_centre = X.so3() * SO3<T>::exp(Vec3<T>(m.template head<3>()));
  const Vec3<T> t_centre = X.translation() + X.so3() * Vec3<T>(m.template tail<3>());
  const double tol = std::is_same_v<T, float> ? 1e-5 : 1e-12;
  CHECK(relErr(R_centre.matrix(), (SO3<T>::exp(Vec3<T>(d.template head<3>())) * X.so3()).matrix()) < tol * 10);
  CHECK(relErr(t_centre, Vec3<T>(X.translation() + d.template tail<3>())) < tol * 10);
  // The covariance is the same Gaussian in the rotated coordinates: B P Bᵀ, B = diag(Rᵀ, Rᵀ).
  Mat6<T> B = Mat6<T>::Zero();
  B.template topLeftCorner<3, 3>() = X.so3().inverse().matrix();
  B.template bottomRightCorner<3, 3>() = B.template topLeftCorner<3, 3>();
  const Mat6<T> P0_rigid = P0.template topLeftCorner<6, 6>();
  CHECK(relErr(Mat6<T>(S * T(100)), Mat6<T>(B * P0_rigid * B.transpose() * T(100))) < tol * 10);
}

TEMPLATE_TEST_CASE("correction filter: a state of zero variance is held (no scale: GNSS.drift_scale_per_sqrt_s 0)", "[gnss]", float,
                   double) {
  using T = TestType;
  Cov<T> P0 = Cov<T>::Identity() * T(0.01);
  P0(6, 6) = T(0);  // no scale
  gnss::RigidCorrectionFilter<T> f;
  f.reset(Vec3<T>(T(3), T(0), T(0)), P0, 0);
  const SO3<T> R_A_W = SO3<T>::exp(Vec3<T>(T(0), T(0), T(0.5)));
  State<T> q = State<T>::Constant(T(0.01));
  q[6] = T(0);
  for (int k = 1; k <= 50; ++k) {
    std::vector<gnss::CorrectionTerm<T>> terms;
    for (const auto& p : path<T>(20)) terms.push_back({p, Vec3<T>(T(0.2), T(-0.3), T(0.1)), Mat3<T>::Identity() * T(4), T(1)});
    REQUIRE(f.absorb(terms, R_A_W) == 20);
    REQUIRE(f.moveReference(Vec3<T>(T(3 + 0.2 * k), T(0), T(0)), k * 400'000'000LL, q));
  }
  CHECK(f.mean()[6] == T(0));
  CHECK(f.covariance().row(6).isZero(0));
  CHECK(f.covariance().col(6).isZero(0));
  const Eigen::SelfAdjointEigenSolver<Mat6<T>> es(Mat6<T>(f.covariance().template topLeftCorner<6, 6>()));
  CHECK(double(es.eigenvalues().minCoeff()) > 0);
  CHECK(f.mean().allFinite());
}

TEST_CASE("correction filter: the covariance is consistent with the error on noisy fixes (NEES)", "[gnss]") {
  // 300 trials of 150 fixes (σ 0.5 m horizontal, 1 m vertical) on a known correction, from a
  // broad prior: the mean normalised estimation error squared is 7 (7 dof) for a consistent
  // filter; 300 trials put its 99.9 % interval at about [6.3, 7.7].
  std::mt19937 gen(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  const SO3<double> R_A_W = SO3<double>::exp(Vec3<double>(0, 0, -0.4));
  const std::vector<Vec3<double>> p = path<double>(150);
  double nees = 0;
  const int trials = 300;
  for (int k = 0; k < trials; ++k) {
    State<double> c_true;
    c_true << 1e-4 * nd(gen), 1e-4 * nd(gen), 2e-3 * nd(gen), 0.3 * nd(gen), 0.3 * nd(gen), 0.5 * nd(gen), 0.005 * nd(gen), 0, 0, 0;
    const Vec3<double> p_ref = p[100];
    std::vector<gnss::CorrectionTerm<double>> terms;
    for (const auto& q : p) {
      Mat3<double> info = Mat3<double>::Identity() * 4;
      info(2, 2) = 1;
      const Vec3<double> noise(0.5 * nd(gen), 0.5 * nd(gen), 1.0 * nd(gen));
      // Linear model (the filter's own): z - h(p) = -J c + noise.
      const Mat<double, 3, kDim> J = gnss::RigidCorrectionFilter<double>::jacobian(q, p_ref, R_A_W);
      terms.push_back({q, Vec3<double>(-J * c_true + noise), info, 1.0});
    }
    gnss::RigidCorrectionFilter<double> f;
    const Cov<double> P0 = heldBias<double>(Cov<double>::Identity() * 1e6);  // no bias: the 7 dof
    f.reset(p_ref, P0, 0);
    REQUIRE(f.absorb(terms, R_A_W) == 150);
    const Eigen::Matrix<double, 7, 1> e = (f.mean() - c_true).head<7>();
    nees += e.dot(f.covariance().topLeftCorner<7, 7>().ldlt().solve(e));
  }
  nees /= trials;
  CHECK(nees > 6.3);
  CHECK(nees < 7.7);
}

TEMPLATE_TEST_CASE("correction filter: bad terms are skipped and a bad reference is refused", "[gnss][bad_input]", float, double) {
  using T = TestType;
  const T nan = std::numeric_limits<T>::quiet_NaN();
  gnss::RigidCorrectionFilter<T> f;
  f.reset(Vec3<T>::Zero(), Cov<T>::Identity() * T(0.01), 0);
  const auto P0 = f.covariance();
  const SO3<T> I;
  std::vector<gnss::CorrectionTerm<T>> bad{
      {Vec3<T>(nan, T(0), T(0)), Vec3<T>::Ones(), Mat3<T>::Identity(), T(1)},
      {Vec3<T>::Ones(), Vec3<T>(T(0), nan, T(0)), Mat3<T>::Identity(), T(1)},
      {Vec3<T>::Ones(), Vec3<T>::Ones(), Mat3<T>::Identity() * nan, T(1)},
      {Vec3<T>::Ones(), Vec3<T>::Ones(), Mat3<T>::Identity(), T(0)},
      {Vec3<T>::Ones(), Vec3<T>::Ones(), Mat3<T>::Identity(), nan},
  };
  CHECK(f.absorb(bad, I) == 0);
  CHECK(f.mean().isZero(0));
  CHECK(f.covariance() == P0);
  bad.push_back({Vec3<T>::Ones(), Vec3<T>::Ones(), Mat3<T>::Identity(), T(1)});
  CHECK(f.absorb(bad, I) == 1);
  CHECK(f.mean().allFinite());
  // An indefinite information is no fix either.
  Mat3<T> indefinite = Mat3<T>::Identity();
  indefinite(2, 2) = T(-1);
  CHECK(f.absorb(std::vector<gnss::CorrectionTerm<T>>{{Vec3<T>::Ones(), Vec3<T>::Ones(), indefinite, T(1)}}, I) == 0);
  // A singular covariance (an information of zero) is no fix.
  CHECK(f.absorb(std::vector<gnss::CorrectionTerm<T>>{{Vec3<T>::Ones(), Vec3<T>::Ones(), Mat3<T>::Zero(), T(1)}}, I) == 0);
  CHECK_FALSE(f.moveReference(Vec3<T>(nan, T(0), T(0)), 1, State<T>::Zero()));
  CHECK(f.reference().allFinite());
  CHECK_FALSE(f.moveReference(Vec3<T>::Zero(), 1, State<T>::Constant(std::numeric_limits<T>::infinity())));
  CHECK(f.covariance().allFinite());
}

TEMPLATE_TEST_CASE("correction filter: the bias's Gauss-Markov step and its stationary sigma", "[gnss]", float, double) {
  using T = TestType;
  const double tol = std::is_same_v<T, float> ? 1e-5 : 1e-12;
  gnss::RigidCorrectionFilter<T> f;
  f.setBiasCorrelationTime(T(20));
  Cov<T> P0 = Cov<T>::Identity() * T(0.01);
  P0.template bottomRightCorner<3, 3>() = Mat3<T>::Identity() * T(0.04);
  f.reset(Vec3<T>::Zero(), P0, 0);
  // A bias seen by fixes of a constant offset with the correction held.
  std::vector<gnss::CorrectionTerm<T>> terms;
  for (int i = 0; i < 20; ++i) terms.push_back({Vec3<T>::Zero(), Vec3<T>(T(0.3), T(-0.2), T(0.5)), Mat3<T>::Identity() * T(4), T(1)});
  REQUIRE(f.absorb(terms, SO3<T>()) == 20);
  const Vec3<T> b0 = f.bias();
  const Mat3<T> Pb0 = f.biasCovariance();
  const Eigen::Matrix<T, 7, 7> Pc0 = f.covariance().template topLeftCorner<7, 7>();
  REQUIRE(b0.norm() > T(0.1));
  State<T> q = State<T>::Zero();
  q.template tail<3>() = Vec3<T>(T(0.1), T(0.1), T(0.2));  // stationary σ = q √(τ/2): 0.316, 0.632 m
  REQUIRE(f.moveReference(Vec3<T>::Zero(), 5'000'000'000, q));  // 5 s: φ = exp(-1/4)
  const T phi = std::exp(T(-0.25));
  CHECK(relErr(f.bias(), Vec3<T>(b0 * phi)) < tol);
  const Mat3<T> Q = Mat3<T>(q.template tail<3>().cwiseProduct(q.template tail<3>()).asDiagonal()) * (T(10) * (T(1) - phi * phi));
  CHECK(relErr(Mat3<T>(f.biasCovariance() * T(100)), Mat3<T>((phi * phi * Pb0 + Q) * T(100))) < tol * 100);
  // The correction's own drift is untouched (q = 0 there).
  CHECK(relErr(Eigen::Matrix<T, 7, 7>(f.covariance().template topLeftCorner<7, 7>()), Pc0) < tol);
  // Long after: the mean returns to 0, the variance to the stationary σ², whatever came before.
  REQUIRE(f.moveReference(Vec3<T>::Zero(), 2'000'000'000'000LL, q));
  CHECK(f.bias().norm() < T(1e-6));
  CHECK(double(f.biasCovariance()(0, 0)) == Approx(0.1).epsilon(1e-4));
  CHECK(double(f.biasCovariance()(2, 2)) == Approx(0.4).epsilon(1e-4));
  // Without a correlation time the bias is a random walk: q²·dt.
  gnss::RigidCorrectionFilter<T> g;
  g.reset(Vec3<T>::Zero(), P0, 0);
  REQUIRE(g.moveReference(Vec3<T>::Zero(), 4'000'000'000, q));
  CHECK(double(g.biasCovariance()(2, 2)) == Approx(0.04 + 0.04 * 4).epsilon(1e-5));
}

TEMPLATE_TEST_CASE("correction filter: the anchor prior given the bias is the Schur complement", "[gnss]", float, double) {
  using T = TestType;
  Cov<T> P0 = Cov<T>::Identity() * T(0.01);
  P0.template bottomRightCorner<3, 3>() = Mat3<T>::Identity() * T(0.25);
  P0(3, kBias) = P0(kBias, 3) = T(-0.03);  // ρ_x and b_x: seen together, known mostly as a sum
  P0(5, kBias + 2) = P0(kBias + 2, 5) = T(0.02);
  gnss::RigidCorrectionFilter<T> f;
  f.reset(Vec3<T>::Zero(), P0, 0);
  const SO3<T> R = SO3<T>::exp(Vec3<T>(T(0.1), T(0), T(0.8)));
  Vec6<T> m;
  Mat6<T> S;
  f.inBody(R, m, S);
  using Mat6T = Mat6<T>;
  const Mat6T P_cc = P0.template topLeftCorner<6, 6>();
  const Mat<T, 6, 3> P_cb = P0.template block<6, 3>(0, kBias);
  const Mat3<T> P_bb = P0.template bottomRightCorner<3, 3>();
  const Mat6T schur = P_cc - P_cb * P_bb.inverse() * P_cb.transpose();
  Mat6T B = Mat6T::Zero();
  B.template topLeftCorner<3, 3>() = R.inverse().matrix();
  B.template bottomRightCorner<3, 3>() = B.template topLeftCorner<3, 3>();
  CHECK(relErr(Mat6T(S * T(100)), Mat6T(B * schur * B.transpose() * T(100))) < (std::is_same_v<T, float> ? 1e-4 : 1e-10));
  CHECK(S(3, 3) + S(4, 4) + S(5, 5) < P_cc(3, 3) + P_cc(4, 4) + P_cc(5, 5));  // knowing b, ρ is known better
}

TEST_CASE("correction filter: a Gauss-Markov bias is told apart from the map's drift", "[gnss]") {
  // A map without drift (the truth) seen by a receiver whose error is a Gauss-Markov bias (σ 0.5
  // m, τ 30 s) plus white noise (σ 0.3 m), 5 fixes/s for 300 s along a row. The filter moves its
  // reference with the newest fix and assumes a small drift (0.003 m/√s). Without a bias state
  // its translation follows the receiver's bias; with one it stays nearer the truth (0).
  std::mt19937 gen(11);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double tau = 30, sb = 0.5, sw = 0.3, dt = 0.2;
  const int n = 1500;
  std::vector<Vec3<double>> b(n), z(n), p(n);
  // Draws one statement at a time: the order in which a constructor's arguments are evaluated
  // is unspecified (it differed between the Release and the sanitizer build).
  auto draw = [&] {
    Vec3<double> v;
    for (int k = 0; k < 3; ++k) v[k] = nd(gen);
    return v;
  };
  Vec3<double> bk = sb * draw();
  const double phi = std::exp(-dt / tau);
  for (int i = 0; i < n; ++i) {
    bk = phi * bk + sb * std::sqrt(1 - phi * phi) * draw();
    b[i] = bk;
    p[i] = Vec3<double>(0.6 * dt * i, 0, 0);
    z[i] = bk + sw * draw();  // r = z - h(p) with the true map
  }
  auto run = [&](bool with_bias, double& rho_rms, double& bias_err_rms) {
    gnss::RigidCorrectionFilter<double> f;
    Cov<double> P0 = Cov<double>::Identity() * 1e-4;
    P0(6, 6) = 0;
    State<double> q = State<double>::Zero();
    q.segment<3>(3).setConstant(0.003);
    if (with_bias) {
      f.setBiasCorrelationTime(tau);
      P0.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * sb * sb;
      q.tail<3>().setConstant(sb * std::sqrt(2 / tau));
    } else {
      P0 = heldBias<double>(P0);
    }
    f.reset(p[0], P0, 0);
    double s_rho = 0, s_b = 0;
    for (int i = 0; i < n; ++i) {
      REQUIRE(f.moveReference(p[i], static_cast<std::int64_t>(i * dt * 1e9), q));
      std::vector<gnss::CorrectionTerm<double>> t{{p[i], z[i], Mat3<double>::Identity() / (sw * sw + sb * sb * !with_bias), 1.0}};
      REQUIRE(f.absorb(t, SO3<double>()) == 1);
      if (i < n / 5) continue;  // after the start
      s_rho += f.mean().segment<3>(3).squaredNorm();
      s_b += (f.bias() - b[i]).squaredNorm();
    }
    rho_rms = std::sqrt(s_rho / (n - n / 5));
    bias_err_rms = std::sqrt(s_b / (n - n / 5));
  };
  double rho_without = 0, rho_with = 0, b_without = 0, b_with = 0;
  run(false, rho_without, b_without);
  run(true, rho_with, b_with);
  double b_rms = 0;
  for (int i = n / 5; i < n; ++i) b_rms += b[i].squaredNorm();
  b_rms = std::sqrt(b_rms / (n - n / 5));
  INFO("bias rms " << b_rms << ", rho rms without bias state " << rho_without << ", with " << rho_with << "; bias error with "
                   << b_with);
  CHECK(rho_without > 0.4 * b_rms);   // follows the receiver
  // Measured (seed 11): bias 0.71 m RMS; ρ 0.39 m without the bias state, 0.32 m with it, the
  // bias tracked to 0.37 m (with the draws in another order: 0.41 and 0.25 m). The bias
  // averages out only over several τ, so some of it stays in ρ.
  CHECK(rho_with < 0.9 * rho_without);
  CHECK(b_with < 0.6 * b_rms);        // the bias is tracked
}

namespace {
// The NEES test's setup: `trials` filters of 150 fixes each on a random correction; the fixes'
// true error is `understate` times the σ they report (0.5 m horizontal, 1 m vertical). Each
// fix's information is divided by the scale in use (as gnss_fusion.cpp does) and its NIS fed
// to `scale` when given. Returns the mean NIS over all fixes.
double nisRun(int trials, double understate, gnss::CovarianceScale<double>* scale, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  const SO3<double> R_A_W = SO3<double>::exp(Vec3<double>(0, 0, -0.4));
  const std::vector<Vec3<double>> p = path<double>(150);
  double sum = 0;
  long n = 0;
  for (int k = 0; k < trials; ++k) {
    State<double> c_true;
    c_true << 1e-4 * nd(gen), 1e-4 * nd(gen), 2e-3 * nd(gen), 0.3 * nd(gen), 0.3 * nd(gen), 0.5 * nd(gen), 0.005 * nd(gen), 0, 0, 0;
    const Vec3<double> p_ref = p[100];
    gnss::RigidCorrectionFilter<double> f;
    f.reset(p_ref, heldBias<double>(Cov<double>::Identity() * 1e6), 0);
    for (const auto& q : p) {  // one fix at a time: the scale moves between them
      Mat3<double> info = Mat3<double>::Identity() * 4;
      info(2, 2) = 1;
      const double k_used = scale ? scale->scale() : 1.0;
      const Vec3<double> noise = understate * Vec3<double>(0.5 * nd(gen), 0.5 * nd(gen), 1.0 * nd(gen));
      const Mat<double, 3, kDim> J = gnss::RigidCorrectionFilter<double>::jacobian(q, p_ref, R_A_W);
      const std::vector<gnss::CorrectionTerm<double>> t{{q, Vec3<double>(-J * c_true + noise), Mat3<double>(info / k_used), 1.0}};
      double nis = -1;
      REQUIRE(f.absorb(t, R_A_W, &nis) == 1);
      REQUIRE(std::isfinite(nis));
      sum += nis;
      ++n;
      if (scale) scale->add(nis, 3);
    }
  }
  return sum / static_cast<double>(n);
}
}  // namespace

TEST_CASE("correction filter: the innovations' NIS, and the receiver's covariance scale found from it", "[gnss]") {
  // A consistent receiver: the mean NIS is 3 less what the 7 estimated dof take (the sum of a
  // batch's NIS is its residual χ² of 3·150 - 7 dof): 2.953; 100 trials (15000 fixes, variance
  // 6 each) put it within ±0.07 at 99.9 %.
  CHECK(nisRun(100, 1.0, nullptr, 11) == Approx(3.0 * (1.0 - 7.0 / 450.0)).margin(0.07));
  // A receiver whose error is 1.6 × the σ it reports: the NIS grows by 1.6² = 2.56.
  CHECK(nisRun(100, 1.6, nullptr, 12) == Approx(2.56 * 3.0 * (1.0 - 7.0 / 450.0)).margin(0.2));
  // In the closed loop (the scale in use divides the information) the scale converges to it
  // and the NIS comes back to 3: after 100 trials, the mean of the last 200 fixes' samples.
  gnss::CovarianceScale<double> s;
  nisRun(100, 1.6, &s, 13);
  CHECK(s.scale() == Approx(2.56).epsilon(0.12));
  CHECK(s.samples() == 15000);
  CHECK(nisRun(20, 1.6, &s, 14) == Approx(3.0).epsilon(0.1));
  // The consistent receiver is left at the floor of 1 (its samples scatter about 1).
  gnss::CovarianceScale<double> c;
  nisRun(100, 1.0, &c, 15);
  CHECK(c.scale() < 1.25);
  CHECK(c.scale() >= 1.0);
}

TEMPLATE_TEST_CASE("covariance scale: a plain mean at first, the clamps, and bad samples ignored", "[gnss][bad_input]", float,
                   double) {
  using T = TestType;
  using S = gnss::CovarianceScale<T>;
  typename S::Options o;
  o.time_constant = T(4);
  o.min_scale = T(1);
  o.max_scale = T(10);
  S s(o);
  CHECK(s.scale() == T(1));
  // samples k · NIS / m with k = 1: 6/3 = 2, then (k = 2) 2 · 12/3 = 8: the mean of 2 and 8.
  CHECK(s.add(T(6), 3));
  CHECK(s.scale() == Approx(2.0));
  CHECK(s.add(T(12), 3));
  CHECK(s.scale() == Approx(5.0));
  CHECK(s.add(T(3 * 5), 3));  // sample 5 · 5 = 25: mean of three, 35/3
  CHECK(s.scale() == Approx(10.0));  // clamped at max_scale
  // From the 4th sample on, α = 1/4.
  CHECK(s.add(T(0), 3));  // sample 0: 10 - 10/4
  CHECK(s.scale() == Approx(7.5));
  for (int i = 0; i < 50; ++i) s.add(T(0), 3);
  CHECK(s.scale() == T(1));  // clamped at min_scale
  const long n = s.samples();
  const T nan = std::numeric_limits<T>::quiet_NaN();
  CHECK_FALSE(s.add(nan, 3));
  CHECK_FALSE(s.add(std::numeric_limits<T>::infinity(), 3));
  CHECK_FALSE(s.add(T(-1), 3));
  CHECK_FALSE(s.add(T(3), 0));
  CHECK(s.samples() == n);
  CHECK(s.scale() == T(1));
  // Clamps given the wrong way round: the range is the one value min_scale.
  typename S::Options w;
  w.min_scale = T(2);
  w.max_scale = T(1);
  S one(w);
  CHECK(one.scale() == T(2));
  CHECK(one.add(T(300), 3));
  CHECK(one.scale() == T(2));
}

TEMPLATE_TEST_CASE("correction filter: the NIS of a term not folded in is NaN", "[gnss][bad_input]", float, double) {
  using T = TestType;
  gnss::RigidCorrectionFilter<T> f;
  f.reset(Vec3<T>::Zero(), Cov<T>::Identity() * T(0.01), 0);
  const std::vector<gnss::CorrectionTerm<T>> terms{
      {Vec3<T>::Ones(), Vec3<T>::Ones(), Mat3<T>::Identity(), T(0)},  // zero weight
      {Vec3<T>::Ones(), Vec3<T>(T(0.1), T(-0.2), T(0.3)), Mat3<T>::Identity() * T(4), T(1)},
  };
  T nis[2] = {T(-1), T(-1)};
  // The second's NIS by hand: innovation r (mean 0), S = H P Hᵀ + Σ_z.
  const Mat<T, 3, kDim> H = -gnss::RigidCorrectionFilter<T>::jacobian(Vec3<T>::Ones(), Vec3<T>::Zero(), SO3<T>());
  const Mat3<T> S = H * f.covariance() * H.transpose() + Mat3<T>::Identity() * T(0.25);
  const Vec3<T> r = terms[1].r_A;
  const T expected = r.dot(S.ldlt().solve(r));
  CHECK(f.absorb(terms, SO3<T>(), nis) == 1);
  CHECK(std::isnan(nis[0]));
  CHECK(nis[1] == Approx(expected).epsilon(1e-5));
}
