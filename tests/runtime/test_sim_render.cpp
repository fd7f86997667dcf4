// furrow-sim rendering and sequence output: stereo consistency of the 3-D rendering (depth
// buffers and block matching on the images against bf/z), image plausibility, determinism,
// and the files of a generated sequence (EuRoC layout, GNSS, ground truth, bag, config).
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "furrow/sim/field.hpp"
#include "furrow/sim/generator.hpp"
#include "furrow/sim/renderer.hpp"
#include "furrow/sim/trajectory.hpp"
#include "furrow/sim/writers.hpp"

using namespace furrow;
using namespace furrow::sim;
namespace fs = std::filesystem;

namespace {

Scenario smoke() { return loadScenario(std::string(FURROW_SOURCE_DIR "/configs/sim/smoke.yaml")); }

struct Pair {
  cv::Mat left, right, dl, dr;
};

Pair renderPair(const Scenario& sc, const Trajectory& traj, const Field& field, double t) {
  const StereoRig rig = stereoRig(sc);
  const SE3<double> T_F_B = SE3<double>(traj.R_WF().inverse(), Vec3<double>::Zero()) * traj.sample(t).T_WB();
  const Vec3<double> rig_F = T_F_B * Vec3<double>(0.5 * (rig.T_B_C0.translation() + rig.T_B_C1.translation()));
  Renderer r0(field), r1(field);
  Pair p;
  r0.render({T_F_B * rig.T_B_C0}, rig_F, t, 1, p.left, &p.dl);
  r1.render({T_F_B * rig.T_B_C1}, rig_F, t, 2, p.right, &p.dr);
  return p;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

}  // namespace

TEST_CASE("stereo rendering is consistent with the 3-D geometry", "[sim][render]") {
  const Scenario sc = smoke();
  const Trajectory traj(sc);
  const Field field(sc, traj.minFurrow(), traj.maxFurrow());
  const double bf = sc.camera.fx * sc.camera.baseline_m;
  for (const double t : {0.0, 6.0, 13.0}) {
    const Pair p = renderPair(sc, traj, field, t);
    INFO("t = " << t);
    REQUIRE(p.left.size() == cv::Size(672, 376));
    REQUIRE(p.left.type() == CV_8UC1);
    // depth buffers: the surface at left pixel (u, v), depth z, is at (u - bf/z, v) in the right
    // image with the same depth (unless occluded there by something nearer)
    int tested = 0, agree = 0, hidden_wrongly = 0, plants = 0;
    for (int v = 0; v < p.left.rows; v += 3)
      for (int u = 0; u < p.left.cols; u += 3) {
        const float z = p.dl.at<float>(v, u);
        if (!std::isfinite(z) || z > 30) continue;
        const double ur = u - bf / z;
        const int ui = static_cast<int>(std::lround(ur));
        if (ui < 1 || ui >= p.left.cols - 1) continue;
        ++tested;
        // the exact sub-pixel position lies between the neighbours: accept the closest depth
        float best = 1e9f, zr_min = 1e9f;
        for (int du = -1; du <= 1; ++du) {
          const float zr = p.dr.at<float>(v, ui + du);
          best = std::min(best, std::abs(zr - z));
          zr_min = std::min(zr_min, zr);
        }
        if (best < 0.01f * z) {
          ++agree;
        } else if (zr_min > 1.01f * z) {
          ++hidden_wrongly;  // the right camera sees past a surface the left one sees
        }
        if (z < 0.95f * p.dl.at<float>(std::min(v + 3, p.left.rows - 1), u)) ++plants;
      }
    REQUIRE(tested > 5000);
    // the rest are occlusions: the right camera sees a nearer leaf in front of the point
    CHECK(agree > 0.75 * tested);
    CHECK(hidden_wrongly < 0.01 * tested);
    CHECK(plants > 50);  // not only ground: depth edges from plants are in view

    // images: block matching along the row finds the disparity bf/z at textured pixels
    int bm_tested = 0, bm_ok = 0;
    const int r = 5;
    for (int v = 120; v < p.left.rows - r; v += 4)
      for (int u = 90; u < p.left.cols - r; u += 4) {
        const float z = p.dl.at<float>(v, u);
        if (!std::isfinite(z) || z > 12) continue;
        const double d_true = bf / z;
        // skip depth discontinuities and texture-less patches
        cv::Mat patch = p.left(cv::Rect(u - r, v - r, 2 * r + 1, 2 * r + 1));
        cv::Mat dpatch = p.dl(cv::Rect(u - r, v - r, 2 * r + 1, 2 * r + 1));
        double zmin, zmax;
        cv::minMaxLoc(dpatch, &zmin, &zmax);
        if (zmax > 1.05 * zmin) continue;
        cv::Scalar mean, sd;
        cv::meanStdDev(patch, mean, sd);
        if (sd[0] < 6) continue;
        double best = 1e18;
        int best_d = -1;
        for (int d = 0; d <= 80 && u - d - r >= 0; ++d) {
          double sad = 0;
          for (int y = -r; y <= r; ++y)
            for (int x = -r; x <= r; ++x)
              sad += std::abs(p.left.at<std::uint8_t>(v + y, u + x) - p.right.at<std::uint8_t>(v + y, u + x - d));
          if (sad < best) {
            best = sad;
            best_d = d;
          }
        }
        ++bm_tested;
        if (std::abs(best_d - d_true) <= 1.0) ++bm_ok;
      }
    REQUIRE(bm_tested > 150);
    CHECK(bm_ok > 0.85 * bm_tested);
  }
}

TEST_CASE("rendered images look like a field under a sky", "[sim][render]") {
  const Scenario sc;  // the default field: 100 m rows, looking down the first one
  const Trajectory traj(sc);
  const Field field(sc, traj.minFurrow(), traj.maxFurrow());
  const Pair p = renderPair(sc, traj, field, 0.0);
  // sky at the top (infinite depth, bright), textured ground below
  const cv::Mat top = p.left.rowRange(0, 20), bottom = p.left.rowRange(250, 376);
  int sky = 0;
  for (int u = 0; u < p.left.cols; ++u) sky += std::isinf(p.dl.at<float>(5, u)) ? 1 : 0;
  CHECK(sky > 0.8 * p.left.cols);
  cv::Scalar mt, st, mb, sb;
  cv::meanStdDev(top, mt, st);
  cv::meanStdDev(bottom, mb, sb);
  CHECK(mt[0] > mb[0] + 30);
  CHECK(sb[0] > 15);  // texture
  CHECK(mb[0] > 40);
  CHECK(mb[0] < 200);
  // rendering is deterministic
  const Pair q = renderPair(sc, traj, field, 0.0);
  CHECK(cv::norm(p.left, q.left, cv::NORM_INF) == 0);
  CHECK(cv::norm(p.right, q.right, cv::NORM_INF) == 0);
  // the noise is independent between the two cameras and the images differ
  CHECK(cv::norm(p.left, p.right, cv::NORM_L1) > 0);
}

TEST_CASE("a generated sequence has every file and is byte-identical for the same seed", "[sim][output]") {
  Scenario sc = smoke();
  sc.duration_s = 2.0;
  const fs::path base = fs::temp_directory_path() / "furrow_sim_output_test";
  fs::remove_all(base);
  const auto rep = generateSequence(sc, (base / "a").string());
  generateSequence(sc, (base / "b").string());
  CHECK(rep.frames == 31);
  for (const char* f : {"mav0/cam0/data.csv", "mav0/cam1/data.csv", "mav0/cam0/sensor.yaml", "mav0/cam1/sensor.yaml",
                        "mav0/imu0/data.csv", "mav0/imu0/sensor.yaml", "mav0/state_groundtruth_estimate0/data.csv",
                        "gnss.csv", "gnss.nmea", "groundtruth.tum", "groundtruth_xyz.txt", "sequence.bag",
                        "furrow.yaml", "preview.png", "trajectory.png"}) {
    INFO(f);
    CHECK(fs::file_size(base / "a" / f) > 0);
  }
  // byte-identical
  std::size_t files = 0;
  for (const auto& e : fs::recursive_directory_iterator(base / "a")) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), base / "a");
    INFO(rel);
    REQUIRE(fs::exists(base / "b" / rel));
    CHECK(slurp(e.path()) == slurp(base / "b" / rel));
    ++files;
  }
  CHECK(files > 70);
  // a different seed changes the data
  sc.seed = 8;
  generateSequence(sc, (base / "c").string());
  CHECK(slurp(base / "a" / "gnss.csv") != slurp(base / "c" / "gnss.csv"));

  // EuRoC layout: one image per stamp, IMU at 142 Hz, ground truth with biases
  std::ifstream cams((base / "a" / "mav0/cam0/data.csv").string());
  std::string line;
  std::getline(cams, line);
  CHECK(line == "#timestamp [ns],filename");
  int n = 0;
  while (std::getline(cams, line)) {
    const auto comma = line.find(',');
    const std::string name = line.substr(comma + 1);
    CHECK(name == line.substr(0, comma) + ".png");
    const cv::Mat img = cv::imread((base / "a" / "mav0/cam1/data" / name).string(), cv::IMREAD_UNCHANGED);
    CHECK(img.type() == CV_8UC1);
    ++n;
  }
  CHECK(n == 31);
  std::ifstream imu((base / "a" / "mav0/imu0/data.csv").string());
  int ni = -1;
  while (std::getline(imu, line)) ++ni;
  CHECK(ni == 2 * 142 + 1);
  // gnss.csv reads back: 5 Hz, quality DGPS, covariance 0.5² per axis
  const auto fixes = readGnssCsv((base / "a" / "gnss.csv").string());
  REQUIRE(fixes.size() == 11);
  CHECK(fixes[1].t_ns - fixes[0].t_ns == 200000000);
  CHECK(fixes[0].cov_enu_m2(2, 2) == Approx(0.25));
  CHECK(static_cast<int>(fixes[0].quality) == 2);
  // NMEA: three sentences per fix
  const std::string nmea = slurp(base / "a" / "gnss.nmea");
  CHECK(std::count(nmea.begin(), nmea.end(), '$') == 33);
  // bag: ROS1 bag format version 2.0
  CHECK(slurp(base / "a" / "sequence.bag").rfind("#ROSBAG V2.0\n", 0) == 0);
  // the SLAM config carries the camera and the lever arm
  const std::string cfg = slurp(base / "a" / "furrow.yaml");
  CHECK_THAT(cfg, Catch::Contains("Camera1.fx: 347.656") && Catch::Contains("Stereo.b: 0.1187") &&
                      Catch::Contains("GNSS.lever_arm_m: [0.22183, 0.01088, -0.1757]") &&
                      Catch::Contains("IMU.T_b_c1: [") && Catch::Contains("IMU.Frequency: 142"));
  fs::remove_all(base);
}
