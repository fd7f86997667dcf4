// furrow-run: the live runtime. Opens the robot's devices (or plays a generated sequence through
// the real driver stack with --hil), runs the GNSS-stereo-inertial SLAM in real time and
// publishes the pose as NMEA 0183 and JSON lines over UDP. See usage() below.
#include <atomic>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/live/live_runtime.hpp"
#include "furrow/live/robot_config.hpp"

namespace {

constexpr int kExitOk = 0, kExitRuntime = 1, kExitUsage = 2;

const char* usage() {
  return R"(furrow-run: GNSS-stereo-inertial SLAM live on the robot's sensors, or hardware-in-the-loop

usage:
  furrow-run --config configs/robot/NAME.yaml [--hil SEQUENCE_DIR] [--duration S] [--out DIR]
             [--record DIR] [--deterministic] [--verbose] [--hil-fault F ...]
  furrow-run --help

  --config C      robot configuration (keys: runtime/live/include/furrow/live/robot_config.hpp)
  --hil DIR       play a furrow-sim sequence in real time through the real drivers: gnss.nmea
                  through a pty and io::SerialPort, mav0/imu0 through the MPU-9250 emulator and
                  the Mpu9250 driver, mav0/cam0+cam1 PNGs as frame sources; the rig is
                  DIR/furrow.yaml
  --duration S    stop after S seconds (default: the end of the sequence, or SIGINT/SIGTERM)
  --out DIR       outputs (default furrow-run-out): trajectory.tum (every SLAM frame),
                  nav.tum (the navigator's pose at every NMEA epoch), published.nmea,
                  health.jsonl (one health line per period, then a summary), run.jsonl,
                  nmea_pty (when publish.nmea is "pty")
  --hil-fault F   with --hil, inject a fault; F is gnss:AT:FOR (the receiver's pty closed at AT
                  seconds after the sequence start for FOR seconds, then a new one), i2c:AT:N
                  (N consecutive failed I2C transactions) or camera:AT:FOR (no frames); one
                  of each kind at most
  --record DIR    record the sensor streams as fed to the SLAM into DIR (created; must not hold
                  a recording already): the EuRoC/ASL layout (mav0/imu0, cam0, cam1 lossless
                  PNGs), gnss.csv, furrow.yaml (the rig), feed.csv (the SLAM's call order),
                  recording.json (counts, drops, errors). Stamps: CLOCK_MONOTONIC live, the
                  sequence's time with --hil. Replay: furrow-slam --euroc DIR --deterministic
                  (format: runtime/live/include/furrow/live/recorder.hpp)
  --deterministic tracking waits for local mapping after each keyframe, so that a replay of
                  the recording with furrow-slam --deterministic gives the same trajectory
                  (default off: the mapper yields to new keyframes, as a robot needs). On a
                  slow computer the SLAM may then fall behind the camera and drop frames
                  (counted); the recording holds what was fed, so the replay still matches
  --verbose       health lines on stderr too

SIGINT / SIGTERM stop the run cleanly: readers joined, SLAM finished, outputs flushed.
exit codes: 0 ok, 1 runtime failure, 2 bad command line or configuration.
)";
}

std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop.store(true); }

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  furrow::live::RunOptions o;
  std::string config;
  o.out = "furrow-run-out";
  try {
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& k = args[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw furrow::InvalidInput(k + " needs a value");
        return args[++i];
      };
      if (k == "--help" || k == "-h") {
        std::cout << usage();
        return kExitOk;
      } else if (k == "--config") {
        config = value();
      } else if (k == "--hil") {
        o.hil_dir = value();
      } else if (k == "--duration") {
        const std::string v = value();
        std::size_t used = 0;
        try {
          o.duration_s = std::stod(v, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used != v.size() || !std::isfinite(o.duration_s) || o.duration_s <= 0)
          throw furrow::InvalidInput("--duration: '" + v + "' is not a positive number of seconds");
      } else if (k == "--out") {
        o.out = value();
      } else if (k == "--record") {
        o.record_dir = value();
      } else if (k == "--deterministic") {
        o.deterministic = true;
      } else if (k == "--verbose") {
        o.verbose = true;
      } else if (k == "--hil-fault") {
        const std::string v = value();
        const std::size_t c1 = v.find(':'), c2 = c1 == std::string::npos ? c1 : v.find(':', c1 + 1);
        auto bad = [&] {
          return furrow::InvalidInput("--hil-fault '" + v + "': expected gnss:AT:FOR, i2c:AT:N or camera:AT:FOR (seconds)");
        };
        if (c2 == std::string::npos) throw bad();
        const std::string kind = v.substr(0, c1), a = v.substr(c1 + 1, c2 - c1 - 1), b = v.substr(c2 + 1);
        auto number = [&](const std::string& t) {
          std::size_t used = 0;
          double x = NAN;
          try {
            x = std::stod(t, &used);
          } catch (const std::exception&) {
            used = 0;
          }
          if (t.empty() || used != t.size() || !std::isfinite(x) || x < 0 || x > 1e6) throw bad();
          return x;
        };
        const double at = number(a), val = number(b);
        if (kind == "gnss" && !o.hil_faults.gnss_hangup_s) o.hil_faults.gnss_hangup_s = std::make_pair(at, val);
        else if (kind == "i2c" && !o.hil_faults.i2c_errors && val >= 1 && val == std::floor(val))
          o.hil_faults.i2c_errors = std::make_pair(at, static_cast<int>(val));
        else if (kind == "camera" && !o.hil_faults.camera_drop_s) o.hil_faults.camera_drop_s = std::make_pair(at, val);
        else throw bad();
      } else {
        throw furrow::InvalidInput("unknown argument '" + k + "' (see furrow-run --help)");
      }
    }
    if (config.empty()) throw furrow::InvalidInput("missing --config");
    if (!o.hil_dir && (o.hil_faults.gnss_hangup_s || o.hil_faults.i2c_errors || o.hil_faults.camera_drop_s))
      throw furrow::InvalidInput("--hil-fault needs --hil");
    o.robot = furrow::live::loadRobotConfig(config);
  } catch (const furrow::Error& e) {
    std::cerr << "furrow-run: " << e.what() << "\n";
    return kExitUsage;
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  std::signal(SIGPIPE, SIG_IGN);
  o.stop = &g_stop;
  try {
    const furrow::live::RunReport r = furrow::live::runLive(o);
    std::cout << furrow::live::reportJson(r) << "\n";
    if (r.recording)
      std::cerr << "furrow-run: recorded " << r.record.imu << " IMU samples, " << r.record.gnss << " GNSS fixes, "
                << r.record.stereo << " stereo pairs (" << r.record.bytes / 1000000.0 << " MB) into "
                << o.record_dir->string()
                << (r.record.complete() ? "" : "; INCOMPLETE: see recording.json (drops, write errors)") << "\n";
    if (!r.nmea_pty.empty()) std::cerr << "furrow-run: NMEA was published on " << r.nmea_pty << "\n";
    std::cerr << "furrow-run: " << r.poses_published << " poses (" << r.geo_poses << " geo-referenced), latency median "
              << r.latency_ms.median << " ms, p99 " << r.latency_ms.p99 << " ms; outputs in " << o.out.string() << "\n";
    return r.clean_shutdown ? kExitOk : kExitRuntime;
  } catch (const furrow::InvalidInput& e) {
    std::cerr << "furrow-run: " << e.what() << "\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "furrow-run: error: " << e.what() << "\n";
    return kExitRuntime;
  }
}
