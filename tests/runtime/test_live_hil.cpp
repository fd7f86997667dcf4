// Hardware-in-the-loop: the 20 s smoke sequence played in real time through the real driver
// stack (gnss.nmea through a pty and io::SerialPort, the IMU through the MPU-9250 emulator and
// the Mpu9250 driver, the PNGs as frame sources) into furrow::live::runLive, tight mode. The
// published NMEA is read back on its pty with furrow's own serial transport and receiver, the
// JSON lines on a UDP socket; then furrow-run itself is stopped with SIGTERM mid-run.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <thread>

#include "furrow/common/error.hpp"
#include "furrow/drivers/gnss/receiver.hpp"
#include "furrow/drivers/gnss/stream_lexer.hpp"
#include "furrow/drivers/io/serial_port.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/live/hil.hpp"
#include "furrow/live/live_runtime.hpp"
#include "furrow/live/robot_config.hpp"
#include "slam_sequence.hpp"
#include "read_file.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {

struct UdpListener {
  int fd = -1, port = 0;
  UdpListener() {
    fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    REQUIRE(fd >= 0);
    int big = 4 << 20;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &big, sizeof big);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t len = sizeof a;
    REQUIRE(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0);
    port = ntohs(a.sin_port);
  }
  ~UdpListener() { ::close(fd); }
};

using furrow::test::readFile;

/// The GNSS fixes of the sequence (gnss.csv: t_ns, lat, lon, h, ...).
std::vector<std::array<double, 3>> sequenceFixes(const fs::path& dir) {
  std::ifstream in(dir / "gnss.csv");
  std::vector<std::array<double, 3>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream is(line);
    std::string t, la, lo, h;
    std::getline(is, t, ',');
    std::getline(is, la, ',');
    std::getline(is, lo, ',');
    std::getline(is, h, ',');
    out.push_back({std::stod(la), std::stod(lo), std::stod(h)});
  }
  return out;
}

live::RobotConfig hilConfig(int udp_port) {
  live::RobotConfig rc = live::loadRobotConfig(fs::path(FURROW_SOURCE_DIR) / "configs/robot/rosario_like.yaml");
  rc.publish.nmea = "pty";
  rc.publish.udp_port = udp_port;
  rc.publish.health_period_s = 1.0;
  return rc;
}

/// A short HIL run of `seq` into `out`: no UDP, no NMEA output, ended by its duration.
live::RunOptions shortHilRun(const fs::path& seq, const fs::path& out, double duration_s) {
  live::RunOptions o;
  o.robot = hilConfig(0);
  o.robot.publish.nmea = "";
  o.hil_dir = seq;
  o.out = out;
  o.duration_s = duration_s;
  return o;
}

/// The health lines of a health.jsonl, in order.
std::vector<std::string> healthLines(const std::string& jsonl) {
  std::vector<std::string> out;
  std::istringstream in(jsonl);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("{\"type\":\"health\"", 0) == 0) out.push_back(line);
  return out;
}

/// One number of a sensor's entry of a health line ("stereo", "rate_hz"); NaN when absent.
double sensorField(const std::string& line, const std::string& sensor, const std::string& field) {
  const std::size_t at = line.find("\"" + sensor + "\":{");
  if (at == std::string::npos) return NAN;
  const std::size_t f = line.find("\"" + field + "\":", at);
  if (f == std::string::npos || f > line.find('}', at)) return NAN;
  return std::stod(line.substr(f + field.size() + 3));
}

/// The camera (15 Hz) as the health lines see it: counted as its pairs arrived, so no line
/// shows a burst of pairs the live loop took late (nor the shutdown drain, in the last line),
/// and the last line's total is every pair the camera reader queued.
void checkStereoHealth(const std::string& health_jsonl, const live::RunReport& r) {
  const std::vector<std::string> lines = healthLines(health_jsonl);
  REQUIRE(lines.size() >= 2);
  for (const std::string& l : lines) {
    INFO(l);
    CHECK(sensorField(l, "stereo", "rate_hz") <= 45.0);  // 3 × 15 Hz: a camera read held back on a loaded machine bunches
  }
  CHECK(sensorField(lines.back(), "stereo", "total") == static_cast<double>(r.stereo_queue.pushed));
}

}  // namespace

TEST_CASE("furrow-run HIL: the smoke sequence in real time through the drivers, NMEA and UDP out", "[live][hil]") {
  const fs::path seq = slamtest::sequence();
  const fs::path out = fs::temp_directory_path() / ("furrow_live_hil_" + std::to_string(::getpid()));
  fs::remove_all(out);
  UdpListener udp;

  live::RunOptions o;
  o.robot = hilConfig(udp.port);
  o.hil_dir = seq;
  o.out = out;
  o.rig_tweak = [](slam::RigConfig& r) {  // as the SLAM tests: the smoke field is a few metres wide
    r.gnss_align_min_spread_m = 1.5;
    r.gnss_align_max_yaw_std_deg = 5.0;
  };

  // The consumer of the published NMEA: furrow's serial transport + receiver on the pty slave.
  std::atomic<bool> done{false};
  std::vector<drivers::gnss::Solution> read_back;
  drivers::gnss::LexerStats pty_lexer;
  std::thread consumer([&] {
    std::string path;
    while (!done && path.empty()) {
      std::ifstream f(out / "nmea_pty");
      std::getline(f, path);
      if (path.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (path.empty()) return;
    drivers::io::SerialConfig sc;
    sc.device = path;
    sc.baud = 115200;
    auto port = drivers::io::SerialPort::openLater(sc);
    drivers::gnss::Receiver rx(port, [&](const drivers::gnss::Solution& s) { read_back.push_back(s); });
    while (!done) rx.poll(50);
    for (int i = 0; i < 5; ++i) rx.poll(20);  // what is still in the pty
    rx.flush();
    pty_lexer = rx.lexerStats();
  });
  // The UDP listener: count pose and health lines.
  std::atomic<int> udp_poses{0}, udp_health{0}, udp_nav{0};
  std::string first_pose_line, first_nav_line;
  std::thread udp_thread([&] {
    char b[65536];
    while (!done) {
      pollfd p{udp.fd, POLLIN, 0};
      if (::poll(&p, 1, 50) != 1) continue;
      const ssize_t n = ::recv(udp.fd, b, sizeof b, 0);
      if (n <= 0) continue;
      const std::string s(b, static_cast<std::size_t>(n));
      if (s.rfind("{\"type\":\"pose\"", 0) == 0) {
        if (udp_poses++ == 0) first_pose_line = s;
      } else if (s.rfind("{\"type\":\"nav\"", 0) == 0) {
        if (udp_nav++ == 0) first_nav_line = s;
      } else if (s.rfind("{\"type\":\"health\"", 0) == 0) {
        ++udp_health;
      }
    }
  });

  const auto t0 = std::chrono::steady_clock::now();
  live::RunReport r;
  try {
    r = live::runLive(o);
  } catch (...) {
    done = true;
    consumer.join();
    udp_thread.join();
    throw;
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  done = true;
  consumer.join();
  udp_thread.join();
  std::cout << "HIL report: " << live::reportJson(r) << "\n";

  // ---- it ran in real time through the drivers, and shut down cleanly
  CHECK(r.clean_shutdown);
  CHECK_FALSE(r.stopped_by_signal);
  CHECK(wall_s > 19.0);  // real time: a 20 s sequence takes at least 20 s (start delay 0.5 s)
  CHECK(wall_s < 40.0);
  CHECK(r.imu_driver.samples > 2700);  // 20 s at 142 Hz through the FIFO
  CHECK(r.imu_driver.fifo_overflows == 0);
  CHECK(r.imu_driver.bus_errors == 0);
  CHECK(r.imu_samples == r.imu_driver.samples);
  CHECK(r.gnss_epochs >= 95);          // 5 Hz for 20 s through the pty and the serial port
  CHECK(r.gnss_checksum_failures == 0);
  CHECK(r.hil_gnss_epochs_written >= 95);
  // ---- no IMU or GNSS drops; stereo pairs (301 in the sequence) are dropped, oldest first,
  // only when the SLAM falls behind. How many it keeps up with is the machine's speed, a
  // benchmark's figure (bench/live/hil_faults.sh), not this test's: measured unloaded, none
  // dropped on earlier sessions' machines; 23 on session 17's, where the same tracking took
  // 2.3 x as long (median 21.8 ms, bench/slam/speed.sh), and 91 with other runs beside it. The
  // bound only says that the stream flows: at most half of them dropped.
  CHECK(r.imu_queue.dropped == 0);
  CHECK(r.gnss_queue.dropped == 0);
  CHECK(r.stereo_queue.dropped * 2 <= r.stereo_queue.pushed);
  CHECK(r.frames_without_imu == 0);
  CHECK(r.imu_queue.high_water < r.imu_queue.capacity);
  // ---- poses published, geo-referenced once GNSS aligned
  CHECK(r.poses_published >= 140);  // one per pair fed to the SLAM once the IMU covers it
  CHECK(r.nmea_epochs >= 180);  // 10 Hz (publish.nmea_rate_hz) from the navigator, for 20 s
  CHECK(r.geo_poses >= 50);     // of which those after the GNSS alignment (~8 s before the end)
  CHECK(r.nav_published >= 900);  // the IMU-propagated pose at 50 Hz (publish.nav_rate_hz) over UDP
  // the lag from an IMU sample's stamp to the publication of its pose is measured (its size is
  // a benchmark's: bench/live/hil_faults.sh)
  CHECK(r.nav_lag_ms.n >= r.nav_published);
  CHECK(r.nav_lag_ms.median >= 0.0);
  CHECK(r.nav_lag_ms.max >= r.nav_lag_ms.p99);
  CHECK(r.slam.gnss_attached > 0);
  CHECK(r.latency_ms.n == r.poses_published);
  CHECK(r.latency_ms.median > 0.0);
  CHECK(r.latency_ms.p99 < 2000.0);

  // ---- published.nmea parses with furrow's lexer and assembler; positions are on the field
  const std::string text = readFile(out / "published.nmea");
  drivers::gnss::StreamLexer lexer;
  std::vector<drivers::gnss::Solution> sols;
  drivers::gnss::EpochAssembler assembler([&](const drivers::gnss::Solution& s) { sols.push_back(s); });
  for (char c : text)
    if (auto f = lexer.feed(static_cast<std::uint8_t>(c))) assembler.add(*f, 0);
  assembler.flush();
  CHECK(lexer.stats().nmea_checksum_failures == 0);
  CHECK(lexer.stats().garbage_bytes == 0);
  CHECK(r.nmea_sentences == lexer.stats().nmea_sentences);
  CHECK(assembler.stats().parse_failures == 0);
  std::size_t with_pos = 0;
  const auto fixes = sequenceFixes(seq);
  REQUIRE_FALSE(fixes.empty());
  const gnss::LocalEnu enu(gnss::Geodetic{fixes[0][0], fixes[0][1], fixes[0][2]});
  double worst_m = 0;
  for (const auto& s : sols) {
    if (!s.has_position) continue;
    ++with_pos;
    // within 3 m of some fix of the run (the receiver's DGPS σ is 0.5 m; the path is 12 m long)
    const Vec3<double> p = enu.toEnu(gnss::Geodetic{s.fix.lat_deg, s.fix.lon_deg, s.fix.h_ellipsoid_m});
    double best = 1e9;
    for (const auto& f : fixes)
      best = std::min(best, (enu.toEnu(gnss::Geodetic{f[0], f[1], f[2]}) - p).head<2>().norm());
    worst_m = std::max(worst_m, best);
  }
  CHECK(with_pos == r.geo_poses);
  CHECK(worst_m < 3.0);
  std::cout << "HIL: " << with_pos << " published positions, farthest " << worst_m << " m from the nearest GNSS fix\n";

  // ---- gpsd's decoder (gpsd-clients) takes it as a receiver stream: fixes and attitude
  // scripts/install-deps.sh installs gpsd-clients; without it this check fails, never skips.
  REQUIRE(fs::exists("/usr/bin/gpsdecode"));
  {
    const fs::path js = out / "gpsdecode.json";
    const std::string cmd = "/usr/bin/gpsdecode < '" + (out / "published.nmea").string() + "' > '" + js.string() + "' 2>&1";
    CHECK(std::system(cmd.c_str()) == 0);
    std::istringstream in(readFile(js));
    std::string line;
    std::size_t tpv_fix = 0, att = 0;
    while (std::getline(in, line)) {
      if (line.find("\"class\":\"TPV\"") != std::string::npos && line.find("\"lat\":") != std::string::npos) ++tpv_fix;
      if (line.find("\"class\":\"ATT\"") != std::string::npos && line.find("\"heading\":") != std::string::npos) ++att;
    }
    std::cout << "gpsdecode: " << tpv_fix << " TPV fixes, " << att << " ATT headings\n";
    CHECK(tpv_fix + 5 >= with_pos);
    CHECK(att + 5 >= with_pos);
  }
  // ---- the pty consumer got the same stream
  CHECK(pty_lexer.nmea_checksum_failures == 0);
  CHECK(r.nmea_dropped_bytes == 0);  // the consumer kept up: nothing held back or dropped
  CHECK(read_back.size() + 2 >= sols.size());
  // ---- UDP
  CHECK(udp_poses.load() + 5 >= static_cast<int>(r.poses_published));
  CHECK(udp_health.load() >= 15);
  CHECK(first_pose_line.find("\"tracking\":") != std::string::npos);
  CHECK(udp_nav.load() + 5 >= static_cast<int>(r.nav_published));
  CHECK(first_nav_line.find("\"mode\":\"visual\"") != std::string::npos);
  // ---- outputs flushed: the trajectory and the health log end with the summary
  const std::string traj = readFile(out / "trajectory.tum");
  CHECK(static_cast<std::uint64_t>(std::count(traj.begin(), traj.end(), '\n')) == r.poses_published + 1);
  const std::string health = readFile(out / "health.jsonl");
  REQUIRE(health.size() > 2);
  const std::size_t last = health.rfind('\n', health.size() - 2);
  CHECK(health.substr(last + 1).rfind("{\"event\":\"summary\"", 0) == 0);
  CHECK(health.find("\"mode\":\"gnss_stereo_inertial\"") != std::string::npos);
  // before the map is aligned with the fixes the health line says why there is no position yet
  const std::size_t waiting = health.find("\"mode\":\"stereo_inertial (waiting for the GNSS alignment)\"");
  CHECK(waiting != std::string::npos);
  CHECK(waiting < health.find("\"mode\":\"gnss_stereo_inertial\""));
  checkStereoHealth(health, r);

  // ---- accuracy: the live trajectory (stamps mapped back to the sequence's time) against the
  // ground truth, next to the deterministic offline run of the same SLAM on the same sequence
  const eval::Trajectory live_traj = eval::readTrajectory((out / "trajectory.tum").string(), eval::Format::kTum);
  REQUIRE(live_traj.size() == r.poses_published);
  const double live_ate = eval::computeApe(slamtest::groundTruth(), live_traj, eval::ApeOptions{}).stats.rmse;
  const slamtest::Run offline = slamtest::run(slam::FusionMode::kTight, {}, o.rig_tweak);
  const double offline_ate = slamtest::ate(offline.traj);
  std::cout << "HIL ATE " << live_ate << " m, offline (deterministic) ATE " << offline_ate << " m, ratio "
            << live_ate / offline_ate << "\n";
  CHECK(std::isfinite(live_ate));
  CHECK(live_ate < std::max(1.5 * offline_ate, offline_ate + 0.05));
  fs::remove_all(out);
}

TEST_CASE("furrow-run stops cleanly on SIGTERM with its outputs flushed", "[live][hil]") {
  const fs::path seq = slamtest::sequence();
  // furrow-run next to this test in the build tree (FURROW_RUN_EXE overrides: a cross build's
  // emulator wrapper, tests/CMakeLists.txt)
  const char* env_exe = std::getenv("FURROW_RUN_EXE");
  const fs::path exe = env_exe ? fs::path(env_exe)
                               : fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "runtime/live/furrow-run";
  REQUIRE(fs::exists(exe));
  const fs::path out = fs::temp_directory_path() / ("furrow_live_sigterm_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string config = std::string(FURROW_SOURCE_DIR "/configs/robot/rosario_like.yaml");
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    execl(exe.c_str(), exe.c_str(), "--config", config.c_str(), "--hil", seq.c_str(), "--duration", "60", "--out",
          out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::seconds(6));
  REQUIRE(::kill(pid, SIGTERM) == 0);
  const auto t0 = std::chrono::steady_clock::now();
  int status = 0;
  pid_t w = 0;
  while ((w = ::waitpid(pid, &status, WNOHANG)) == 0 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (w == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    FAIL("furrow-run did not stop within 20 s of SIGTERM");
  }
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(stop_s < 10.0);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  const std::string health = readFile(out / "health.jsonl");
  REQUIRE(health.size() > 2);
  const std::size_t last = health.rfind('\n', health.size() - 2);
  const std::string summary = health.substr(last + 1);
  CHECK(summary.rfind("{\"event\":\"summary\"", 0) == 0);
  CHECK(summary.find("\"stopped_by_signal\":true") != std::string::npos);
  CHECK(summary.find("\"clean_shutdown\":true") != std::string::npos);
  const std::string traj = readFile(out / "trajectory.tum");
  CHECK(std::count(traj.begin(), traj.end(), '\n') > 20);  // ~5 s of poses, each line complete
  CHECK(traj.back() == '\n');
  fs::remove_all(out);
}

TEST_CASE("furrow-run HIL: a dead IMU stops the pose output and the health line says why", "[live][hil]") {
  const fs::path seq = slamtest::sequence();
  const fs::path out = fs::temp_directory_path() / ("furrow_live_noimu_" + std::to_string(::getpid()));
  fs::remove_all(out);
  live::RunOptions o = shortHilRun(seq, out, 4.0);
  o.hil_imu_tweak = [](drivers::imu::Mpu9250Emulator& chip) { chip.who_am_i = 0x00; };  // not an MPU-9250: init fails
  const live::RunReport r = live::runLive(o);
  CHECK(r.clean_shutdown);
  CHECK(r.imu_samples == 0);
  CHECK(r.poses_published == 0);  // no pose without IMU
  CHECK(r.stereo_frames == 0);    // never fed: the IMU never covered a frame
  CHECK(r.frames_without_imu >= 30);  // ~4 s of 15 Hz minus the start delay and the 0.5 s wait
  CHECK(r.gnss_epochs >= 15);     // the other readers went on
  const std::string health = readFile(out / "health.jsonl");
  CHECK(health.find("\"mode\":\"no_imu: pose not published\"") != std::string::npos);
  CHECK(readFile(out / "run.jsonl").find("\"event\":\"imu_error\"") != std::string::npos);
  fs::remove_all(out);
}

namespace {
/// Every item a reader delivered was fed to the SLAM or counted as dropped: nothing was left
/// in a queue or waiting for IMU data when the run ended, and nothing was pushed after a queue
/// closed (the readers are joined before the queues close and drain).
void checkEverythingFedOrCounted(const live::RunReport& r) {
  for (const live::QueueStats* q : {&r.imu_queue, &r.gnss_queue, &r.stereo_queue}) {
    CHECK(q->rejected_closed == 0);
    CHECK(q->size == 0);
  }
  CHECK(r.imu_queue.popped + r.imu_queue.dropped == r.imu_queue.pushed);
  CHECK(r.gnss_queue.popped + r.gnss_queue.dropped == r.gnss_queue.pushed);
  // the driver's every sample and the receiver's every epoch (its last, flushed when the reader
  // stops, too) reached the queue
  CHECK(r.imu_queue.pushed == r.imu_driver.samples);
  CHECK(r.gnss_queue.pushed == r.gnss_epochs);
  CHECK(r.imu_samples + r.imu_queue.dropped == r.imu_driver.samples);
  CHECK(static_cast<std::uint64_t>(r.slam.gnss_fixes) == r.gnss_fixes);
  // the SLAM thread took every sample, fix and pair the live loop handed it, and processed all
  // of them before the SLAM finished
  CHECK(r.slam_queue.dropped == 0);
  CHECK(r.slam_queue.rejected_closed == 0);
  CHECK(r.slam_queue.size == 0);
  CHECK(r.slam_queue.popped == r.slam_queue.pushed);
  CHECK(r.slam_queue.pushed == r.imu_samples + r.gnss_fixes + r.stereo_frames);
  CHECK(r.slam_outputs_lost == 0);
  CHECK(static_cast<std::uint64_t>(r.slam.frames) <= r.stereo_frames);
  // stereo: fed, dropped from the queue or as stale, or dropped because no IMU data covered it
  CHECK(r.stereo_frames + r.frames_without_imu + r.stereo_queue.dropped == r.stereo_queue.pushed);
}
}  // namespace

TEST_CASE("furrow-run shutdown: what is queued when the run ends is fed to the SLAM or counted", "[live][hil]") {
  const fs::path seq = slamtest::sequence();
  const fs::path out = fs::temp_directory_path() / ("furrow_live_drain_" + std::to_string(::getpid()));
  SECTION("a run ended by its duration, mid-sequence: every IMU sample and GNSS epoch reaches the SLAM") {
    fs::remove_all(out);
    live::RunOptions o = shortHilRun(seq, out, 3.0);
    const live::RunReport r = live::runLive(o);
    std::cout << "drain (duration): " << live::reportJson(r) << "\n";
    CHECK(r.clean_shutdown);
    CHECK(r.imu_driver.samples > 200);
    CHECK(r.gnss_epochs >= 8);
    CHECK(r.stereo_frames >= 20);
    checkEverythingFedOrCounted(r);
    const std::string health = readFile(out / "health.jsonl");
    checkStereoHealth(health, r);
    // the last line's period ends when the readers stopped, mid-sequence: the camera was running
    const std::vector<std::string> lines = healthLines(health);
    INFO(lines.back());
    CHECK(sensorField(lines.back(), "stereo", "rate_hz") >= 5.0);
  }
  SECTION("a dead IMU: the pairs waiting for IMU data at the end are counted, not lost") {
    fs::remove_all(out);
    live::RunOptions o = shortHilRun(seq, out, 2.5);
    o.hil_imu_tweak = [](drivers::imu::Mpu9250Emulator& chip) { chip.who_am_i = 0x00; };
    const live::RunReport r = live::runLive(o);
    std::cout << "drain (dead IMU): " << live::reportJson(r) << "\n";
    CHECK(r.clean_shutdown);
    CHECK(r.stereo_frames == 0);
    // ~2 s of 15 Hz pairs, the last 0.5 s of them still waiting for IMU data when the run ended
    CHECK(r.stereo_queue.pushed >= 20);
    checkEverythingFedOrCounted(r);
  }
  fs::remove_all(out);
}

TEST_CASE("furrow-run HIL: a failing camera is retried with backoff, its error logged rate-limited", "[live][hil]") {
  const fs::path seq = slamtest::sequence();
  const fs::path out = fs::temp_directory_path() / ("furrow_live_badcam_" + std::to_string(::getpid()));
  fs::remove_all(out);
  struct Broken final : drivers::camera::FrameSource {
    std::atomic<int>* calls;
    std::optional<drivers::camera::RawFrame> next(int) override {
      ++*calls;
      throw Error("VIDIOC_DQBUF: No such device");
    }
  };
  std::atomic<int> calls{0};
  live::RunOptions o = shortHilRun(seq, out, 3.0);
  o.hil_camera_wrap = [&](std::unique_ptr<drivers::camera::FrameSource>) {
    auto b = std::make_unique<Broken>();
    b->calls = &calls;
    return std::unique_ptr<drivers::camera::FrameSource>(std::move(b));
  };
  const live::RunReport r = live::runLive(o);
  CHECK(r.clean_shutdown);
  CHECK(r.stereo_frames == 0);
  // retries 0.1, 0.2, 0.4, 0.8, 1.6 s apart: about 5 attempts in 3 s (not one per loop turn)
  CHECK(calls.load() >= 3);
  CHECK(calls.load() <= 8);
  CHECK(r.camera_errors == static_cast<std::uint64_t>(calls.load()));
  const std::string log = readFile(out / "run.jsonl");
  std::size_t lines = 0;
  for (std::size_t at = log.find("\"event\":\"camera_error\""); at != std::string::npos;
       at = log.find("\"event\":\"camera_error\"", at + 1))
    ++lines;
  CHECK(lines >= 2);
  CHECK(lines <= 4);  // the 1st, 2nd, 4th (8th) error of the streak
  CHECK(log.find("\"suppressed\":") != std::string::npos);
  CHECK(log.find("No such device") != std::string::npos);
  fs::remove_all(out);
}

TEST_CASE("furrow-run: NMEA published to a serial device is set raw at publish.nmea_baud", "[live][hil]") {
  const fs::path seq = slamtest::sequence();
  const fs::path out = fs::temp_directory_path() / ("furrow_live_nmeatty_" + std::to_string(::getpid()));
  fs::remove_all(out);
  // the "device": the slave side of a pty this test holds (a tty with a settable speed)
  int master = -1, slave = -1;
  char name[256] = {};
  REQUIRE(::openpty(&master, &slave, name, nullptr, nullptr) == 0);
  live::RunOptions o;
  o.robot = hilConfig(0);
  o.robot.publish.nmea = name;
  o.robot.publish.nmea_baud = 9600;
  o.hil_dir = seq;
  o.out = out;
  o.duration_s = 1.0;
  const live::RunReport r = live::runLive(o);
  CHECK(r.clean_shutdown);
  termios t{};
  REQUIRE(::tcgetattr(slave, &t) == 0);
  CHECK(::cfgetospeed(&t) == B9600);
  CHECK((t.c_lflag & ICANON) == 0);  // raw
  CHECK((t.c_oflag & OPOST) == 0);
  ::close(slave);
  ::close(master);
  fs::remove_all(out);
}

TEST_CASE("furrow-run HIL: the pty player's descriptors are close-on-exec", "[live][hil]") {
  // what children (furrow-run starts none, a program embedding it may) would inherit
  const auto openFds = [] {
    std::set<int> listed, fds;
    for (const auto& e : fs::directory_iterator("/proc/self/fd")) listed.insert(std::stoi(e.path().filename().string()));
    for (int fd : listed)
      if (::fcntl(fd, F_GETFD) >= 0) fds.insert(fd);  // not the listing's own, closed again
    return fds;
  };
  const std::set<int> before = openFds();
  live::NmeaPtyPlayer player({}, live::HilClock{}, 0, 0);
  REQUIRE(fs::exists(player.slavePath()));
  int fresh = 0;
  for (int fd : openFds()) {
    if (before.count(fd)) continue;
    const int flags = ::fcntl(fd, F_GETFD);
    INFO("fd " << fd << " -> " << fs::read_symlink("/proc/self/fd/" + std::to_string(fd)));
    CHECK((flags & FD_CLOEXEC) != 0);
    ++fresh;
  }
  CHECK(fresh >= 1);  // the pty master
}
