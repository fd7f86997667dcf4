// Stereo depth of the SLAM front end on rendered field images against the renderer's exact
// depth: the disparities must be unbiased at every pyramid level. A bias of a few tenths of a
// pixel is invisible per point but is a scale error of the whole map (1.24 % with ORB-SLAM's
// refinement on the keypoint's own level, where an 11-px window on level 6 covers 33 px of
// leaves and the soil behind them).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "furrow/sim/field.hpp"
#include "furrow/sim/renderer.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/sim/trajectory.hpp"
#include "furrow/sim/writers.hpp"
#include "furrow/slam/orb_extractor.hpp"
#include "furrow/slam/stereo_matcher.hpp"

using namespace furrow;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// Per pyramid level: measured disparity / true disparity of every stereo match, over pairs
/// rendered along the first 30 s of rosario_like_01. The true disparity is bf / z with z the
/// median of the rendered depth in the 3x3 pixels around the keypoint.
struct BiasReport {
  std::map<int, std::vector<double>> ratio_by_level;
  std::vector<double> ratio;
};

BiasReport measure(const slam::StereoMatcherParams& base) {
  sim::Scenario sc = sim::loadScenario(FURROW_SOURCE_DIR "/configs/sim/rosario_like_01.yaml");
  sc.duration_s = 30;
  const sim::Trajectory traj(sc);
  const sim::StereoRig rig = sim::stereoRig(sc);
  const sim::Field field(sc, traj.minFurrow(), traj.maxFurrow());
  sim::Renderer left(field), right(field);
  const SE3<double> T_F_W(traj.R_WF().inverse(), Vec3<double>::Zero());
  slam::OrbExtractor exl{slam::OrbParams{}}, exr{slam::OrbParams{}};
  slam::StereoMatcherParams mp = base;
  mp.fx = sc.camera.fx;
  mp.baseline_m = sc.camera.baseline_m;
  const double bf = mp.fx * mp.baseline_m;
  BiasReport rep;
  for (double t = 3; t < 28; t += 2.5) {
    const SE3<double> T_F_B = T_F_W * traj.sample(t).T_WB();
    const Vec3<double> rig_F = T_F_B * Vec3<double>(0.5 * (rig.T_B_C0.translation() + rig.T_B_C1.translation()));
    cv::Mat img0, img1, depth0;
    left.render({T_F_B * rig.T_B_C0}, rig_F, t, 11, img0, &depth0);
    right.render({T_F_B * rig.T_B_C1}, rig_F, t, 12, img1);
    const auto fl = exl.extract(img0);
    const auto fr = exr.extract(img1);
    const auto m = slam::matchStereo(fl, exl.pyramid(), fr, exr.pyramid(), exl.scales(), mp);
    for (std::size_t i = 0; i < fl.keypoints.size(); ++i) {
      if (m.u_right[i] < 0) continue;
      const auto& kp = fl.keypoints[i];
      const int u = static_cast<int>(std::lround(kp.pt.x)), v = static_cast<int>(std::lround(kp.pt.y));
      std::vector<double> zs;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) zs.push_back(depth0.at<float>(v + dv, u + du));
      const double z = median(zs);
      if (!(z < 50)) continue;  // sky or the far tree line: no usable disparity
      const double r = (kp.pt.x - m.u_right[i]) / (bf / z);
      rep.ratio_by_level[kp.octave].push_back(r);
      rep.ratio.push_back(r);
    }
  }
  return rep;
}

}  // namespace

TEST_CASE("stereo disparities on rendered field pairs are unbiased at every pyramid level") {
  const BiasReport rep = measure(slam::StereoMatcherParams{});
  REQUIRE(rep.ratio.size() > 2000);
  const double all = median(rep.ratio);
  std::printf("furrow refinement: %zu matches, median disparity ratio %.4f\n", rep.ratio.size(), all);
  CHECK(std::abs(all - 1.0) < 0.006);
  for (const auto& [level, r] : rep.ratio_by_level) {
    std::printf("  level %d: %zu matches, median ratio %.4f\n", level, r.size(), median(r));
    INFO("level " << level);
    CHECK(r.size() > 100);
    CHECK(std::abs(median(r) - 1.0) < 0.012);
  }

  // ORB-SLAM's refinement (11x11 SAD on the keypoint's own level) on the same pairs: the coarse
  // levels come out too far. This is what the default avoids; if this stops failing the test's
  // premise (a scene with depth edges inside the windows) is gone.
  slam::StereoMatcherParams orb;
  orb.refine_level_max = 99;
  orb.window_half = 5;
  const BiasReport old = measure(orb);
  std::vector<double> coarse;
  for (const auto& [level, r] : old.ratio_by_level)
    if (level >= 4) coarse.insert(coarse.end(), r.begin(), r.end());
  std::printf("ORB-SLAM refinement, levels 4-7: median ratio %.4f\n", median(coarse));
  CHECK(median(coarse) < 0.99);
}
