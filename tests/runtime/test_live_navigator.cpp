// The live navigator (furrow/live/navigator.hpp): the published pose between SLAM frames and
// without them. A synthetic field pass (the filter's own mechanisation driven by exact
// measurements, so the truth is known at every IMU sample) with a biased, noisy IMU at 200 Hz,
// frames at 15 Hz delivered 80 ms late, fixes at 5 Hz (σ 0.3 m) delivered late as well:
// - visual: the pose at every IMU sample follows the truth (the frame carried forward);
// - camera fails for 30 s: GNSS-inertial within a metre; without GNSS: inertial for 5 s, then
//   no pose;
// - a SLAM map reset during the outage is followed only once the new map is geo-referenced;
// - bad input (NaN or repeated IMU samples, lost frames, stale fixes) is dropped and counted.
#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <random>

#include "furrow/gnss/enu.hpp"
#include "furrow/live/navigator.hpp"

using namespace furrow;
using live::NavMode;

namespace {

constexpr TimeNs kDtNs = 5'000'000;  // 200 Hz
constexpr double kDt = 5e-3;

struct Scenario {
  std::mt19937 gen{5};
  std::normal_distribution<double> nd;
  imu::ImuNoise<double> noise{1e-3, 1e-2, 1e-5, 1e-3};
  Vec3<double> bg{0.002, -0.001, 0.003}, ba{0.05, -0.04, 0.08};
  Vec3<double> t_B_A{0.1, 0.0, 1.2};
  Vec3<double> fix_bias_E = Vec3<double>::Zero();  // the receiver's slow bias [m], in ENU
  NavStated truth;
  Vec3<double> w_prev = Vec3<double>::Zero(), a_prev = -imu::defaultGravity<double>();
  slam::System::GeoReference geo;
  gnss::LocalEnu enu;
  int k = 0;
  std::vector<NavStated> history;  // the truth at every sample

  Scenario() {
    truth.v_W = Vec3<double>(1.2, 0, 0);
    truth.b_g = bg, truth.b_a = ba;  // what a converged SLAM would hand over
    geo.map_id = 0;
    geo.lat_deg = -33.0, geo.lon_deg = -60.9, geo.h_m = 30.0;
    geo.T_E_W = SE3d(SO3d::exp(Vec3<double>(0, 0, 0.7)), Vec3<double>(5, -3, 0.5));
    enu.reset(gnss::Geodetic{geo.lat_deg, geo.lon_deg, geo.h_m});
  }
  // one 5 ms step of the truth; returns the (biased, noisy) IMU sample at the new time
  imu::ImuSampled step() {
    ++k;
    const double t = k * kDt;
    const Vec3<double> w(0.01 * std::sin(40 * t), 0.01 * std::cos(37 * t), 0.05 * std::sin(0.1 * t));
    const Vec3<double> a = truth.T_W_B.so3().inverse() * (-imu::defaultGravity<double>()) +
                           Vec3<double>(0.05 * std::sin(0.3 * t), 0, 0.2 * std::sin(25 * t));
    NavStated kin = truth;  // exact measurements: integrated without the biases
    kin.b_g.setZero(), kin.b_a.setZero();
    truth = imu::InsFilter<double>::step(kin, w_prev, a_prev, w, a, kDt, imu::defaultGravity<double>());
    truth.b_g = bg, truth.b_a = ba;
    truth.t_ns = k * kDtNs;
    history.push_back(truth);
    w_prev = w, a_prev = a;
    const double sg = noise.gyroStd(kDt), sa = noise.accelStd(kDt);
    return {truth.t_ns, w + bg + sg * Vec3<double>(nd(gen), nd(gen), nd(gen)),
            a + ba + sa * Vec3<double>(nd(gen), nd(gen), nd(gen))};
  }
  gnss::Fix fix() { return fixOf(truth); }
  gnss::Fix fixOf(const NavStated& x) {
    const Vec3<double> p_E =
        geo.T_E_W * (x.T_W_B * t_B_A) + fix_bias_E + Vec3<double>(0.3 * nd(gen), 0.3 * nd(gen), 0.6 * nd(gen));
    const gnss::Geodetic g = enu.toGeodetic(p_E);
    gnss::Fix f;
    f.t_ns = x.t_ns;
    f.lat_deg = g.lat_deg, f.lon_deg = g.lon_deg, f.h_ellipsoid_m = g.h_m;
    f.cov_enu_m2 = Vec3<double>(0.09, 0.09, 0.36).asDiagonal();
    f.quality = gnss::FixQuality::kDgps;
    return f;
  }
  slam::FramePose frame(int map_id = 0) const {
    slam::FramePose f;
    f.t_ns = truth.t_ns;
    f.state = truth;
    f.map_id = map_id;
    f.tracking = slam::TrackingState::kOk;
    return f;
  }
  live::NavigatorOptions options() const {
    live::NavigatorOptions o;
    o.noise = noise;
    o.t_B_A = t_B_A;
    return o;
  }
};

// Runs `seconds` of the scenario; frames (every 1/15 s, 80 ms late) while `camera`, fixes
// (every 0.2 s, 60 ms late) while `gnss`. Returns the largest position error of the published
// pose over the samples with a pose, and calls `each(out or nullopt)` per sample.
template <typename Each>
double run(Scenario& sc, live::Navigator& nav, double seconds, bool camera, bool gnss, Each&& each) {
  std::vector<std::pair<TimeNs, slam::FramePose>> frames;
  std::vector<std::pair<TimeNs, gnss::Fix>> fixes;
  std::vector<std::pair<TimeNs, Vec3<double>>> truth_at;
  double worst = 0;
  const int steps = static_cast<int>(std::lround(seconds / kDt));
  for (int i = 0; i < steps; ++i) {
    const imu::ImuSampled s = sc.step();
    nav.addImu(s);
    if (camera && sc.k % 13 == 0) frames.emplace_back(s.t_ns + 80'000'000, sc.frame());
    if (gnss && sc.k % 40 == 0) fixes.emplace_back(s.t_ns + 60'000'000, sc.fix());
    while (!frames.empty() && frames.front().first <= s.t_ns) {
      nav.addFrame(frames.front().second, sc.geo);
      frames.erase(frames.begin());
    }
    while (!fixes.empty() && fixes.front().first <= s.t_ns) {
      nav.addGnss(fixes.front().second);
      fixes.erase(fixes.begin());
    }
    const auto out = nav.current();
    if (out) {
      REQUIRE(out->t_ns == sc.truth.t_ns);
      worst = std::max(worst, (out->state.T_W_B.translation() - sc.truth.T_W_B.translation()).norm());
    }
    each(out);
  }
  return worst;
}

}  // namespace

TEST_CASE("Navigator: visual, the camera failing with and without GNSS, and recovering", "[live][navigator]") {
  Scenario sc;
  live::Navigator nav(sc.options());
  CHECK_FALSE(nav.current());  // no frame yet
  CHECK(nav.mode() == NavMode::kNone);

  // 10 s visual: the frame's pose carried forward to each sample
  int visual = 0, total = 0;
  const double err_visual = run(sc, nav, 10.0, true, true, [&](const auto& out) {
    ++total;
    if (out && out->mode == NavMode::kVisual) ++visual;
  });
  INFO("visual: worst position error " << err_visual << " m, " << visual << " of " << total << " samples visual");
  CHECK(err_visual < 0.002);
  CHECK(visual > total - 40);  // all but the first frame's latency
  CHECK(nav.stats().frames_reset > 140);
  CHECK(nav.stats().fixes_applied == 0);  // the frames reset it: fixes are the SLAM's while visual
  CHECK(nav.stats().fixes_learned >= 45);
  CHECK(nav.gnssOffset().norm() < 0.25);  // unbiased fixes: the learnt offset is noise only

  SECTION("the camera fails for 30 s with GNSS: GNSS-inertial, then visual again") {
    std::map<NavMode, int> modes;
    const double err_outage = run(sc, nav, 30.0, false, true, [&](const auto& out) {
      ++modes[out ? out->mode : NavMode::kNone];
    });
    INFO("GNSS-inertial: worst position error " << err_outage << " m; samples gnss_inertial "
                                                << modes[NavMode::kGnssInertial] << ", visual " << modes[NavMode::kVisual]
                                                << ", inertial " << modes[NavMode::kInertial]);
    CHECK(err_outage < 1.0);
    CHECK(modes[NavMode::kVisual] <= 100);  // the 0.5 s timeout
    CHECK(modes[NavMode::kInertial] <= 80);  // until the first fix after the timeout
    CHECK(modes[NavMode::kGnssInertial] > 5800);
    CHECK(modes[NavMode::kNone] == 0);
    CHECK(nav.stats().fixes_applied >= 145);
    CHECK(nav.stats().fixes_gated <= 2);
    std::map<NavMode, int> after;
    const double err_back = run(sc, nav, 2.0, true, true, [&](const auto& out) { ++after[out ? out->mode : NavMode::kNone]; });
    CHECK(err_back < 1.0);
    CHECK(after[NavMode::kVisual] > 350);
  }

  SECTION("biased fixes: the learnt offset keeps the GNSS-inertial pose on the map") {
    // the receiver 0.8 m off to the east and 0.5 m up, as a DGPS bias or a geo-reference error
    // is: 40 s more of visual to learn it (4 time constants), then 10 s without the camera
    sc.fix_bias_E = Vec3<double>(0.8, 0.0, 0.5);
    run(sc, nav, 40.0, true, true, [](const auto&) {});
    const Vec3<double> expect_W = sc.geo.T_E_W.so3().inverse() * sc.fix_bias_E;
    INFO("learnt offset " << nav.gnssOffset().transpose() << ", expected " << expect_W.transpose());
    CHECK((nav.gnssOffset() - expect_W).norm() < 0.15);
    // horizontal error in ENU (the fixes' vertical σ is 0.6 m: the height is much looser)
    double sum = 0;
    int n = 0, i = 0;
    run(sc, nav, 10.0, false, true, [&](const auto& out) {
      if (out && ++i > 1000) {  // the second half: the filter has settled on the fixes
        const Vec3<double> e = sc.geo.T_E_W.so3() * (out->state.T_W_B.translation() - sc.truth.T_W_B.translation());
        sum += e.head<2>().norm();
        ++n;
      }
    });
    INFO("without the camera: mean horizontal error " << sum / n << " m over the last 5 s");
    REQUIRE(n > 900);
    CHECK(sum / n < 0.3);  // the fixes are 0.8 m off horizontally: a filter pulled onto them would be there
    CHECK(nav.stats().fixes_applied >= 45);
  }

  SECTION("a late frame and a fix in the same IMU interval: neither is lost") {
    run(sc, nav, 3.0, false, true, [](const auto&) {});
    REQUIRE(nav.current()->mode == NavMode::kGnssInertial);
    const double before = (nav.current()->state.T_W_B.translation() - sc.truth.T_W_B.translation()).norm();
    // a frame 0.7 s old (the SLAM lagging: still not visual), exactly on a sample, then a fix
    // 1 ms after it, inside the same 5 ms interval
    const NavStated& x = sc.history[sc.history.size() - 1 - 140];
    slam::FramePose f = sc.frame();
    f.t_ns = x.t_ns;
    f.state = x;
    nav.addFrame(f, sc.geo);
    const double after_frame = (nav.current()->state.T_W_B.translation() - sc.truth.T_W_B.translation()).norm();
    CHECK(nav.current()->mode == NavMode::kGnssInertial);
    const auto applied = nav.stats().fixes_applied;
    gnss::Fix g = sc.fixOf(x);
    g.t_ns = x.t_ns + 1'000'000;
    nav.addGnss(g);
    CHECK(nav.stats().fixes_applied == applied + 1);
    const double after_fix = (nav.current()->state.T_W_B.translation() - sc.truth.T_W_B.translation()).norm();
    INFO("GNSS-inertial error " << before << " m, after the late frame " << after_frame << " m, after the fix "
                                << after_fix << " m");
    CHECK(after_frame < 0.02);
    CHECK(after_fix < 0.05);  // the frame's reset is kept: the fix corrects it, not the state before it
  }

  SECTION("a gap in the IMU samples stops the pose until the next frame") {
    for (int i = 0; i < 40; ++i) sc.step();  // 0.2 s of samples that never arrive
    nav.addImu(sc.step());
    CHECK(nav.stats().imu_gaps == 1);
    CHECK_FALSE(nav.current());
    run(sc, nav, 0.5, true, true, [](const auto&) {});
    REQUIRE(nav.current());
    CHECK(nav.current()->mode == NavMode::kVisual);
  }

  SECTION("the camera fails without GNSS: inertial for 5 s, then no pose") {
    std::map<NavMode, int> modes;
    run(sc, nav, 8.0, false, false, [&](const auto& out) { ++modes[out ? out->mode : NavMode::kNone]; });
    CHECK(modes[NavMode::kVisual] <= 100);
    CHECK(modes[NavMode::kGnssInertial] == 0);
    CHECK(modes[NavMode::kInertial] == Approx(900).margin(20));  // 5 s less the visual timeout
    CHECK(modes[NavMode::kNone] > 500);
    CHECK_FALSE(nav.current());
    // a fix does not bring the pose back from kNone (it drifted too long to be corrected)...
    const auto ignored = nav.stats().fixes_ignored;
    nav.addGnss(sc.fix());
    CHECK(nav.stats().fixes_ignored == ignored + 1);
    CHECK_FALSE(nav.current());
    // ... a frame does
    run(sc, nav, 1.0, true, false, [](const auto&) {});
    REQUIRE(nav.current());
    CHECK(nav.current()->mode == NavMode::kVisual);
  }

  SECTION("a SLAM map reset during an outage is followed once the new map is geo-referenced") {
    run(sc, nav, 5.0, false, true, [](const auto&) {});
    REQUIRE(nav.current());
    CHECK(nav.current()->mode == NavMode::kGnssInertial);
    // the SLAM restarts in map 1, whose world frame is another, and not yet geo-referenced
    slam::FramePose f = sc.frame(1);
    f.state.T_W_B = SE3d(SO3d::exp(Vec3<double>(0, 0, 1.0)), Vec3<double>(0, 0, 0)) * f.state.T_W_B;
    const auto ignored = nav.stats().frames_ignored;
    nav.addFrame(f, sc.geo);  // the geo-reference is map 0's
    CHECK(nav.stats().frames_ignored == ignored + 1);
    CHECK(nav.current()->map_id == 0);
    CHECK((nav.current()->state.T_W_B.translation() - sc.truth.T_W_B.translation()).norm() < 1.0);
    // map 1 geo-referenced: adopted
    slam::System::GeoReference geo1 = sc.geo;
    geo1.map_id = 1;
    geo1.T_E_W = sc.geo.T_E_W * SE3d(SO3d::exp(Vec3<double>(0, 0, 1.0)), Vec3<double>(0, 0, 0)).inverse();
    nav.addFrame(f, geo1);
    REQUIRE(nav.current());
    CHECK(nav.current()->map_id == 1);
    CHECK(nav.current()->mode == NavMode::kVisual);
    CHECK(nav.stats().maps_adopted == 1);
    // the same place on the Earth through either map's geo-reference
    const Vec3<double> p_E = nav.current()->geo->T_E_W * nav.current()->state.T_W_B.translation();
    CHECK((p_E - sc.geo.T_E_W * sc.truth.T_W_B.translation()).norm() < 1e-3);
  }
}

TEST_CASE("Navigator: bad input is dropped and counted", "[live][navigator]") {
  Scenario sc;
  live::Navigator nav(sc.options());
  imu::ImuSampled s = sc.step();
  nav.addImu(s);
  nav.addImu(s);  // the same stamp again
  imu::ImuSampled bad = sc.step();
  bad.gyro[1] = std::numeric_limits<double>::quiet_NaN();
  nav.addImu(bad);
  CHECK(nav.stats().imu == 1);
  CHECK(nav.stats().imu_dropped == 2);
  slam::FramePose lost = sc.frame();
  lost.tracking = slam::TrackingState::kLost;
  nav.addFrame(lost, sc.geo);
  slam::FramePose nan_frame = sc.frame();
  nan_frame.state.v_W[0] = std::numeric_limits<double>::quiet_NaN();
  nav.addFrame(nan_frame, sc.geo);
  CHECK(nav.stats().frames_ignored == 2);
  CHECK_FALSE(nav.current());
  // a fix before any frame: ignored; a frame older than the history: ignored
  nav.addGnss(sc.fix());
  CHECK(nav.stats().fixes_ignored == 1);
  slam::FramePose old = sc.frame();
  old.t_ns = -10'000'000'000;
  nav.addFrame(old, sc.geo);
  CHECK(nav.stats().frames_ignored == 3);
  // invalid options
  live::NavigatorOptions o = sc.options();
  o.visual_timeout_s = 0;
  CHECK_THROWS_AS(live::Navigator(o), InvalidInput);
  o = sc.options();
  o.sigma_pos_m = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(live::Navigator(o), InvalidInput);
}
