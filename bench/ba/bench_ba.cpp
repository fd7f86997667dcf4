// furrow-bench-ba: the local bundle adjustment of GNSS-stereo-inertial SLAM (Cremona et al.,
// JFR 2023; ORB-SLAM3's local inertial BA), solved by furrow's Schur Levenberg-Marquardt and
// by Ceres 2.1 on exactly the same problem.
//
// Problem (synthetic, deterministic seed): 10 optimised keyframes (pose, velocity, gyro bias,
// accel bias: 15 dof each) after 2 fixed keyframes; L landmarks with about 10 stereo
// observations each (pixel noise 0.7 px, Huber at √7.815 = 2.8 σ, ORB-SLAM3's stereo threshold
// from the 95 % quantile of χ²(3)); inertial factors from
// preintegrating synthetic 200 Hz IMU plus bias random walks between consecutive keyframes;
// 10 GNSS position factors. Perturbed initial values. furrow also solves the problem without the
// GNSS factors, for their cost (the issue asks for within 10 %).
//
// Both sides use the same furrow functors (residuals/*.hpp) and the same square-root
// informations and loss. Ceres side: a CostFunction per residual that calls the furrow functor,
// whitens with the same L, and returns ambient Jacobians. For a pose block (ambient
// [qx qy qz qw tx ty tz], 7) the Ceres Manifold `FurrowPoseManifold` has Plus = furrow's ⊕
// (R Exp(δφ), t + R δt) and PlusJacobian P (7x6) = [[½(w I + [v]×); -½ vᵀ], 0; 0, R], the
// exact derivative of that ⊕ at δ = 0. The functor gives the tangent Jacobian J_t = d r/dδ;
// the wrapper returns the ambient Jacobian J_a = J_t P⁺ with P⁺ = [[4 P_qᵀ, 0], [0, Rᵀ]] the
// left inverse of P (P_qᵀ P_q = ¼ I for a unit quaternion, so P_q⁺ = 4 P_qᵀ), so Ceres's J_a P = J_t exactly (up
// to rounding). The loss is Ceres's HuberLoss(a), the same ρ as furrow's Loss::huber(a).
//
// Solver settings on both sides: Levenberg-Marquardt, 10 iterations (accepted + rejected),
// tolerances 0, initial λ = 1e-4 (Ceres: initial_trust_region_radius 1e4), D = diag(JᵀJ)
// clamped to [1e-6, 1e32], min_relative_decrease 1e-3, one thread. Ceres's Jacobi column
// scaling is switched off (jacobi_scaling = false), because it changes the effective damping
// only where the D clamp is active and furrow does not scale columns; with it both solve the
// same damped systems. Landmarks are Ceres's elimination group 0.
//
// Usage: furrow-bench-ba [--json] [--reps N] [--sizes 1000,2000,3000] [--furrow-only]
// (--furrow-only: skip the Ceres runs, for profiling furrow alone)
//
// Timing: thread CPU time (CLOCK_THREAD_CPUTIME_ID; the benchmark is single-threaded and the
// machine may be shared, where wall time would mostly measure preemption), the minimum over N
// repetitions (default 5). "total" = building the problem (blocks, residuals; the functors are
// constructed once beforehand and copied in by both) + solving. "iter" = the time between the
// end of iteration 1 and the end of iteration 10, divided by 9 (each side's iteration callback;
// the window holds the same work on both: 9 damped solves, candidate evaluations and
// re-linearisations).

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "furrow/imu/preintegration.hpp"
#include "furrow/residuals/bias_random_walk.hpp"
#include "furrow/residuals/gnss_position.hpp"
#include "furrow/residuals/inertial.hpp"
#include "furrow/residuals/reprojection.hpp"
#include "furrow/solver/levenberg_marquardt.hpp"
#include "furrow/solver/noise.hpp"

using namespace furrow;
using T = double;

namespace {

constexpr int kFixedKf = 2;
constexpr int kFreeKf = 10;
constexpr int kKf = kFixedKf + kFreeKf;
constexpr double kKfDt = 0.5;        // s between keyframes
constexpr double kImuRate = 200.0;   // Hz
constexpr double kPixelSigma = 0.7;  // px
const double kHuber = std::sqrt(7.815);  // [σ] 95 % quantile of χ²(3)
constexpr double kGnssSigma = 0.03;  // m
constexpr int kObsPerLandmark = 10;

/// Thread CPU time [s].
double cpuNow() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
double perIteration(const std::vector<double>& ends) {
  return ends.size() >= 2 ? (ends.back() - ends.front()) / double(ends.size() - 1) : 0.0;
}

// ---- synthetic trajectory -------------------------------------------------------------------
struct Truth {
  static Vec3<T> pos(double t) { return {2.0 * t, 1.5 * std::sin(0.4 * t), 0.2 * std::sin(0.9 * t)}; }
  static Vec3<T> vel(double t) { return {2.0, 0.6 * std::cos(0.4 * t), 0.18 * std::cos(0.9 * t)}; }
  static Vec3<T> acc(double t) { return {0.0, -0.24 * std::sin(0.4 * t), -0.162 * std::sin(0.9 * t)}; }
  // yaw ψ, small roll φ: R = Rz(ψ) Rx(φ)
  static double yaw(double t) { return 0.3 * std::sin(0.4 * t); }
  static double yawRate(double t) { return 0.12 * std::cos(0.4 * t); }
  static double roll(double t) { return 0.05 * std::sin(1.1 * t); }
  static double rollRate(double t) { return 0.055 * std::cos(1.1 * t); }
  static SO3<T> rot(double t) {
    return SO3<T>::exp(Vec3<T>(0, 0, yaw(t))) * SO3<T>::exp(Vec3<T>(roll(t), 0, 0));
  }
  // body angular rate of R = Rz(ψ) Rx(φ): ω_B = Rx(φ)ᵀ [0 0 ψ̇] + [φ̇ 0 0]
  static Vec3<T> omega(double t) {
    return SO3<T>::exp(Vec3<T>(roll(t), 0, 0)).inverse() * Vec3<T>(0, 0, yawRate(t)) + Vec3<T>(rollRate(t), 0, 0);
  }
};

struct Scene {
  // Keyframe states (initial values, perturbed for the free ones) and truth.
  std::vector<SE3<T>> pose;
  std::vector<Vec3<T>> vel, bg, ba;
  std::vector<Vec3<T>> lm;
  // Functors and their whitening.
  std::vector<residuals::StereoReprojection<T>> vis;
  std::vector<std::pair<int, int>> vis_kf_lm;
  std::vector<residuals::InertialResidual<T>> imu;
  std::vector<residuals::BiasRandomWalkResidual<T>> rw;
  std::vector<residuals::GnssPosition<T>> gnss;
  std::vector<int> gnss_kf;
  Mat3<T> L_vis, L_gnss;
};

Scene makeScene(int n_landmarks, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  const camera::StereoPinhole<T> cam(450.0, 450.0, 376.0, 240.0, 0.12, 752, 480);
  // camera z = body x (forward), camera x = -body y, camera y = -body z
  Mat3<T> R_B_C;
  R_B_C << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const SE3<T> T_B_C(SO3<T>::fromMatrix(R_B_C), Vec3<T>(0.1, 0.0, 0.3));
  const Vec3<T> bg_true(0.002, -0.001, 0.0015), ba_true(0.05, -0.03, 0.02);
  const Vec3<T> g = imu::defaultGravity<T>();
  Scene s;
  std::vector<SE3<T>> pose_true;
  std::vector<Vec3<T>> vel_true;
  for (int k = 0; k < kKf; ++k) {
    const double t = k * kKfDt;
    pose_true.emplace_back(Truth::rot(t), Truth::pos(t));
    vel_true.push_back(Truth::vel(t));
  }
  // IMU samples over the whole span.
  const imu::ImuNoise<T> noise{T(1.7e-4), T(2.0e-3), T(1.9e-5), T(3.0e-3)};
  std::vector<imu::ImuSample<T>> samples;
  const int n_samples = static_cast<int>((kKf - 1) * kKfDt * kImuRate) + 1;
  for (int i = 0; i < n_samples; ++i) {
    const double t = i / kImuRate;
    imu::ImuSample<T> m;
    m.t_ns = static_cast<TimeNs>(std::llround(t * 1e9));
    m.gyro = Truth::omega(t) + bg_true;
    m.accel = Truth::rot(t).inverse() * Vec3<T>(Truth::acc(t) - g) + ba_true;
    samples.push_back(m);
  }
  for (int k = 0; k + 1 < kKf; ++k) {
    const TimeNs t0 = static_cast<TimeNs>(std::llround(k * kKfDt * 1e9));
    const TimeNs t1 = static_cast<TimeNs>(std::llround((k + 1) * kKfDt * 1e9));
    const auto pre = imu::ImuPreintegration<T>::fromSamples(samples, t0, t1, noise, bg_true, ba_true);
    s.imu.emplace_back(pre, g);
    s.rw.emplace_back(pre);
  }
  // Landmarks ahead of the trajectory; each observed by kObsPerLandmark random keyframes.
  s.L_vis = solver::Gaussian<T, 3>::isotropic(kPixelSigma).sqrtInformation();
  const SE3<T> T_C_B = T_B_C.inverse();
  while (static_cast<int>(s.lm.size()) < n_landmarks) {
    const Vec3<T> p(14.0 + 30.0 * ud(gen), 24.0 * (ud(gen) - 0.5), 8.0 * (ud(gen) - 0.5));
    std::vector<int> kfs(kKf);
    for (int k = 0; k < kKf; ++k) kfs[k] = k;
    std::shuffle(kfs.begin(), kfs.end(), gen);
    std::vector<std::pair<int, Vec3<T>>> obs;
    for (int k : kfs) {
      if (static_cast<int>(obs.size()) == kObsPerLandmark) break;
      const Vec3<T> pc = T_C_B * (pose_true[k].inverse() * p);
      if (pc.z() < 1.0) continue;
      const Vec3<T> uvr = cam.project(pc);
      if (uvr[0] < 0 || uvr[0] >= 752 || uvr[1] < 0 || uvr[1] >= 480 || uvr[2] < 0) continue;
      obs.emplace_back(k, uvr + kPixelSigma * Vec3<T>(nd(gen), nd(gen), nd(gen)));
    }
    if (static_cast<int>(obs.size()) < kObsPerLandmark) continue;
    const int j = static_cast<int>(s.lm.size());
    s.lm.push_back(p + 0.15 * Vec3<T>(nd(gen), nd(gen), nd(gen)));  // perturbed start
    std::sort(obs.begin(), obs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [k, m] : obs) {
      s.vis.emplace_back(cam, T_B_C, m);
      s.vis_kf_lm.emplace_back(k, j);
    }
  }
  // GNSS: one fix per optimised keyframe, antenna 1 m above the body, A0 rotated from W.
  const Vec3<T> t_B_A(0.0, 0.0, 1.0);
  const SO3<T> R_A0_W = SO3<T>::exp(Vec3<T>(0, 0, 0.7));
  s.L_gnss = solver::Gaussian<T, 3>::isotropic(kGnssSigma).sqrtInformation();
  const Vec3<T> p_W_A0 = pose_true[0] * t_B_A;
  for (int k = kFixedKf; k < kKf; ++k) {
    const Vec3<T> z = R_A0_W * Vec3<T>(pose_true[k] * t_B_A - p_W_A0) + kGnssSigma * Vec3<T>(nd(gen), nd(gen), nd(gen));
    s.gnss.emplace_back(z, t_B_A, pose_true[0], R_A0_W);
    s.gnss_kf.push_back(k);
  }
  // Initial values: truth for the fixed keyframes, perturbed for the free ones.
  for (int k = 0; k < kKf; ++k) {
    SE3<T> P = pose_true[k];
    Vec3<T> v = vel_true[k], b_g = bg_true, b_a = ba_true;
    if (k >= kFixedKf) {
      Vec6<T> d;
      d << 0.02 * Vec3<T>(nd(gen), nd(gen), nd(gen)), 0.15 * Vec3<T>(nd(gen), nd(gen), nd(gen));
      P = P.plus(d);
      v += 0.1 * Vec3<T>(nd(gen), nd(gen), nd(gen));
      b_g += 0.002 * Vec3<T>(nd(gen), nd(gen), nd(gen));
      b_a += 0.02 * Vec3<T>(nd(gen), nd(gen), nd(gen));
    }
    s.pose.push_back(P), s.vel.push_back(v), s.bg.push_back(b_g), s.ba.push_back(b_a);
  }
  return s;
}

// ---- furrow side ----------------------------------------------------------------------------
struct RunResult {
  double total_s = 0, iter_s = 0, cost = 0, initial_cost = 0;
  double build_s = 0;  ///< problem construction before the solver is called
  int iterations = 0;
  solver::Summary summary;
};

RunResult runFurrow(const Scene& sc, bool with_gnss = true) {
  // Working copies of the initial values (not timed).
  std::vector<SE3<T>> pose = sc.pose;
  std::vector<Vec3<T>> vel = sc.vel, bg = sc.bg, ba = sc.ba, lm = sc.lm;
  std::vector<double> ends;
  ends.reserve(64);
  const double t0 = cpuNow();
  solver::Problem<T> p;
  p.reserveBlocks(4 * kKf + static_cast<int>(lm.size()));
  p.reserveResiduals<residuals::StereoReprojection<T>>(static_cast<int>(sc.vis.size()));
  std::vector<solver::BlockId> ip(kKf), iv(kKf), ig(kKf), ia(kKf), il(lm.size());
  for (int k = 0; k < kKf; ++k) {
    ip[k] = p.addPose(&pose[k]);
    iv[k] = p.addVector3(&vel[k]);
    ig[k] = p.addVector3(&bg[k]);
    ia[k] = p.addVector3(&ba[k]);
    if (k < kFixedKf) p.setFixed(ip[k]), p.setFixed(iv[k]), p.setFixed(ig[k]), p.setFixed(ia[k]);
  }
  for (std::size_t j = 0; j < lm.size(); ++j) il[j] = p.addLandmark(&lm[j]);
  const auto huber = solver::Loss<T>::huber(kHuber);
  for (std::size_t i = 0; i < sc.vis.size(); ++i)
    p.addResidual(sc.vis[i], {ip[sc.vis_kf_lm[i].first], il[sc.vis_kf_lm[i].second]}, sc.L_vis, huber);
  for (int k = 0; k + 1 < kKf; ++k) {
    p.addResidual(sc.imu[k], {ip[k], iv[k], ig[k], ia[k], ip[k + 1], iv[k + 1]}, sc.imu[k].sqrtInformation());
    p.addResidual(sc.rw[k], {ig[k], ia[k], ig[k + 1], ia[k + 1]}, sc.rw[k].sqrtInformation());
  }
  if (with_gnss)
    for (std::size_t i = 0; i < sc.gnss.size(); ++i) p.addResidual(sc.gnss[i], {ip[sc.gnss_kf[i]]}, sc.L_gnss);
  const double t_built = cpuNow();
  solver::Options o;
  o.max_iterations = 10;
  o.gradient_tolerance = o.step_tolerance = o.function_tolerance = 0;
  solver::LevenbergMarquardt<T> lm_solver(o);
  lm_solver.callback = [&ends](const solver::IterationRecord&) { ends.push_back(cpuNow()); };
  RunResult r;
  r.summary = lm_solver.solve(p);
  const double t1 = cpuNow();
  r.build_s = t_built - t0;
  r.total_s = t1 - t0;
  r.iterations = r.summary.iterations;
  r.iter_s = perIteration(ends);
  r.cost = r.summary.final_cost;
  r.initial_cost = r.summary.initial_cost;
  return r;
}

// ---- Ceres side -----------------------------------------------------------------------------
/// Plus = furrow's pose ⊕; PlusJacobian its exact derivative at δ = 0 (see the file comment).
class FurrowPoseManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    SE3<T>::fromData(x).plus(Eigen::Map<const Vec6<T>>(delta)).toData(x_plus_delta);
    return true;
  }
  bool PlusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    J.block<4, 3>(0, 0) = quaternionBlock(x);
    J.block<3, 3>(4, 3) = SO3<T>::fromData(x).matrix();
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    Eigen::Map<Vec6<T>>{y_minus_x} = SE3<T>::fromData(y).minus(SE3<T>::fromData(x));
    return true;
  }
  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
    J = liftMatrix(x);
    return true;
  }
  /// d(q ⊗ Exp(δφ))/dδφ at 0, rows x y z w: [½(w I + [v]×); -½ vᵀ].
  static Eigen::Matrix<double, 4, 3> quaternionBlock(const double* q) {
    const Vec3<T> v(q[0], q[1], q[2]);
    const double w = q[3];
    Eigen::Matrix<double, 4, 3> P;
    P.topRows<3>() = 0.5 * (w * Mat3<T>::Identity() + SO3<T>::hat(v));
    P.row(3) = -0.5 * v.transpose();
    return P;
  }
  /// P⁺ (6x7), left inverse of PlusJacobian for a unit quaternion.
  static Eigen::Matrix<double, 6, 7> liftMatrix(const double* x) {
    Eigen::Matrix<double, 6, 7> M = Eigen::Matrix<double, 6, 7>::Zero();
    const SE3<T> P = SE3<T>::fromData(x);
    M.block<3, 4>(0, 0) = 4.0 * quaternionBlock(P.so3().data()).transpose();
    M.block<3, 3>(3, 4) = P.rotationMatrix().transpose();
    return M;
  }
};

/// Ceres CostFunction around a furrow cost functor, whitened by L, ambient Jacobians.
template <typename C>
class FurrowCost final : public ceres::CostFunction {
 public:
  static constexpr int R = C::kResidualDim;
  static constexpr int N = static_cast<int>(C::kBlocks.size());
  FurrowCost(const C& c, const Mat<T, R, R>& L) : c_(c), L_(L) {
    set_num_residuals(R);
    for (int k = 0; k < N; ++k) mutable_parameter_block_sizes()->push_back(solver::ambientDim(C::kBlocks[k]));
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    Mat<T, R, 1> r;
    std::array<Mat<T, R, 6>, N> Jt;
    T* jp[N];
    for (int k = 0; k < N; ++k) jp[k] = (jacobians && jacobians[k]) ? Jt[k].data() : nullptr;
    if (!c_.evaluate(parameters, r.data(), jacobians ? jp : nullptr)) return false;
    Eigen::Map<Mat<T, R, 1>>{residuals} = L_ * r;
    if (!jacobians) return true;
    for (int k = 0; k < N; ++k) {
      if (!jacobians[k]) continue;
      switch (C::kBlocks[k]) {
        case solver::Manifold::kPose: {
          Eigen::Map<Eigen::Matrix<double, R, 7, Eigen::RowMajor>> Ja(jacobians[k]);
          Ja = (L_ * Jt[k]) * FurrowPoseManifold::liftMatrix(parameters[k]);
          break;
        }
        case solver::Manifold::kEuclidean3: {
          Eigen::Map<Eigen::Matrix<double, R, 3, Eigen::RowMajor>> Ja(jacobians[k]);
          Ja = L_ * Jt[k].template leftCols<3>();
          break;
        }
        case solver::Manifold::kRotation: {
          Eigen::Map<Eigen::Matrix<double, R, 4, Eigen::RowMajor>> Ja(jacobians[k]);
          Ja = (L_ * Jt[k].template leftCols<3>()) * (4.0 * FurrowPoseManifold::quaternionBlock(parameters[k]).transpose());
          break;
        }
      }
    }
    return true;
  }

 private:
  C c_;
  Mat<T, R, R> L_;
};

RunResult runCeres(const Scene& sc, ceres::LinearSolverType type) {
  std::vector<std::array<double, 7>> pose(kKf);
  for (int k = 0; k < kKf; ++k) sc.pose[k].toData(pose[k].data());
  std::vector<Vec3<T>> vel = sc.vel, bg = sc.bg, ba = sc.ba, lm = sc.lm;
  struct EndOfIteration final : ceres::IterationCallback {
    std::vector<double>* ends;
    ceres::CallbackReturnType operator()(const ceres::IterationSummary& it) override {
      if (it.iteration >= 1) ends->push_back(cpuNow());
      return ceres::SOLVER_CONTINUE;
    }
  };
  std::vector<double> ends;
  ends.reserve(64);
  EndOfIteration cb;
  cb.ends = &ends;
  const double t0 = cpuNow();
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  FurrowPoseManifold pose_manifold;
  ceres::HuberLoss huber(kHuber);
  for (int k = 0; k < kKf; ++k) {
    problem.AddParameterBlock(pose[k].data(), 7, &pose_manifold);
    problem.AddParameterBlock(vel[k].data(), 3);
    problem.AddParameterBlock(bg[k].data(), 3);
    problem.AddParameterBlock(ba[k].data(), 3);
    if (k < kFixedKf) {
      problem.SetParameterBlockConstant(pose[k].data());
      problem.SetParameterBlockConstant(vel[k].data());
      problem.SetParameterBlockConstant(bg[k].data());
      problem.SetParameterBlockConstant(ba[k].data());
    }
  }
  for (auto& x : lm) problem.AddParameterBlock(x.data(), 3);
  for (std::size_t i = 0; i < sc.vis.size(); ++i)
    problem.AddResidualBlock(new FurrowCost<residuals::StereoReprojection<T>>(sc.vis[i], sc.L_vis), &huber,
                             pose[sc.vis_kf_lm[i].first].data(), lm[sc.vis_kf_lm[i].second].data());
  for (int k = 0; k + 1 < kKf; ++k) {
    problem.AddResidualBlock(new FurrowCost<residuals::InertialResidual<T>>(sc.imu[k], sc.imu[k].sqrtInformation()),
                             nullptr, pose[k].data(), vel[k].data(), bg[k].data(), ba[k].data(), pose[k + 1].data(),
                             vel[k + 1].data());
    problem.AddResidualBlock(new FurrowCost<residuals::BiasRandomWalkResidual<T>>(sc.rw[k], sc.rw[k].sqrtInformation()),
                             nullptr, bg[k].data(), ba[k].data(), bg[k + 1].data(), ba[k + 1].data());
  }
  for (std::size_t i = 0; i < sc.gnss.size(); ++i)
    problem.AddResidualBlock(new FurrowCost<residuals::GnssPosition<T>>(sc.gnss[i], sc.L_gnss), nullptr,
                             pose[sc.gnss_kf[i]].data());
  const double t_built = cpuNow();
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  o.linear_solver_type = type;
  o.max_num_iterations = 10;
  o.function_tolerance = o.gradient_tolerance = o.parameter_tolerance = 0;
  o.jacobi_scaling = false;
  o.num_threads = 1;
  o.initial_trust_region_radius = 1e4;
  o.min_lm_diagonal = 1e-6;
  o.max_lm_diagonal = 1e32;
  o.logging_type = ceres::SILENT;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (auto& x : lm) ordering->AddElementToGroup(x.data(), 0);
  for (int k = 0; k < kKf; ++k) {
    ordering->AddElementToGroup(pose[k].data(), 1);
    ordering->AddElementToGroup(vel[k].data(), 1);
    ordering->AddElementToGroup(bg[k].data(), 1);
    ordering->AddElementToGroup(ba[k].data(), 1);
  }
  o.linear_solver_ordering = ordering;
  o.callbacks.push_back(&cb);
  ceres::Solver::Summary summary;
  ceres::Solve(o, &problem, &summary);
  const double t1 = cpuNow();
  RunResult r;
  r.build_s = t_built - t0;
  r.total_s = t1 - t0;
  r.iterations = static_cast<int>(summary.iterations.size()) - 1;
  r.iter_s = perIteration(ends);
  r.cost = summary.final_cost;
  r.initial_cost = summary.initial_cost;
  if (summary.termination_type == ceres::FAILURE) std::fprintf(stderr, "ceres: %s\n", summary.message.c_str());
  return r;
}

void keepMin(RunResult& best, const RunResult& r, bool first) {
  if (first) {
    best = r;
    return;
  }
  best.total_s = std::min(best.total_s, r.total_s);
  best.build_s = std::min(best.build_s, r.build_s);
  best.iter_s = std::min(best.iter_s, r.iter_s);
  if (r.summary.time_total_s < best.summary.time_total_s) best.summary = r.summary;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false;
  bool furrow_only = false;  // profiling aid: skip the Ceres runs (no comparison printed)
  int reps = 5;
  std::vector<int> sizes{1000, 2000, 3000};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json") json = true;
    else if (a == "--furrow-only") furrow_only = true;
    else if (a == "--reps" && i + 1 < argc) reps = std::max(1, std::atoi(argv[++i]));
    else if (a == "--sizes" && i + 1 < argc) {
      sizes.clear();
      std::string s = argv[++i];
      for (std::size_t p = 0; p < s.size();) {
        const std::size_t q = s.find(',', p);
        sizes.push_back(std::atoi(s.substr(p, q - p).c_str()));
        p = q == std::string::npos ? s.size() : q + 1;
      }
    } else {
      std::fprintf(stderr, "usage: %s [--json] [--reps N] [--sizes 1000,2000,3000] [--furrow-only]\n", argv[0]);
      return 2;
    }
  }
  for (int n : sizes) {
    const Scene sc = makeScene(n, 42u + static_cast<unsigned>(n));
    RunResult f, fn, cd, cs;
    for (int rep = 0; rep < reps; ++rep) {
      keepMin(f, runFurrow(sc), rep == 0);
      keepMin(fn, runFurrow(sc, false), rep == 0);
      if (furrow_only) continue;
      keepMin(cd, runCeres(sc, ceres::DENSE_SCHUR), rep == 0);
      keepMin(cs, runCeres(sc, ceres::SPARSE_SCHUR), rep == 0);
    }
    if (furrow_only) {
      std::printf("landmarks %d: furrow iter %.3f ms, total %.3f ms (build %.3f), final cost %.10g\n", n, f.iter_s * 1e3,
                  f.total_s * 1e3, f.build_s * 1e3, f.cost);
      const auto& S = f.summary;
      std::printf("  furrow phases [ms]: setup %.3f, linearise %.3f, Schur %.3f, Cholesky %.3f, back-sub %.3f, cost %.3f\n",
                  S.time_setup_s * 1e3, S.time_linearize_s * 1e3, S.time_schur_s * 1e3, S.time_cholesky_s * 1e3,
                  S.time_backsub_s * 1e3, S.time_cost_s * 1e3);
      continue;
    }
    const RunResult& c = cd.total_s <= cs.total_s ? cd : cs;
    const char* c_name = cd.total_s <= cs.total_s ? "DENSE_SCHUR" : "SPARSE_SCHUR";
    const auto& S = f.summary;
    const double schur_chol_s = S.time_schur_s + S.time_cholesky_s;
    const double gflops = schur_chol_s > 0 ? (S.flops_schur + S.flops_cholesky) * S.schur_builds / schur_chol_s * 1e-9 : 0;
    const double rel_cost = std::abs(f.cost - c.cost) / std::max(std::abs(c.cost), 1e-300);
    if (json) {
      std::printf(
          "{\"landmarks\": %d, \"furrow_iter_ms\": %.4f, \"ceres_iter_ms\": %.4f, \"furrow_total_ms\": %.4f, "
          "\"ceres_total_ms\": %.4f, \"furrow_cost\": %.10g, \"ceres_cost\": %.10g, \"ceres_solver\": \"%s\", "
          "\"ceres_dense_schur_iter_ms\": %.4f, \"ceres_dense_schur_total_ms\": %.4f, \"ceres_dense_schur_cost\": %.10g, "
          "\"ceres_sparse_schur_iter_ms\": %.4f, \"ceres_sparse_schur_total_ms\": %.4f, \"ceres_sparse_schur_cost\": %.10g, "
          "\"initial_cost\": %.10g, \"residual_blocks\": %zu, \"iterations\": %d, \"ceres_iterations\": %d, "
          "\"cost_rel_diff\": %.3e, \"schur_cholesky_gflops\": %.3f, \"furrow_build_ms\": %.4f, \"ceres_build_ms\": %.4f, "
          "\"furrow_no_gnss_total_ms\": %.4f, \"furrow_no_gnss_iter_ms\": %.4f}\n",
          n, f.iter_s * 1e3, c.iter_s * 1e3, f.total_s * 1e3, c.total_s * 1e3, f.cost, c.cost, c_name, cd.iter_s * 1e3,
          cd.total_s * 1e3, cd.cost, cs.iter_s * 1e3, cs.total_s * 1e3, cs.cost, f.initial_cost,
          sc.vis.size() + sc.imu.size() + sc.rw.size() + sc.gnss.size(), f.iterations, c.iterations, rel_cost, gflops,
          f.build_s * 1e3, c.build_s * 1e3, fn.total_s * 1e3, fn.iter_s * 1e3);
    } else {
      std::printf("landmarks %d: %zu stereo, %zu inertial, %zu bias-walk, %zu GNSS residuals; reduced system %d\n", n,
                  sc.vis.size(), sc.imu.size(), sc.rw.size(), sc.gnss.size(), S.reduced_dim);
      std::printf("  %-20s %10s %10s %16s %16s %6s\n", "", "iter [ms]", "total [ms]", "initial cost", "final cost", "iters");
      std::printf("  %-20s %10.3f %10.3f %16.8g %16.10g %6d\n", "furrow", f.iter_s * 1e3, f.total_s * 1e3, f.initial_cost,
                  f.cost, f.iterations);
      std::printf("  %-20s %10.3f %10.3f %16.8g %16.10g %6d\n", "ceres DENSE_SCHUR", cd.iter_s * 1e3, cd.total_s * 1e3,
                  cd.initial_cost, cd.cost, cd.iterations);
      std::printf("  %-20s %10.3f %10.3f %16.8g %16.10g %6d\n", "ceres SPARSE_SCHUR", cs.iter_s * 1e3, cs.total_s * 1e3,
                  cs.initial_cost, cs.cost, cs.iterations);
      std::printf("  speed-up vs %s: %.2fx per iteration, %.2fx end to end; final cost rel. diff %.2e\n", c_name,
                  c.iter_s / f.iter_s, c.total_s / f.total_s, rel_cost);
      std::printf("  problem build [ms]: furrow %.3f, ceres dense %.3f, sparse %.3f (Ceres preprocessing is in its solve)\n",
                  f.build_s * 1e3, cd.build_s * 1e3, cs.build_s * 1e3);
      std::printf("  furrow phases [ms]: setup %.3f, linearise %.3f, Schur %.3f, Cholesky %.3f, back-sub %.3f, cost %.3f\n",
                  S.time_setup_s * 1e3, S.time_linearize_s * 1e3, S.time_schur_s * 1e3, S.time_cholesky_s * 1e3,
                  S.time_backsub_s * 1e3, S.time_cost_s * 1e3);
      std::printf("  furrow Schur + Cholesky: %.1f Mflop per build, %d builds, %.2f GFLOP/s\n",
                  (S.flops_schur + S.flops_cholesky) * 1e-6, S.schur_builds, gflops);
      std::printf("  GNSS factors' cost (furrow, same problem without them): total %.3f vs %.3f ms (%+.1f %%), iter %.3f vs %.3f ms (%+.1f %%)\n",
                  f.total_s * 1e3, fn.total_s * 1e3, 100.0 * (f.total_s / fn.total_s - 1.0), f.iter_s * 1e3, fn.iter_s * 1e3,
                  100.0 * (f.iter_s / fn.iter_s - 1.0));
      std::printf("  furrow per-iteration: ");
      for (const auto& it : S.trace) std::printf("%s%.6g ", it.accepted ? "" : "x", it.cost);
      std::printf("\n");
    }
    std::fflush(stdout);
  }
  return 0;
}
