// The sparse Levenberg-Marquardt solver with Schur complement: recovery of synthetic stereo BA
// and a visual-inertial-like problem (float and double), step-for-step agreement with a dense
// normal-equation LM, robustness to gross outliers with Huber, every stopping rule, failure
// handling (never a NaN state), determinism, per-residual χ² and re-solving, bad input,
// marginal covariances against the dense inverse of JᵀJ.
#include <catch2/catch.hpp>

#include <cstring>
#include <memory>

#include "furrow/solver/levenberg_marquardt.hpp"
#include "furrow/solver/noise.hpp"
#include "numdiff.hpp"
#include "test_solver_functors.hpp"

using namespace furrow;
using namespace furrow::solver;
using namespace furrow::test;

namespace {

template <typename T>
struct StereoProblem {
  StereoScene<T> scene;
  Problem<T> problem;
  std::vector<BlockId> cams, pts;
  std::vector<ResidualId> res;
  StereoProblem(int n_cams, int n_pts, unsigned seed, double pose_noise, double point_noise, double pixel_noise,
                Loss<T> loss = Loss<T>(), double sigma_px = 1.0)
      : scene(n_cams, n_pts, seed, pose_noise, point_noise, pixel_noise) {
    for (auto& P : scene.poses) cams.push_back(problem.addPose(&P));
    for (auto& p : scene.points) pts.push_back(problem.addLandmark(&p));
    problem.setFixed(cams[0]);
    const Mat3<T> L = Gaussian<T, 3>::isotropic(T(sigma_px)).sqrtInformation();
    for (const auto& o : scene.obs) {
      StereoObs<T> f;
      f.meas = o.meas;
      res.push_back(problem.addResidual(f, {cams[o.cam], pts[o.pt]}, L, loss));
    }
  }
  double maxPoseError() const {
    double e = 0;
    for (std::size_t c = 0; c < scene.poses.size(); ++c)
      e = std::max(e, double(scene.poses[c].minus(scene.poses_true[c]).norm()));
    return e;
  }
  double maxPointError() const {
    double e = 0;
    for (std::size_t i = 0; i < scene.points.size(); ++i)
      e = std::max(e, double((scene.points[i] - scene.points_true[i]).norm()));
    return e;
  }
};

template <typename T>
Options tightOptions(int iters = 100) {
  Options o;
  o.max_iterations = iters;
  o.gradient_tolerance = std::is_same_v<T, float> ? 1e-6 : 1e-14;
  o.step_tolerance = std::is_same_v<T, float> ? 1e-7 : 1e-14;
  o.function_tolerance = std::is_same_v<T, float> ? 1e-9 : 1e-16;
  return o;
}

/// Visual-inertial-like problem: keyframes with pose, velocity and bias blocks linked by
/// between factors, position priors, a rotation block with a prior, and a few landmarks.
template <typename T>
struct ViProblem {
  static constexpr int K = 6;
  static constexpr T dt = T(0.1);
  std::vector<SE3<T>> P_true, P;
  std::vector<Vec3<T>> v_true, v, b_true, b, lm_true, lm;
  SO3<T> R_g_true, R_g;
  Problem<T> problem;
  std::vector<BlockId> pid, vid, bid, lid;
  BlockId gid = -1;
  ViProblem(unsigned seed, double noise) {
    std::mt19937 gen(seed);
    std::normal_distribution<double> nd(0.0, 1.0);
    for (int i = 0; i < K; ++i) {
      P_true.emplace_back(SO3<T>::exp(Vec3<T>(T(0.01 * i), T(-0.02 * i), T(0.05 * i))),
                          Vec3<T>(T(0.5 * i), T(0.1 * std::sin(double(i))), T(0.02 * i)));
      v_true.emplace_back(T(5 + 0.1 * i), T(std::cos(double(i))), T(0.1));
      b_true.emplace_back(T(0.05), T(-0.02), T(0.03));
    }
    for (int j = 0; j < 30; ++j) lm_true.emplace_back(T(2.5 * nd(gen) + 1.2), T(nd(gen)), T(7 + nd(gen)));
    R_g_true = SO3<T>::exp(Vec3<T>(T(0.1), T(-0.2), T(0.3)));
    auto pert = [&](double s) { return Vec3<T>(T(s * nd(gen)), T(s * nd(gen)), T(s * nd(gen))); };
    P = P_true, v = v_true, b = b_true, lm = lm_true, R_g = R_g_true;
    for (int i = 1; i < K; ++i) {
      Vec6<T> d;
      d << pert(0.03 * noise), pert(0.2 * noise);
      P[i] = P[i].plus(d);
    }
    for (int i = 0; i < K; ++i) v[i] += pert(0.3 * noise), b[i] += pert(0.02 * noise);
    for (auto& p : lm) p += pert(0.2 * noise);
    R_g = R_g.plus(pert(0.1 * noise));

    for (int i = 0; i < K; ++i) {
      pid.push_back(problem.addPose(&P[i]));
      vid.push_back(problem.addVector3(&v[i]));
      bid.push_back(problem.addVector3(&b[i]));
    }
    gid = problem.addRotation(&R_g);
    for (auto& p : lm) lid.push_back(problem.addLandmark(&p));
    problem.setFixed(pid[0]);
    const Mat3<T> I3 = Mat3<T>::Identity();
    for (int i = 0; i + 1 < K; ++i) {
      const int j = i + 1;
      RelativePose<T> rp;
      rp.dR = P_true[i].so3().inverse() * P_true[j].so3();
      rp.dt = P_true[i].so3().inverse() * Vec3<T>(P_true[j].translation() - P_true[i].translation());
      Vec6<T> sig;
      sig << T(0.01), T(0.01), T(0.01), T(0.05), T(0.05), T(0.05);
      problem.addResidual(rp, {pid[i], pid[j]}, Gaussian<T, 6>::fromSigmas(sig).sqrtInformation());
      PosVel<T> pv;
      pv.dt_s = dt;
      pv.dp = P_true[i].so3().inverse() *
              Vec3<T>(P_true[j].translation() - P_true[i].translation() - v_true[i] * dt);
      problem.addResidual(pv, {pid[i], vid[i], pid[j]}, Gaussian<T, 3>::isotropic(T(0.01)).sqrtInformation());
      AccelLike<T> al;
      al.dt_s = dt;
      al.a_m = (v_true[j] - v_true[i]) / dt + b_true[i];
      problem.addResidual(al, {vid[i], vid[j], bid[i]}, Gaussian<T, 3>::isotropic(T(0.1)).sqrtInformation());
      problem.addResidual(RandomWalk<T>{}, {bid[i], bid[j]}, Gaussian<T, 3>::isotropic(T(0.01)).sqrtInformation());
    }
    for (int i = 0; i < K; ++i) {
      PositionPrior<T> pp;
      pp.t_meas = P_true[i].translation();
      problem.addResidual(pp, {pid[i]}, (I3 / T(0.5)).eval());
    }
    RotationPrior<T> rpr;
    rpr.R_meas = R_g_true;
    problem.addResidual(rpr, {gid}, (I3 / T(0.01)).eval());
    StereoObs<T> proj;
    for (int j = 0; j < static_cast<int>(lm.size()); ++j)
      for (int i = 0; i < K; ++i) {
        const Vec3<T> pc = P_true[i].inverse() * lm_true[j];
        if (pc.z() < T(1)) continue;
        StereoObs<T> f;
        f.meas << proj.fx * pc.x() / pc.z() + proj.cx, proj.fy * pc.y() / pc.z() + proj.cy,
            proj.fx * (pc.x() - proj.b) / pc.z() + proj.cx;
        problem.addResidual(f, {pid[i], lid[j]}, I3, Loss<T>::huber(T(2)));
      }
  }
  double maxError() const {
    double e = 0;
    for (int i = 0; i < K; ++i) {
      e = std::max(e, double(P[i].minus(P_true[i]).norm()));
      e = std::max(e, double((v[i] - v_true[i]).norm()));
      e = std::max(e, double((b[i] - b_true[i]).norm()));
    }
    for (std::size_t j = 0; j < lm.size(); ++j) e = std::max(e, double((lm[j] - lm_true[j]).norm()));
    return std::max(e, double(R_g.minus(R_g_true).norm()));
  }
};

// Checks a functor's analytic Jacobians against central differences through each block's ⊕.
template <typename T, typename C>
void checkFunctor(const C& f, std::vector<std::vector<T>> params) {
  constexpr int R = C::kResidualDim;
  constexpr int N = static_cast<int>(C::kBlocks.size());
  auto eval = [&](std::vector<std::vector<T>>& ps, T* r, T** J) {
    const T* p[N];
    for (int k = 0; k < N; ++k) p[k] = ps[k].data();
    return f.evaluate(p, r, J);
  };
  Mat<T, R, 1> r0;
  std::array<Mat<T, R, 6>, N> Js;
  T* jp[N];
  for (int k = 0; k < N; ++k) jp[k] = Js[k].data();
  REQUIRE(eval(params, r0.data(), jp));
  for (int k = 0; k < N; ++k) {
    const Manifold m = C::kBlocks[k];
    const int d = tangentDim(m);
    Eigen::Map<Eigen::Matrix<T, R, Eigen::Dynamic>> Jk(Js[k].data(), R, d);
    auto g = [&](const Vec6<T>& delta) {
      auto ps = params;
      if (m == Manifold::kPose) SE3<T>::fromData(params[k].data()).plus(delta).toData(ps[k].data());
      else if (m == Manifold::kRotation) {
        const SO3<T> Rn = SO3<T>::fromData(params[k].data()).plus(delta.template head<3>());
        std::copy(Rn.data(), Rn.data() + 4, ps[k].data());
      } else
        for (int i = 0; i < 3; ++i) ps[k][i] += delta[i];
      Mat<T, R, 1> r;
      eval(ps, r.data(), nullptr);
      return r;
    };
    const auto Jn = numericJacobian<T, 6>(g);
    CHECK(relErr(Jk, Jn.leftCols(d)) < jacTol<T>());
  }
}

template <typename T>
std::vector<T> poseData(const SE3<T>& P) {
  std::vector<T> d(7);
  P.toData(d.data());
  return d;
}
template <typename T>
std::vector<T> vecData(const Vec3<T>& v) {
  return {v[0], v[1], v[2]};
}

}  // namespace

TEMPLATE_TEST_CASE("test functors have correct Jacobians", "[solver]", float, double) {
  using T = TestType;
  const SE3<T> A(SO3<T>::exp(Vec3<T>(T(0.1), T(-0.3), T(0.2))), Vec3<T>(T(0.3), T(-0.1), T(0.5)));
  const SE3<T> B(SO3<T>::exp(Vec3<T>(T(-0.2), T(0.1), T(0.4))), Vec3<T>(T(1.3), T(0.2), T(-0.4)));
  StereoObs<T> so;
  so.meas << T(300), T(250), T(280);
  checkFunctor<T>(so, {poseData(A), vecData(Vec3<T>(T(0.5), T(0.2), T(6.0)))});
  RelativePose<T> rp;
  rp.dR = SO3<T>::exp(Vec3<T>(T(0.05), T(0.1), T(-0.2)));
  rp.dt = Vec3<T>(T(1), T(0.1), T(0.2));
  checkFunctor<T>(rp, {poseData(A), poseData(B)});
  PosVel<T> pv;
  pv.dp = Vec3<T>(T(0.1), T(0.2), T(0.3));
  checkFunctor<T>(pv, {poseData(A), vecData(Vec3<T>(T(3), T(1), T(-1))), poseData(B)});
  PositionPrior<T> pp;
  pp.t_meas = Vec3<T>(T(0.1), T(0.2), T(0.3));
  checkFunctor<T>(pp, {poseData(A)});
  RotationPrior<T> rpr;
  rpr.R_meas = B.so3();
  std::vector<T> q(A.so3().data(), A.so3().data() + 4);
  checkFunctor<T>(rpr, {q});
}

TEMPLATE_TEST_CASE("stereo BA recovers poses and landmarks from a perturbed start", "[solver]", float, double) {
  using T = TestType;
  StereoProblem<T> sp(5, 80, 7u, 0.1, 0.3, 0.0);
  const SE3<T> first = sp.scene.poses[0];
  const double e0 = sp.maxPoseError();
  REQUIRE(e0 > 0.05);
  const Summary s = solve(sp.problem, tightOptions<T>());
  INFO(toString(s.status) << " iters " << s.iterations << " cost " << s.initial_cost << " -> " << s.final_cost);
  CHECK(isUsable(s.status));
  CHECK(s.status != Status::kMaxIterations);
  CHECK(s.final_cost < s.initial_cost * 1e-8);
  const double tol = std::is_same_v<T, float> ? 2e-3 : 1e-8;
  CHECK(sp.maxPoseError() < tol);
  CHECK(sp.maxPointError() < tol * 10);
  CHECK(sp.scene.poses[0].minus(first).norm() == T(0));  // fixed block untouched
  CHECK(s.num_landmarks == 80);
  CHECK(s.reduced_dim == 4 * 6);
  CHECK(s.excluded_residuals == 0);
  // the trace records every iteration; accepted costs never increase
  REQUIRE(static_cast<int>(s.trace.size()) == s.iterations);
  for (std::size_t i = 1; i < s.trace.size(); ++i) CHECK(s.trace[i].cost <= s.trace[i - 1].cost);
}

TEMPLATE_TEST_CASE("visual-inertial-like problem is recovered", "[solver]", float, double) {
  using T = TestType;
  ViProblem<T> vi(3u, 1.0);
  REQUIRE(vi.maxError() > 0.1);
  const Summary s = solve(vi.problem, tightOptions<T>());
  INFO(toString(s.status) << " iters " << s.iterations << " cost " << s.initial_cost << " -> " << s.final_cost);
  CHECK(isUsable(s.status));
  CHECK(s.status != Status::kMaxIterations);
  CHECK(vi.maxError() < (std::is_same_v<T, float> ? 5e-3 : 1e-7));
  CHECK(s.reduced_dim == 5 * 6 + 6 * 6 + 3);  // free poses, velocities + biases, rotation
  CHECK(s.num_landmarks == 30);
}

// A dense LM over the full tangent (no Schur), written independently from the solver with the
// same damping and acceptance rules, using the problem's dense Jacobian.
template <typename T>
struct DenseStep {
  double candidate_cost;
  double lambda;
  bool accepted;
};
template <typename T>
std::vector<DenseStep<T>> denseLM(Problem<T>& p, const Options& o, typename Problem<T>::VectorX& x) {
  using VX = typename Problem<T>::VectorX;
  using MX = typename Problem<T>::MatrixX;
  std::vector<DenseStep<T>> out;
  x = p.userState();
  VX r, xc;
  MX J;
  double F;
  REQUIRE(p.evaluate(x, &F, &r, &J));
  MX H = J.transpose() * J;
  VX g = J.transpose() * r;
  VX D = H.diagonal().cwiseMax(T(o.min_diagonal)).cwiseMin(T(o.max_diagonal));
  double lambda = o.initial_lambda, nu = 2;
  for (int it = 0; it < o.max_iterations; ++it) {
    MX A = H;
    A.diagonal() += T(lambda) * D;
    const VX d = A.llt().solve(-g);
    const double pred = 0.5 * (lambda * double(d.dot(D.cwiseProduct(d))) - double(g.dot(d)));
    p.plus(x, d, xc);
    double Fc = 0;
    const bool ok = p.evaluate(xc, &Fc, nullptr, nullptr);
    const double ratio = ok && pred > 0 ? (F - Fc) / pred : -1e300;
    const bool acc = ratio > o.min_gain_ratio;
    out.push_back({ok ? Fc : NAN, lambda, acc});
    if (acc) {
      x = xc;
      F = Fc;
      const double c = 2 * ratio - 1;
      lambda = std::max(o.min_lambda, lambda * std::max(1.0 / 3.0, 1.0 - c * c * c));
      nu = 2;
      REQUIRE(p.evaluate(x, &F, &r, &J));
      H = J.transpose() * J;
      g = J.transpose() * r;
      D = H.diagonal().cwiseMax(T(o.min_diagonal)).cwiseMin(T(o.max_diagonal));
    } else {
      lambda *= nu;
      nu *= 2;
    }
  }
  return out;
}

TEMPLATE_TEST_CASE("Schur LM matches a dense normal-equation LM step for step", "[solver]", float, double) {
  using T = TestType;
  // variant 0: stereo BA with Huber on noisy data (float and double); variant 1: the VI-like
  // problem, in double only and for its first 5 iterations: its noise-free measurements drive
  // the cost to the rounding floor after that, and its information spans 1..1e4, so in float
  // rounding (not the algorithm) decides accept/reject after a couple of steps.
  const int n_variants = std::is_same_v<T, double> ? 2 : 1;
  for (int variant = 0; variant < n_variants; ++variant) {
    std::unique_ptr<StereoProblem<T>> sp;
    std::unique_ptr<ViProblem<T>> vi;
    Problem<T>* p;
    if (variant == 0) {
      sp = std::make_unique<StereoProblem<T>>(4, 25, 11u, 0.15, 0.4, 1.0, Loss<T>::huber(T(1.5)));
      p = &sp->problem;
    } else {
      vi = std::make_unique<ViProblem<T>>(5u, 2.0);
      p = &vi->problem;
    }
    Options o;
    o.max_iterations = variant == 0 ? 8 : 5;
    o.gradient_tolerance = o.step_tolerance = o.function_tolerance = 0;
    o.initial_lambda = variant == 0 ? 1e-4 : 1e-7;
    typename Problem<T>::VectorX x_dense;
    const auto ref = denseLM<T>(*p, o, x_dense);
    const Summary s = solve(*p, o);
    REQUIRE(s.iterations == o.max_iterations);
    const double tol = std::is_same_v<T, float> ? 2e-3 : 1e-9;
    for (int i = 0; i < o.max_iterations; ++i) {
      INFO("variant " << variant << " iteration " << i);
      CHECK(s.trace[i].accepted == ref[i].accepted);
      CHECK(std::abs(s.trace[i].lambda - ref[i].lambda) <= tol * ref[i].lambda);
      CHECK(std::abs(s.trace[i].candidate_cost - ref[i].candidate_cost) <=
            tol * std::max(1.0, std::abs(ref[i].candidate_cost)));
    }
    // final state equal: compare the ambient state written back with the dense one
    const auto x = p->userState();
    CHECK(relErr(x, x_dense) < (std::is_same_v<T, float> ? 1e-3 : 1e-8));
  }
}

// Columns of block b in the tangent ordering of Problem::plus / evaluate, found by probing.
template <typename T>
std::vector<int> tangentColumns(Problem<T>& p, BlockId b) {
  const auto x = p.userState();
  int off = 0;
  for (BlockId i = 0; i < b; ++i) off += ambientDim(p.manifold(i));
  const int ad = ambientDim(p.manifold(b)), n = p.tangentDim();
  std::vector<int> cols;
  typename Problem<T>::VectorX d, out;
  for (int k = 0; k < n; ++k) {
    d.setZero(n);
    d[k] = T(1e-2);
    p.plus(x, d, out);
    // (x ⊕ 0 may differ from x in the last bits of a quaternion: a threshold, not > 0)
    if ((out.segment(off, ad) - x.segment(off, ad)).norm() > T(1e-4)) cols.push_back(k);
  }
  return cols;
}

// Σ_b from the dense Gauss-Newton matrix (JᵀJ)⁻¹ at the problem's current state, in double.
template <typename T>
Eigen::MatrixXd denseMarginal(Problem<T>& p, BlockId b) {
  typename Problem<T>::MatrixX J;
  REQUIRE(p.evaluate(p.userState(), nullptr, nullptr, &J));
  const Eigen::MatrixXd Jd = J.template cast<double>();
  const Eigen::MatrixXd Sigma = (Jd.transpose() * Jd).inverse();
  const std::vector<int> c = tangentColumns(p, b);
  REQUIRE(c.size() == static_cast<std::size_t>(tangentDim(p.manifold(b))));
  Eigen::MatrixXd out(c.size(), c.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    for (std::size_t j = 0; j < c.size(); ++j) out(i, j) = Sigma(c[i], c[j]);
  return out;
}

TEMPLATE_TEST_CASE("marginal covariances are the blocks of the inverse Gauss-Newton matrix", "[solver]", float,
                   double) {
  using T = TestType;
  using MatrixX = typename LevenbergMarquardt<T>::MatrixX;
  const double tol = std::is_same_v<T, float> ? 2e-3 : 1e-8;
  auto check = [&](Problem<T>& p, LevenbergMarquardt<T>& lm, const std::vector<BlockId>& blocks) {
    std::vector<MatrixX> cov;
    REQUIRE(lm.marginalCovariances(p, blocks, cov));
    REQUIRE(cov.size() == blocks.size());
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      const Eigen::MatrixXd ref = denseMarginal(p, blocks[k]);
      const Eigen::MatrixXd got = cov[k].template cast<double>();
      INFO("block " << blocks[k] << "\n" << got << "\nref\n" << ref);
      CHECK((got - ref).norm() <= tol * ref.norm());
      CHECK((got - got.transpose()).norm() <= tol * ref.norm());
    }
  };
  SECTION("stereo BA with Huber, converged and stopped at the iteration limit after an accepted step") {
    for (int max_it : {50, 2}) {
      StereoProblem<T> sp(4, 25, 11u, 0.15, 0.4, 1.0, Loss<T>::huber(T(1.5)));
      Options o;
      o.max_iterations = max_it;
      if (max_it == 2) o.gradient_tolerance = o.step_tolerance = o.function_tolerance = 0;
      LevenbergMarquardt<T> lm(o);
      const Summary s = lm.solve(sp.problem);
      INFO("max_iterations " << max_it << " status " << toString(s.status));
      REQUIRE(isUsable(s.status));
      if (max_it == 2) REQUIRE((s.status == Status::kMaxIterations && s.trace.back().accepted));
      check(sp.problem, lm, {sp.cams[1], sp.cams[3]});
      // fixed blocks and landmarks have no marginal here
      std::vector<MatrixX> cov;
      CHECK_FALSE(lm.marginalCovariances(sp.problem, {sp.cams[0]}, cov));
      CHECK_FALSE(lm.marginalCovariances(sp.problem, {sp.cams[1], sp.pts[0]}, cov));
      CHECK(cov.empty());
    }
  }
  SECTION("visual-inertial-like problem: poses, vectors and a rotation") {
    ViProblem<T> vi(5u, 2.0);
    LevenbergMarquardt<T> lm;
    REQUIRE(isUsable(lm.solve(vi.problem).status));
    check(vi.problem, lm, {vi.pid[2], vi.vid[3], vi.bid[1], vi.gid, vi.pid.back()});
  }
  SECTION("no solve, or another problem than the one solved: no marginal") {
    StereoProblem<T> sp(3, 10, 3u, 0.1, 0.2, 1.0), other(5, 30, 4u, 0.1, 0.2, 1.0);
    LevenbergMarquardt<T> lm;
    std::vector<MatrixX> cov;
    CHECK_FALSE(lm.marginalCovariances(sp.problem, {sp.cams[1]}, cov));
    REQUIRE(isUsable(lm.solve(sp.problem).status));
    CHECK(lm.marginalCovariances(sp.problem, {sp.cams[1]}, cov));
    CHECK_FALSE(lm.marginalCovariances(other.problem, {other.cams[4]}, cov));
    CHECK(cov.empty());
  }
}

TEST_CASE("Huber keeps 20% gross outliers from moving the solution", "[solver]") {
  using T = double;
  const double sigma = 0.5;
  // Build the corrupted measurements once, then one problem per loss on the same data.
  StereoScene<T> scene(6, 120, 21u, 0.05, 0.2, sigma);
  std::mt19937 gen(99u);
  std::uniform_real_distribution<double> mag(15.0, 60.0), ang(0.0, 2 * M_PI);
  std::vector<bool> outlier(scene.obs.size(), false);
  for (std::size_t k = 0; k < scene.obs.size(); k += 5) {
    const double m = mag(gen), a = ang(gen);
    scene.obs[k].meas += Vec3<T>(m * std::cos(a), m * std::sin(a), m * std::cos(a));
    outlier[k] = true;
  }
  auto run = [&](Loss<T> loss, std::vector<ResidualId>* ids, std::vector<SE3<T>>& poses, std::vector<Vec3<T>>& pts,
                 Problem<T>& problem) {
    poses = scene.poses, pts = scene.points;
    std::vector<BlockId> c, p;
    for (auto& P : poses) c.push_back(problem.addPose(&P));
    for (auto& x : pts) p.push_back(problem.addLandmark(&x));
    problem.setFixed(c[0]);
    for (const auto& o : scene.obs) {
      StereoObs<T> f;
      f.meas = o.meas;
      const auto id = problem.addResidual(f, {c[o.cam], p[o.pt]}, Gaussian<T, 3>::isotropic(sigma).sqrtInformation(), loss);
      if (ids) ids->push_back(id);
    }
    return solve(problem, tightOptions<T>(200));
  };
  auto poseErr = [&](const std::vector<SE3<T>>& poses) {
    double e = 0;
    for (std::size_t i = 0; i < poses.size(); ++i) e = std::max(e, double(poses[i].minus(scene.poses_true[i]).norm()));
    return e;
  };
  std::vector<SE3<T>> P_l2, P_h, P_clean;
  std::vector<Vec3<T>> X_l2, X_h, X_clean;
  Problem<T> prob_l2, prob_h;
  const Summary s_l2 = run(Loss<T>(), nullptr, P_l2, X_l2, prob_l2);
  std::vector<ResidualId> ids;
  const Summary s_h = run(Loss<T>::huber(1.345), &ids, P_h, X_h, prob_h);
  CHECK(isUsable(s_l2.status));
  CHECK(isUsable(s_h.status));
  const double e_l2 = poseErr(P_l2), e_h = poseErr(P_h);
  INFO("pose error: least squares " << e_l2 << ", Huber " << e_h);
  // Stated bound: with Huber the pose error (‖T ⊖ T_true‖ over the cameras) stays below 5 cm,
  // about twice the noise floor of this scene (0.5 px on a 0.2 m baseline at ~6 m depth:
  // ~2.5 cm with the outliers removed, below); least squares is pulled beyond 10 cm.
  CHECK(e_h < 0.05);
  CHECK(e_l2 > 0.10);

  // Outlier rejection: χ² at the final state flags the corrupted observations; deactivating
  // them and re-solving with least squares gives an even better solution.
  const double chi2_thresh = 7.815;  // 95 % of χ²(3)
  int flagged = 0, correct_flags = 0;
  for (std::size_t k = 0; k < ids.size(); ++k) {
    double c2;
    REQUIRE(prob_h.chi2(ids[k], c2));
    if (c2 > chi2_thresh) {
      ++flagged;
      correct_flags += outlier[k];
      prob_h.setActive(ids[k], false);
    }
  }
  const int n_out = static_cast<int>(std::count(outlier.begin(), outlier.end(), true));
  CHECK(correct_flags == n_out);             // every outlier flagged
  CHECK(flagged <= n_out + static_cast<int>(ids.size()) / 10);  // few inliers flagged
  const Summary s_re = solve(prob_h, tightOptions<T>(200));
  CHECK(isUsable(s_re.status));
  CHECK(poseErr(P_h) < 0.05);
  CHECK(s_re.final_cost < s_h.final_cost);
  // removed residuals stay out
  prob_h.removeResidual(ids[0]);
  CHECK_THROWS_AS(prob_h.setActive(ids[0], true), InvalidInput);
}

TEST_CASE("every stopping rule is reached", "[solver]") {
  using T = double;
  auto fresh = [] { return std::make_unique<StereoProblem<T>>(4, 30, 5u, 0.1, 0.3, 0.5); };
  {
    auto sp = fresh();
    Options o = tightOptions<T>();
    o.gradient_tolerance = 1e-6;
    const Summary s = solve(sp->problem, o);
    CHECK(s.status == Status::kGradientTolerance);
    // at the optimum a second solve stops at once on the gradient
    o.gradient_tolerance = 1e-3;
    const Summary s2 = solve(sp->problem, o);
    CHECK(s2.status == Status::kGradientTolerance);
    CHECK(s2.iterations == 0);
  }
  {
    auto sp = fresh();
    Options o = tightOptions<T>();
    o.step_tolerance = 1e3;  // any step is "small"
    const Summary s = solve(sp->problem, o);
    CHECK(s.status == Status::kStepTolerance);
    CHECK(s.iterations == 1);
    CHECK(s.accepted_steps == 0);
    CHECK(s.final_cost == s.initial_cost);
  }
  {
    auto sp = fresh();
    Options o = tightOptions<T>();
    o.function_tolerance = 0.5;  // stop once the relative decrease is below 50 %
    const Summary s = solve(sp->problem, o);
    CHECK(s.status == Status::kFunctionTolerance);
    const auto& last = s.trace.back();
    CHECK(last.accepted);
    const double prev = s.trace.size() > 1 ? s.trace[s.trace.size() - 2].cost : s.initial_cost;
    CHECK((prev - last.cost) <= 0.5 * prev);
  }
  {
    auto sp = fresh();
    Options o = tightOptions<T>();
    o.max_iterations = 2;
    const Summary s = solve(sp->problem, o);
    CHECK(s.status == Status::kMaxIterations);
    CHECK(s.iterations == 2);
  }
  {
    auto sp = fresh();
    Options o = tightOptions<T>();
    o.max_time_s = 0.0;
    const Summary s = solve(sp->problem, o);
    CHECK(s.status == Status::kTimeBudget);
    CHECK(s.iterations == 0);
  }
  {
    auto sp = fresh();
    std::atomic<bool> stop{false};
    Options o = tightOptions<T>();
    o.interrupt = &stop;
    LevenbergMarquardt<T> lm(o);
    lm.callback = [&](const IterationRecord& r) {
      if (r.iteration == 2) stop = true;  // e.g. a new keyframe arrived
    };
    const Summary s = lm.solve(sp->problem);
    CHECK(s.status == Status::kInterrupted);
    CHECK(s.iterations == 2);
    CHECK(s.final_cost < s.initial_cost);
  }
  {
    // Linear solver failure: a landmark with no residual and damping switched off leaves a
    // singular 3x3 block.
    auto sp = fresh();
    Vec3<T> lonely(1, 2, 3);
    sp->problem.addLandmark(&lonely);
    Options o = tightOptions<T>();
    o.min_diagonal = 0;
    const Summary s = solve(sp->problem, o);
    CHECK(s.status == Status::kLinearSolverFailure);
    CHECK(s.iterations == o.max_linear_failures);
    CHECK_FALSE(isUsable(s.status));
    CHECK(lonely == Vec3<T>(1, 2, 3));
    CHECK(s.final_cost == s.initial_cost);
  }
  {
    // Damping limit: a residual that cannot be evaluated anywhere but at the start.
    Problem<T> p;
    Vec3<T> x(0, 0, 0);
    const BlockId b = p.addVector3(&x);
    VecPrior<T> f;
    f.x_meas = Vec3<T>(1, 0, 0);
    f.fail_above = T(0);  // every candidate with x[0] > 0 fails
    p.addResidual(f, {b}, Mat3<T>::Identity());
    Options o = tightOptions<T>(1000);
    o.max_lambda = 1e6;
    const Summary s = solve(p, o);
    CHECK(s.status == Status::kDampingLimit);
    CHECK(s.accepted_steps == 0);
    CHECK(x == Vec3<T>(0, 0, 0));
  }
}

TEST_CASE("failures never leave a NaN state", "[solver]") {
  using T = double;
  {
    // NaN residuals beyond x[0] > 0.5: those candidates are rejected, the solve shortens the
    // step and converges to the best point it can reach, never to NaN.
    Problem<T> p;
    Vec3<T> x(0, 0, 0);
    const BlockId b = p.addVector3(&x);
    VecPrior<T> f;
    f.x_meas = Vec3<T>(1, 1, 1);
    f.nan_above = T(0.5);
    p.addResidual(f, {b}, Mat3<T>::Identity());
    Options o = tightOptions<T>(60);
    const Summary s = solve(p, o);
    INFO(toString(s.status));
    CHECK(x.allFinite());
    CHECK(std::isfinite(s.final_cost));
    CHECK(x[0] <= 0.5);
    CHECK(s.final_cost < s.initial_cost);
    bool saw_nan_candidate = false;
    for (const auto& r : s.trace) saw_nan_candidate |= std::isnan(r.candidate_cost);
    CHECK(saw_nan_candidate);
  }
  {
    // NaN Jacobian after an accepted step: kNonFinite, the accepted (finite) state is kept.
    Problem<T> p;
    Vec3<T> x(0, 0, 0);
    const BlockId b = p.addVector3(&x);
    VecPrior<T> f;
    f.x_meas = Vec3<T>(1, 1, 1);
    f.nan_jacobian_above = T(0.5);
    p.addResidual(f, {b}, Mat3<T>::Identity());
    const Summary s = solve(p, tightOptions<T>());
    CHECK(s.status == Status::kNonFinite);
    CHECK_FALSE(isUsable(s.status));
    CHECK(x.allFinite());
    CHECK(x[0] > 0.5);  // the accepted step was kept
    CHECK(s.final_cost < s.initial_cost);
  }
  {
    // A non-finite initial value is refused, the user's memory untouched.
    StereoProblem<T> sp(3, 10, 1u, 0.1, 0.1, 0.0);
    sp.scene.points[3].x() = std::numeric_limits<T>::quiet_NaN();
    const SE3<T> before = sp.scene.poses[1];
    const Summary s = solve(sp.problem);
    CHECK(s.status == Status::kInvalidInitialState);
    CHECK(sp.scene.poses[1].minus(before).norm() == 0.0);
  }
  {
    // Residuals failing at the start (point behind a camera) are left out and counted.
    StereoProblem<T> sp(4, 30, 2u, 0.05, 0.1, 0.0);
    Vec3<T> behind(0, 0, -5);
    const BlockId bb = sp.problem.addLandmark(&behind);
    StereoObs<T> f;
    f.meas = Vec3<T>(320, 240, 300);
    sp.problem.addResidual(f, {sp.cams[1], bb}, Mat3<T>::Identity());
    sp.problem.addResidual(f, {sp.cams[2], bb}, Mat3<T>::Identity());
    const Summary s = solve(sp.problem, tightOptions<T>());
    CHECK(s.excluded_residuals == 2);
    CHECK(isUsable(s.status));
    CHECK(sp.maxPoseError() < 1e-8);
    CHECK(behind == Vec3<T>(0, 0, -5));
  }
}

TEST_CASE("solves are deterministic (bit-identical)", "[solver]") {
  using T = double;
  auto run = [] {
    auto vi = std::make_unique<ViProblem<T>>(8u, 1.5);
    Options o;
    o.max_iterations = 15;
    const Summary s = solve(vi->problem, o);
    return std::make_pair(std::move(vi), s);
  };
  auto [a, sa] = run();
  auto [b, sb] = run();
  CHECK(std::memcmp(&sa.final_cost, &sb.final_cost, sizeof(double)) == 0);
  REQUIRE(sa.trace.size() == sb.trace.size());
  for (std::size_t i = 0; i < sa.trace.size(); ++i)
    CHECK(std::memcmp(&sa.trace[i].candidate_cost, &sb.trace[i].candidate_cost, sizeof(double)) == 0);
  for (int i = 0; i < ViProblem<T>::K; ++i) {
    std::array<T, 7> da, db;
    a->P[i].toData(da.data());
    b->P[i].toData(db.data());
    CHECK(std::memcmp(da.data(), db.data(), sizeof(da)) == 0);
    CHECK(std::memcmp(a->v[i].data(), b->v[i].data(), 3 * sizeof(T)) == 0);
    CHECK(std::memcmp(a->b[i].data(), b->b[i].data(), 3 * sizeof(T)) == 0);
  }
  for (std::size_t j = 0; j < a->lm.size(); ++j) CHECK(std::memcmp(a->lm[j].data(), b->lm[j].data(), 3 * sizeof(T)) == 0);
}

TEST_CASE("bad problem input is rejected clearly", "[solver]") {
  using T = double;
  Problem<T> p;
  SE3<T> P;
  Vec3<T> a(1, 2, 3), c(0, 0, 5), d(0, 0, 6);
  SO3<T> R;
  CHECK_THROWS_AS(p.addPose(nullptr), InvalidInput);
  const BlockId bp = p.addPose(&P);
  CHECK_THROWS_AS(p.addPose(&P), InvalidInput);  // same memory twice
  const BlockId ba = p.addVector3(&a);
  const BlockId bc = p.addLandmark(&c);
  const BlockId bd = p.addLandmark(&d);
  const BlockId br = p.addRotation(&R);
  StereoObs<T> f;
  f.meas = Vec3<T>(320, 240, 300);
  const Mat3<T> I = Mat3<T>::Identity();
  CHECK_THROWS_AS(p.addResidual(f, {ba, bc}, I), InvalidInput);  // a Vec3 where a pose is expected
  CHECK_THROWS_AS(p.addResidual(f, {br, bc}, I), InvalidInput);
  CHECK_THROWS_AS(p.addResidual(f, {bp, 99}, I), InvalidInput);  // unknown block
  Mat3<T> bad = I;
  bad(1, 1) = std::numeric_limits<T>::infinity();
  CHECK_THROWS_AS(p.addResidual(f, {bp, bc}, bad), InvalidInput);
  CHECK_THROWS_AS(p.addResidual(RandomWalk<T>{}, {bc, bd}, I), InvalidInput);  // two landmarks
  CHECK_THROWS_AS(p.addResidual(RandomWalk<T>{}, {ba, ba}, I), InvalidInput);  // a block twice
  CHECK_THROWS_AS(p.setFixed(-1), InvalidInput);
  CHECK_THROWS_AS(p.setActive(ResidualId{0, 0}, false), InvalidInput);  // no residual yet
  const ResidualId id = p.addResidual(f, {bp, bc}, I);
  CHECK(p.isActive(id));
  double c2 = 0;
  CHECK(p.chi2(id, c2));
  // point on the optical axis at 5 m: predicted (320, 240, 320 - 400·0.2/5 = 304), so r = (0, 0, 4)
  CHECK(c2 == Approx(16.0).epsilon(1e-12));
  CHECK_THROWS_AS(p.chi2(ResidualId{0, 5}, c2), InvalidInput);
}
