// Bad GNSS input to the tight fusion (issue 7, "Bad input"), end to end on the generated 20 s
// smoke sequence: fixes with a zero, negative or NaN covariance; a fix stamped far from any
// frame; a 300 m jump; GNSS only before the IMU initialisation; no GNSS at all; a receiver that
// reports RTK fixed (1 cm) while 5 m off for 10 s; a slow 1 m offset of the receiver, with and
// without the bias state. Each case asserts its defined behaviour
// through System::stats() and that the map is not corrupted: every pose finite, no reset, the
// ATE within kAteMarginM of the stereo-inertial run on the same input, and (for the faults
// after the alignment) positions within a bound of the fault-free tight run. Also: the gyro
// bias walk the estimator assumes changes with the alignment (LocalBA.gyro_walk_scale).
//
// Measured (RelWithDebInfo -O2, x86-64, session 10: LocalBA.gyro_walk_scale 10 all along; since
// session 14 the tight runs use ×5 from the alignment on, so their figures differ from then):
// IMU initialised 3.4 s in, aligned 7.8 s in; ATE vi 0.0122 m, tight 0.0258 m; slow 1 m offset:
// the map moves 0.154 m without the bias state, 0.033 m with it. Session 9 (walk scale 1): ATE
// vi 0.0085 m, tight 0.026 m; 300 m
// jump: positions within 4.2 mm of the fault-free run, ATE 0.030 m. Session 8 (filter without
// a mean): bad covariances ATE 0.011 m; RTK fixed 5 m off for 10 s (50 fixes): within 0.096 m,
// ATE 0.0067 m. The file takes about 110 s of CPU.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "furrow/gnss/enu.hpp"
#include "slam_sequence.hpp"

using namespace furrow;
using namespace furrow::slamtest;

namespace {

/// Largest ATE increase over the vi run that still counts as an intact map [m].
constexpr double kAteMarginM = 0.05;

/// Alters the GNSS stream: receives each fix of the sequence and the stamp of the first frame
/// after which the System reported a geo-reference (nullopt before), returns the fixes to feed.
using FixFilter = std::function<std::vector<gnss::Fix>(const gnss::Fix&, std::optional<TimeNs> aligned_t_ns)>;

struct FaultRun {
  Run run;
  std::optional<TimeNs> aligned_t_ns;  ///< first frame with a geo-reference
  std::optional<TimeNs> imu_init_t_ns; ///< first frame after the IMU initialisation
  std::int64_t fixes_fed = 0;
};

/// Fixes are associated with keyframes up to 0.2 s away (instead of 0.1 s): most keyframes then
/// get a fix and the alignment comes early enough (about 8 s in) to leave 10 s of the 20 s
/// sequence for the faults after it.
void earlyAlignment(slam::RigConfig& rig) {
  rig.gnss_assoc_max_dt_s = 0.2;
  rig.gnss_align_min_spread_m = 1.0;
  rig.gnss_align_max_yaw_std_deg = 8.0;
}

/// Runs the sequence with its fixes through `filter`; events after `until_t_ns` are not fed.
FaultRun runWith(slam::FusionMode mode, const FixFilter& filter,
                 TimeNs until_t_ns = std::numeric_limits<TimeNs>::max(), const RigTweak& tweak = {}) {
  FaultRun f;
  f.run = run(mode, [&](slam::System& sys, const slam::SensorEvent& e) {
    if (slam::eventTime(e) > until_t_ns) return;
    if (const auto* fix = std::get_if<gnss::Fix>(&e)) {
      for (const gnss::Fix& x : filter ? filter(*fix, f.aligned_t_ns) : std::vector<gnss::Fix>{*fix}) {
        sys.addGnss(x);
        ++f.fixes_fed;
      }
      return;
    }
    sys.add(e);
    if (const auto* st = std::get_if<slam::StereoImages>(&e)) {
      if (!f.aligned_t_ns && sys.geoReference()) f.aligned_t_ns = st->t_ns;
      if (!f.imu_init_t_ns && sys.stats().imu_initialised) f.imu_init_t_ns = st->t_ns;
    }
  }, [&](slam::RigConfig& rig) {
    earlyAlignment(rig);
    if (tweak) tweak(rig);
  });
  return f;
}

const FaultRun& viRun() {
  static const FaultRun r = runWith(slam::FusionMode::kVi, {});
  return r;
}
const FaultRun& cleanTightRun() {
  static const FaultRun r = runWith(slam::FusionMode::kTight, {});
  return r;
}

/// The fix moved by d_enu [m] in its local east-north-up frame.
gnss::Fix shifted(gnss::Fix f, const Vec3<double>& d_enu) {
  const gnss::LocalEnu at(gnss::Geodetic{f.lat_deg, f.lon_deg, f.h_ellipsoid_m});
  const gnss::Geodetic g = at.toGeodetic(d_enu);
  f.lat_deg = g.lat_deg;
  f.lon_deg = g.lon_deg;
  f.h_ellipsoid_m = g.h_m;
  return f;
}

/// Five fixes 300 m east, from 1 s after the alignment; `jumped` counts them.
FixFilter jumpAfterAlignment(int& jumped) {
  return [&jumped](const gnss::Fix& in, std::optional<TimeNs> aligned) {
    if (aligned && in.t_ns > *aligned + 1'000'000'000 && jumped < 5) {
      ++jumped;
      return std::vector<gnss::Fix>{shifted(in, Vec3<double>(300.0, 0.0, 0.0))};
    }
    return std::vector<gnss::Fix>{in};
  };
}

/// Tight run of the sequence with the jump of jumpAfterAlignment, the rig changed by `tweak`.
FaultRun tightWithJump(const RigTweak& tweak) {
  int jumped = 0;
  FaultRun f = runWith(slam::FusionMode::kTight, jumpAfterAlignment(jumped), std::numeric_limits<TimeNs>::max(), tweak);
  REQUIRE(jumped == 5);
  REQUIRE(f.run.geo.has_value());
  return f;
}

/// Largest distance between the positions of two runs at the same stamps [m] (both in the same
/// W: the runs are identical until the fault).
double maxDeviation(const std::vector<slam::FramePose>& a, const std::vector<slam::FramePose>& b) {
  double d = 0;
  std::size_t j = 0;
  for (const auto& p : a) {
    while (j < b.size() && b[j].t_ns < p.t_ns) ++j;
    if (j < b.size() && b[j].t_ns == p.t_ns)
      d = std::max(d, (p.state.T_W_B.translation() - b[j].state.T_W_B.translation()).norm());
  }
  return d;
}

/// The map is intact: finite, no reset, every frame tracked, ATE close to the vi run's.
void checkIntact(const Run& r) {
  const Run& vi = viRun().run;
  CHECK(allFinite(r.traj));
  CHECK(r.traj.size() == vi.traj.size());
  CHECK(r.stats.resets == 0);
  CHECK(r.stats.imu_initialised);
  const double e = ate(r.traj), e_vi = ate(vi.traj);
  INFO("ATE " << e << " m, vi " << e_vi << " m");
  CHECK(e <= e_vi + kAteMarginM);
}

}  // namespace

TEST_CASE("GNSS faults: the references (vi, fault-free tight)", "[slam][gnss][bad-input]") {
  const FaultRun& vi = viRun();
  const FaultRun& t = cleanTightRun();
  REQUIRE(vi.imu_init_t_ns.has_value());
  REQUIRE(t.aligned_t_ns.has_value());
  INFO("IMU initialised at " << secondsIn(*vi.imu_init_t_ns) << " s, aligned at " << secondsIn(*t.aligned_t_ns)
                             << " s; ATE vi " << ate(vi.run.traj) << " m, tight " << ate(t.run.traj) << " m");
  CHECK(vi.run.stats.gnss_factor_uses == 0);
  CHECK_FALSE(vi.run.geo.has_value());
  CHECK(t.run.stats.gnss_rejected == 0);
  CHECK(t.run.stats.gnss_attached > 20);
  CHECK(t.run.stats.gnss_factor_uses > 0);
  // fixes before the IMU initialisation are never attached (before_init is part of unattached)
  CHECK(t.run.stats.gnss_unattached > 0);
  CHECK(*t.aligned_t_ns > *vi.imu_init_t_ns);
  checkIntact(t.run);
}

TEST_CASE("GNSS faults: zero, negative and NaN covariances are refused at the door", "[slam][gnss][bad-input]") {
  int n = 0, bad = 0;
  const FaultRun f = runWith(slam::FusionMode::kTight, [&](const gnss::Fix& in, std::optional<TimeNs>) {
    gnss::Fix x = in;
    switch (n++ % 8) {
      case 1: x.cov_enu_m2.setZero(); ++bad; break;
      case 3: x.cov_enu_m2 = -0.25 * Mat3<double>::Identity(); ++bad; break;
      case 5: x.cov_enu_m2(1, 1) = std::numeric_limits<double>::quiet_NaN(); ++bad; break;
      case 7: x.cov_enu_m2(0, 0) = -1e-3; ++bad; break;  // one slightly negative variance
      default: break;
    }
    return std::vector<gnss::Fix>{x};
  });
  REQUIRE(bad > 40);
  CHECK(f.run.stats.gnss_fixes == f.fixes_fed);
  CHECK(f.run.stats.gnss_rejected == bad);
  CHECK(f.run.stats.gnss_attached > 0);
  checkIntact(f.run);
}

TEST_CASE("GNSS faults: a fix stamped far from any frame is left unattached and changes nothing",
          "[slam][gnss][bad-input]") {
  bool first = true;
  const FaultRun f = runWith(slam::FusionMode::kTight, [&](const gnss::Fix& in, std::optional<TimeNs>) {
    std::vector<gnss::Fix> out;
    if (first) {
      gnss::Fix early = in;
      early.t_ns = in.t_ns - 100'000'000'000LL;  // 100 s before the first frame
      out.push_back(early);
      first = false;
    }
    out.push_back(in);
    return out;
  });
  const Run& clean = cleanTightRun().run;
  CHECK(f.run.stats.gnss_fixes == clean.stats.gnss_fixes + 1);
  CHECK(f.run.stats.gnss_rejected == 0);
  CHECK(f.run.stats.gnss_unattached == clean.stats.gnss_unattached + 1);
  CHECK(f.run.stats.gnss_attached == clean.stats.gnss_attached);
  CHECK(sameTrajectory(f.run.traj, clean.traj));
  checkIntact(f.run);
}

TEST_CASE("GNSS faults: a 300 m jump of a few fixes is gated and does not move the map", "[slam][gnss][bad-input]") {
  int jumped = 0;
  const FaultRun f = runWith(slam::FusionMode::kTight, jumpAfterAlignment(jumped));
  REQUIRE(jumped == 5);
  const Run& clean = cleanTightRun().run;
  CHECK(f.run.stats.gnss_rejected == 0);  // a plausible fix at the door
  CHECK(f.run.stats.gnss_gated > clean.stats.gnss_gated);
  const double dev = maxDeviation(f.run.traj, clean.traj);
  INFO("largest position difference from the fault-free run " << dev << " m");
  // Not bit-identical: the five gated fixes are missing from the BAs, and the GNSS factors move
  // the map (anchors under a prior), so the other fixes pull it slightly differently (measured
  // 0.074 m); a jump that got in would move it by metres.
  CHECK(dev < 0.15);
  REQUIRE(f.run.geo.has_value());
  CHECK((f.run.geo->T_E_W.translation() - clean.geo->T_E_W.translation()).norm() < 1e-9);  // held after alignment
  checkIntact(f.run);
}

TEST_CASE("GNSS faults: R_A0W refitted on all pairs (GNSS.realign_growth) through a 300 m jump",
          "[slam][gnss][bad-input][realign]") {
  const FaultRun f = tightWithJump([](slam::RigConfig& rig) { rig.gnss_realign_growth = 1.1; });
  const Run& clean = cleanTightRun().run;
  // Refitted (not held as in the fault-free run), without the jumped fixes bending the fit: the
  // geo-reference moves by centimetres, where 5 of about 60 pairs 300 m off would move it metres.
  const double d = (f.run.geo->T_E_W.translation() - clean.geo->T_E_W.translation()).norm();
  INFO("geo-reference moved " << d << " m from the held one");
  CHECK(d > 1e-6);
  CHECK(d < 0.5);
  checkIntact(f.run);
}

TEST_CASE("GNSS faults: anchors under the correction filter (GNSS.anchor_prior: filter), a 300 m jump",
          "[slam][gnss][bad-input][anchor-filter]") {
  const RigTweak filter = [](slam::RigConfig& rig) { rig.gnss_anchor_prior = slam::GnssAnchorPrior::kFilter; };
  const RigTweak fixed_sigma = [](slam::RigConfig& rig) { rig.gnss_anchor_prior = slam::GnssAnchorPrior::kFixedSigma; };
  const FaultRun clean = runWith(slam::FusionMode::kTight, {}, std::numeric_limits<TimeNs>::max(), filter);
  const FaultRun clean_fixed = runWith(slam::FusionMode::kTight, {}, std::numeric_limits<TimeNs>::max(), fixed_sigma);
  const FaultRun f = tightWithJump(filter);
  // The filter is the default, and it changes the local BAs after the alignment (another run
  // than the fixed-σ anchors') ...
  CHECK(maxDeviation(clean.run.traj, cleanTightRun().run.traj) == 0.0);
  CHECK(maxDeviation(clean.run.traj, clean_fixed.run.traj) > 1e-9);
  // ... and the jumped fixes are gated: neither absorbed into the filter nor moving the map.
  const double dev = maxDeviation(f.run.traj, clean.run.traj);
  INFO("largest deviation from the filter's fault-free run " << dev << " m");
  CHECK(dev < 0.15);
  CHECK(f.run.stats.gnss_gated >= 5);
  CHECK(f.run.stats.resets == 0);
  CHECK(allFinite(f.run.traj));
  CHECK(f.run.traj.size() == clean.run.traj.size());
}

TEST_CASE("GNSS faults: fixes only before the IMU initialisation are never attached", "[slam][gnss][bad-input]") {
  const TimeNs t_init = *viRun().imu_init_t_ns;
  // Fixes until half a second before the IMU initialisation of the (identical until then) vi
  // run; the run stops 3 s after it, when every waiting fix has met a keyframe.
  const TimeNs until = t_init + 3'000'000'000LL;
  const FaultRun f = runWith(
      slam::FusionMode::kTight,
      [&](const gnss::Fix& in, std::optional<TimeNs>) {
        if (in.t_ns < t_init - 500'000'000) return std::vector<gnss::Fix>{in};
        return std::vector<gnss::Fix>{};
      },
      until);
  REQUIRE(f.fixes_fed >= 3);
  CHECK(f.run.stats.gnss_fixes == f.fixes_fed);
  CHECK(f.run.stats.gnss_rejected == 0);
  CHECK(f.run.stats.gnss_attached == 0);
  CHECK(f.run.stats.gnss_unattached == f.fixes_fed);
  CHECK(f.run.stats.gnss_factor_uses == 0);
  CHECK_FALSE(f.run.geo.has_value());
  std::vector<slam::FramePose> vi_prefix;
  for (const auto& p : viRun().run.traj)
    if (p.t_ns <= until) vi_prefix.push_back(p);
  REQUIRE(vi_prefix.size() >= 60);
  CHECK(sameTrajectory(f.run.traj, vi_prefix));
}

TEST_CASE("GNSS faults: tight mode without any fix is the stereo-inertial run", "[slam][gnss][bad-input]") {
  const FaultRun f =
      runWith(slam::FusionMode::kTight, [](const gnss::Fix&, std::optional<TimeNs>) { return std::vector<gnss::Fix>{}; });
  CHECK(f.run.stats.gnss_fixes == 0);
  CHECK(f.run.stats.gnss_attached == 0);
  CHECK(f.run.stats.gnss_factor_uses == 0);
  CHECK_FALSE(f.run.geo.has_value());
  CHECK(sameTrajectory(f.run.traj, viRun().run.traj));
}

TEST_CASE("GNSS faults: the gyro walk is x10 until the map is geo-referenced, x5 after (a given scale holds throughout; vi, loose x10)",
          "[slam][gnss][config]") {
  const auto scale = [](double k) { return [k](slam::RigConfig& c) { c.gyro_walk_scale = k; }; };
  const FaultRun& tight = cleanTightRun();
  REQUIRE(tight.aligned_t_ns.has_value());
  const FaultRun tight10 = runWith(slam::FusionMode::kTight, {}, std::numeric_limits<TimeNs>::max(), scale(10.0));
  REQUIRE(tight10.run.traj.size() == tight.run.traj.size());
  // Bit-identical until the alignment (both ×10), then the geo-referenced map's ×5 takes over.
  const auto same_position = [](const slam::FramePose& a, const slam::FramePose& b) {
    return a.state.T_W_B.translation() == b.state.T_W_B.translation();
  };
  const auto diff = std::mismatch(tight.run.traj.begin(), tight.run.traj.end(), tight10.run.traj.begin(), same_position);
  REQUIRE(diff.first != tight.run.traj.end());
  CHECK(diff.first->t_ns >= *tight.aligned_t_ns);
  CHECK(diff.first->t_ns < *tight.aligned_t_ns + 3'000'000'000LL);
  // vi mode never geo-references: its default is ×10 all along.
  const FaultRun vi10 = runWith(slam::FusionMode::kVi, {}, std::numeric_limits<TimeNs>::max(), scale(10.0));
  CHECK(sameTrajectory(viRun().run.traj, vi10.run.traj));
  // Nor does loose mode: its pose graph takes the fixes, but the stereo-inertial estimator under
  // it never sees them, so its states are the vi run's (walk x10) bit for bit. (On this 20 s
  // sequence its pose graph has not aligned by the end, geoReference() is empty; what is pinned
  // is that taking fixes leaves the estimator alone.)
  const FaultRun loose = runWith(slam::FusionMode::kLoose, {});
  CHECK(loose.run.stats.gnss_attached > 0);
  CHECK(sameTrajectory(loose.run.traj, viRun().run.traj));
}

TEST_CASE("GNSS faults: RTK fixed (1 cm) but 5 m off for 10 s is gated, the map holds", "[slam][gnss][bad-input]") {
  int wrong = 0;
  std::optional<TimeNs> start;
  const FaultRun f = runWith(slam::FusionMode::kTight, [&](const gnss::Fix& in, std::optional<TimeNs> aligned) {
    if (aligned && !start) start = *aligned + 500'000'000;
    if (start && in.t_ns >= *start && in.t_ns < *start + 10'000'000'000LL) {
      gnss::Fix x = shifted(in, Vec3<double>(3.0, 4.0, 0.0));
      x.quality = gnss::FixQuality::kRtkFixed;
      x.cov_enu_m2 = 1e-4 * Mat3<double>::Identity();
      ++wrong;
      return std::vector<gnss::Fix>{x};
    }
    return std::vector<gnss::Fix>{in};
  });
  INFO(wrong << " wrong fixes");
  REQUIRE(wrong >= 20);
  const Run& clean = cleanTightRun().run;
  CHECK(f.run.stats.gnss_rejected == 0);
  CHECK(f.run.stats.gnss_gated > clean.stats.gnss_gated);
  const double dev = maxDeviation(f.run.traj, clean.traj);
  INFO("largest position difference from the fault-free run " << dev << " m");
  CHECK(dev < 0.2);
  checkIntact(f.run);
}

TEST_CASE("GNSS faults: a slow offset of the receiver goes into the bias state (GNSS.bias_state: 1), not the map",
          "[slam][gnss][bad-input][bias-state]") {
  // From 1 s after the alignment the receiver's fixes move east at 0.5 m/s to 1 m (a
  // conventional receiver's slow error, here fast enough to fit the sequence); their reported σ
  // stays. Without a bias state the map follows them; with one (σ 1 m, τ 120 s) the filter takes
  // the offset as the receiver's. (A height ramp to 2 m moved neither run's heights by more than
  // 6 mm: the filter's vertical drift is small and the gate holds; measured, session 10.)
  const RigTweak bias_on = [](slam::RigConfig& rig) {
    rig.gnss_bias_state = true;
    rig.gnss_bias_sigma_h_m = 1.0;
    rig.gnss_bias_sigma_v_m = 1.5;
    rig.gnss_bias_tau_s = 120.0;
  };
  auto ramp = [](int& n) {
    return [&n](const gnss::Fix& in, std::optional<TimeNs> aligned) {
      if (!aligned || in.t_ns < *aligned + 1'000'000'000) return std::vector<gnss::Fix>{in};
      ++n;
      const double east = std::min(1.0, 0.5 * static_cast<double>(in.t_ns - *aligned - 1'000'000'000) * 1e-9);
      return std::vector<gnss::Fix>{shifted(in, Vec3<double>(east, 0.0, 0.0))};
    };
  };
  int n_off = 0, n_on = 0;
  const FaultRun off = runWith(slam::FusionMode::kTight, ramp(n_off));
  const FaultRun clean_on = runWith(slam::FusionMode::kTight, {}, std::numeric_limits<TimeNs>::max(), bias_on);
  const FaultRun on = runWith(slam::FusionMode::kTight, ramp(n_on), std::numeric_limits<TimeNs>::max(), bias_on);
  REQUIRE(n_off >= 20);
  REQUIRE(n_on >= 20);
  const double d_off = maxDeviation(off.run.traj, cleanTightRun().run.traj);
  const double d_on = maxDeviation(on.run.traj, clean_on.run.traj);
  INFO("largest position change from the fault-free run: without the bias state " << d_off << " m, with it " << d_on
                                                                                    << " m; ATE clean with it " << ate(clean_on.run.traj) << " m");
  CHECK(d_on < 0.5 * d_off);
  checkIntact(on.run);
  checkIntact(clean_on.run);
}

TEST_CASE("GNSS faults: a fix stamped 100 s ahead of the stream", "[slam][gnss][bad-input][future]") {
  bool sent = false;
  const FaultRun f = runWith(slam::FusionMode::kTight, [&](const gnss::Fix& in, std::optional<TimeNs> aligned) {
    std::vector<gnss::Fix> out{in};
    if (aligned && !sent && in.t_ns > *aligned + 1'000'000'000) {
      gnss::Fix late = in;
      late.t_ns = in.t_ns + 100'000'000'000LL;
      out.push_back(late);
      sent = true;
    }
    return out;
  });
  REQUIRE(sent);
  const Run& clean = cleanTightRun().run;
  INFO("fixes " << f.run.stats.gnss_fixes << " rejected " << f.run.stats.gnss_rejected << " attached "
                << f.run.stats.gnss_attached << " (clean " << clean.stats.gnss_attached << ") unattached "
                << f.run.stats.gnss_unattached << " factor uses " << f.run.stats.gnss_factor_uses << " (clean "
                << clean.stats.gnss_factor_uses << ")");
  CHECK(f.run.stats.gnss_fixes == f.fixes_fed);
  CHECK(f.run.stats.gnss_rejected >= 1);
  CHECK(f.run.stats.gnss_attached >= clean.stats.gnss_attached - 2);
  checkIntact(f.run);
}

TEST_CASE("GNSS faults: a 300 m jump before the alignment", "[slam][gnss][bad-input][prealign]") {
  int jumped = 0;
  const TimeNs t_init = *viRun().imu_init_t_ns;
  const FaultRun f = runWith(slam::FusionMode::kTight, [&](const gnss::Fix& in, std::optional<TimeNs> aligned) {
    if (!aligned && in.t_ns > t_init + 1'000'000'000 && jumped < 5) {
      ++jumped;
      return std::vector<gnss::Fix>{shifted(in, Vec3<double>(300.0, 0.0, 0.0))};
    }
    return std::vector<gnss::Fix>{in};
  });
  REQUIRE(jumped == 5);
  const FaultRun& clean = cleanTightRun();
  INFO("aligned " << (f.aligned_t_ns ? secondsIn(*f.aligned_t_ns) : -1.0) << " s (clean " << secondsIn(*clean.aligned_t_ns)
                  << " s); attached " << f.run.stats.gnss_attached << " uses " << f.run.stats.gnss_factor_uses << " gated "
                  << f.run.stats.gnss_gated << "; ATE " << ate(f.run.traj));
  CHECK(f.aligned_t_ns.has_value());
  REQUIRE(f.run.geo);
  REQUIRE(clean.run.geo);
  CHECK((f.run.geo->T_E_W.translation() - clean.run.geo->T_E_W.translation()).norm() < 1.0);
  checkIntact(f.run);
}
