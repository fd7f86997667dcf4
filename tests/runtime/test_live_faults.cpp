// Faults injected into a running furrow-run (HIL, the 20 s smoke sequence in real time through
// the real drivers), against a fault-free run of the same sequence:
// - 20 consecutive failed I2C transactions at 5 s (the MPU-9250 emulator);
// - both cameras deliver nothing from 14 s to 16 s: the published pose goes GNSS-inertial
//   (IMU propagation corrected by the fixes) and returns to visual, NMEA never stops;
// - the GNSS receiver's pty is closed at 16.5 s and a new one opened 2.5 s later behind the same
//   device link (a USB receiver unplugged and plugged in): the serial port reconnects.
// Each is recovered without a restart; the SLAM's trajectory ATE stays within 25 % (+ 5 mm for
// the run-to-run spread of live runs) of the fault-free run's, and the published pose's
// (nav.tum, 10 Hz, against the IMU-rate ground truth) within a few centimetres during the
// camera outage. bench/live/hil_faults.sh runs the longer version (120 s, GNSS 30 s).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <tuple>
#include <vector>

#include "furrow/eval/metrics.hpp"
#include "furrow/eval/trajectory.hpp"
#include "furrow/live/live_runtime.hpp"
#include "furrow/live/robot_config.hpp"
#include "slam_sequence.hpp"
#include "read_file.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {

using furrow::test::readFile;

live::RunOptions hilRun(const fs::path& out) {
  live::RunOptions o;
  o.robot = live::loadRobotConfig(fs::path(FURROW_SOURCE_DIR) / "configs/robot/rosario_like.yaml");
  o.robot.publish.nmea = "";
  o.robot.publish.udp_port = 0;
  o.hil_dir = slamtest::sequence();
  o.out = out;
  o.rig_tweak = [](slam::RigConfig& r) {  // as the SLAM tests: the smoke field is a few metres wide
    r.gnss_align_min_spread_m = 1.5;
    r.gnss_align_max_yaw_std_deg = 5.0;
  };
  return o;
}

// ATE [m] of a TUM file against the sequence's IMU-rate ground truth, and the per-pose errors
// with their stamps.
eval::ApeResult ate(const fs::path& tum) {
  const eval::Trajectory ref = eval::readTrajectory(
      (slamtest::sequence() / "mav0/state_groundtruth_estimate0/data.csv").string(), eval::Format::kEuroc);
  const eval::Trajectory est = eval::readTrajectory(tum.string(), eval::Format::kTum);
  eval::ApeOptions opt;
  opt.max_dt_s = 0.004;  // the ground truth is at the IMU rate (142 Hz)
  return eval::computeApe(ref, est, opt);
}

}  // namespace

TEST_CASE("furrow-run HIL: I2C errors, a camera outage and a GNSS unplug, each recovered without a restart",
          "[live][hil][faults]") {
  const fs::path base = fs::temp_directory_path() / ("furrow_live_faults_" + std::to_string(::getpid()));
  fs::remove_all(base);

  live::RunOptions clean = hilRun(base / "clean");
  const live::RunReport r0 = live::runLive(clean);
  REQUIRE(r0.clean_shutdown);
  live::RunOptions faulty = hilRun(base / "faults");
  faulty.hil_faults.i2c_errors = std::make_pair(5.0, 20);
  faulty.hil_faults.camera_drop_s = std::make_pair(14.0, 2.0);
  faulty.hil_faults.gnss_hangup_s = std::make_pair(16.5, 2.5);
  const live::RunReport r = live::runLive(faulty);
  std::cout << "faults report: " << live::reportJson(r) << "\n";

  // ---- one process, shut down cleanly, every reader still delivering at the end
  CHECK(r.clean_shutdown);
  CHECK_FALSE(r.stopped_by_signal);
  // I2C: the burst happened and the driver went on (the FIFO holds the samples meanwhile)
  CHECK(r.imu_driver.bus_errors >= 20);
  CHECK(r.imu_samples + 30 >= r0.imu_samples);
  // camera: 2 s of both eyes swallowed, the SLAM fed again after
  CHECK(r.hil_camera_frames_dropped >= 56);
  CHECK(r.hil_camera_frames_dropped <= 64);
  CHECK(r.stereo_frames + 35 >= r0.stereo_frames);
  // GNSS: one hang-up, the port reopened behind the same link, epochs read after it
  CHECK(r.hil_gnss_hangups == 1);
  CHECK(r.gnss_serial.disconnects >= 1);
  CHECK(r.gnss_serial.opens >= 2);  // reopened (a retry can find the new pty before the reader saw the hang-up)
  CHECK(r.gnss_epochs + 16 >= r0.gnss_epochs);  // 2.5 s of 5 Hz lost, and a little reconnect time
  CHECK(r.gnss_epochs + 10 <= r0.gnss_epochs);

  // ---- the published pose through the outage: visual → (inertial →) GNSS-inertial → visual,
  // announced in the log and in the health line; NMEA epochs with a position throughout
  // the nav_mode events of the run, with their time on the sequence's base [s after its start]
  std::vector<std::tuple<std::string, std::string, double>> modes;
  {
    std::istringstream in(readFile(base / "faults" / "run.jsonl"));
    std::string line;
    auto field = [&](const std::string& key) {
      const std::size_t a = line.find("\"" + key + "\":");
      if (a == std::string::npos) return std::string();
      std::size_t b = a + key.size() + 3;
      if (line[b] == '"') return line.substr(b + 1, line.find('"', b + 1) - b - 1);
      return line.substr(b, line.find_first_of(",}", b) - b);
    };
    while (std::getline(in, line))
      if (line.find("\"event\":\"nav_mode\"") != std::string::npos)
        modes.emplace_back(field("from"), field("to"), slamtest::secondsIn(std::stoll(field("t_rec_ns"))));
  }
  // in the outage (14 s to 16 s, plus the SLAM's latency): to GNSS-inertial after the 0.5 s
  // visual timeout, and back to visual once frames come again
  bool to_gi = false, back = false;
  for (const auto& [from, to, t] : modes) {
    std::cout << "nav_mode " << from << " -> " << to << " at " << t << " s\n";
    if (to == "gnss_inertial" && t > 14.3 && t < 15.2) to_gi = true;
    if (from == "gnss_inertial" && to == "visual" && t > 15.9 && t < 17.0) back = true;
  }
  CHECK(to_gi);
  CHECK(back);
  CHECK(readFile(base / "faults" / "health.jsonl").find("\"mode\":\"gnss_inertial (") != std::string::npos);
  CHECK(r.nav.fixes_applied >= 5);  // ~1.5 s of 5 Hz after the 0.5 s visual timeout
  CHECK(r.nmea_epochs + 3 >= r0.nmea_epochs);
  CHECK(r.geo_poses + 3 >= r0.geo_poses);

  // ---- accuracy: the SLAM's trajectory, and the published pose during the camera outage
  const double ate0 = ate(base / "clean" / "trajectory.tum").stats.rmse;
  const double ate1 = ate(base / "faults" / "trajectory.tum").stats.rmse;
  const eval::ApeResult nav = ate(base / "faults" / "nav.tum");
  const double t0_s = 1600000000.0 + 14.0, t1_s = t0_s + 2.0;  // the outage (smoke.yaml starts at 1.6e9 s)
  double worst_outage = 0;
  int outage_poses = 0;
  for (std::size_t i = 0; i < nav.t_s.size(); ++i) {
    if (nav.t_s[i] < t0_s || nav.t_s[i] > t1_s) continue;
    worst_outage = std::max(worst_outage, nav.error[i]);
    ++outage_poses;
  }
  std::cout << "faults: trajectory ATE " << ate1 << " m (fault-free " << ate0 << " m); published pose ATE "
            << nav.stats.rmse << " m, worst in the camera outage " << worst_outage << " m over " << outage_poses
            << " poses\n";
  CHECK(ate1 <= 1.25 * ate0 + 0.005);
  CHECK(outage_poses >= 18);  // 10 Hz through the outage
  CHECK(worst_outage < 0.15);  // measured 0.081 m (pure dead reckoning over the 2 s: 0.04 m)
  fs::remove_all(base);
}
