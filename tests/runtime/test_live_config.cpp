// The robot configuration of furrow-run: the shipped configs load, and bad keys, types, ranges
// and unknown keys are refused with the file, line and key.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "furrow/common/error.hpp"
#include "furrow/drivers/io/serial_port.hpp"
#include "furrow/live/robot_config.hpp"

namespace fs = std::filesystem;
using furrow::live::loadRobotConfig;

namespace {
fs::path writeConfig(const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("furrow_robot_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream(p) << text;
  return p;
}
std::string errorOf(const std::string& text) {
  const fs::path p = writeConfig(text);
  try {
    loadRobotConfig(p);
  } catch (const furrow::InvalidInput& e) {
    fs::remove(p);
    return e.what();
  }
  fs::remove(p);
  return {};
}
}  // namespace

TEST_CASE("the shipped robot configs load", "[live][config]") {
  const fs::path dir = fs::path(FURROW_SOURCE_DIR) / "configs/robot";
  const auto a = loadRobotConfig(dir / "rosario_like.yaml");
  CHECK(a.name == "rosario_like");
  CHECK(a.mode == "tight");
  REQUIRE(a.rig.has_value());
  CHECK(fs::exists(*a.rig));
  CHECK(a.camera.width == 672);
  CHECK(a.publish.nmea == "pty");
  const auto z = loadRobotConfig(dir / "zed_reach_mpu9250.yaml");
  CHECK(z.camera.sbs);
  CHECK(z.camera.width == 1280);
  CHECK(z.camera.height == 720);
  CHECK(z.camera.fps == 15.0);
  CHECK(z.gnss.rate_hz == 5.0);
  CHECK(z.imu.rate_hz == 200.0);
  CHECK(z.imu.address == 0x68);
}

TEST_CASE("robot config defaults and validation", "[live][config]") {
  CHECK(errorOf("mode: vi\n").empty());
  const fs::path p = writeConfig("mode: loose\nqueue.imu: 500\n");
  const auto c = loadRobotConfig(p);
  fs::remove(p);
  CHECK(c.mode == "loose");
  CHECK(c.queue.imu == 500);
  CHECK(c.queue.stereo == 4);
  CHECK(c.gnss.baud == 115200);

  std::string e = errorOf("mode: vi\ngnss.baudrate: 9600\n");
  CHECK(e.find(":2: key 'gnss.baudrate': unknown key") != std::string::npos);
  e = errorOf("imu.rate_hz: 5000\n");
  CHECK(e.find("key 'imu.rate_hz': value 5000 is outside the plausible range [4, 1000] Hz") != std::string::npos);
  e = errorOf("gnss.baud: 12345\n");
  CHECK(e.find("key 'gnss.baud': value 12345 is not one of") != std::string::npos);
  e = errorOf("mode: fast\n");
  CHECK(e.find("key 'mode': 'fast' is not one of vi, loose, tight") != std::string::npos);
  e = errorOf("publish.udp_address: localhost\n");
  CHECK(e.find("not a numeric IPv4 address") != std::string::npos);
  e = errorOf("queue.stereo: many\n");
  CHECK(e.find("key 'queue.stereo': an integer is expected") != std::string::npos);
  e = errorOf("camera.left: /dev/video0\n");
  CHECK(e.find("key 'camera.right': missing") != std::string::npos);
  e = errorOf("gnss:\n  baud: 9600\n");
  CHECK(e.find("keys are flat") != std::string::npos);
  e = errorOf("mode: vi\nmode: tight\n");
  CHECK(e.find("appears twice") != std::string::npos);
  e = errorOf("publish.nmea_talker: gp\n");
  CHECK(e.find("two capital letters") != std::string::npos);
  e = errorOf("imu.gpio: 17\n");
  CHECK(e.find("is not chip:offset") != std::string::npos);
}

TEST_CASE("robot config: the published point, the output rates and the navigator", "[live][config]") {
  {
    const furrow::live::RobotConfig c = loadRobotConfig(writeConfig("mode: vi\n"));
    CHECK(c.publish.point == "antenna");
    CHECK_FALSE(c.publish.point_B_m);
    CHECK(c.publish.nmea_rate_hz == 10.0);
    CHECK(c.publish.nav_rate_hz == 50.0);
    CHECK(c.nav.max_inertial_s == 5.0);
  }
  {
    const furrow::live::RobotConfig c = loadRobotConfig(
        writeConfig("publish.point: 0.5,-0.25,1.5\npublish.nav_rate_hz: 0\nnav.visual_timeout_s: 1.0\n"));
    REQUIRE(c.publish.point_B_m);
    CHECK(*c.publish.point_B_m == furrow::Vec3<double>(0.5, -0.25, 1.5));
    CHECK(c.publish.nav_rate_hz == 0.0);
    CHECK(c.nav.visual_timeout_s == 1.0);
  }
  CHECK(loadRobotConfig(writeConfig("publish.point: body\n")).publish.point == "body");
  for (const char* bad : {"publish.point: 1,2\n", "publish.point: 1,2,3,4\n", "publish.point: x,0,0\n",
                          "publish.point: 1,,3\n", "publish.point: 0,0,nan\n", "publish.point: 0,0,1000\n",
                          "publish.point: antena\n"})
    CHECK(errorOf(bad).find("key 'publish.point': '") != std::string::npos);
  CHECK(errorOf("publish.nmea_rate_hz: 0\n").find("key 'publish.nmea_rate_hz': value 0 is outside") != std::string::npos);
  CHECK(errorOf("publish.nav_rate_hz: 5000\n").find("key 'publish.nav_rate_hz'") != std::string::npos);
  CHECK(errorOf("nav.max_inertial_s: -1\n").find("key 'nav.max_inertial_s'") != std::string::npos);
  CHECK(errorOf("nav.gnss_timeout: 2\n").find("unknown key") != std::string::npos);
}

TEST_CASE("robot config: the NMEA output's serial line speed", "[live][config]") {
  const fs::path p = writeConfig("publish.nmea_baud: 9600\n");
  const auto c = loadRobotConfig(p);
  fs::remove(p);
  CHECK(c.publish.nmea_baud == 9600);
  const std::string e = errorOf("publish.nmea_baud: 12345\n");
  CHECK(e.find(":1: key 'publish.nmea_baud': value 12345 is not one of") != std::string::npos);
}

TEST_CASE("robot config: the baud rates are the serial layer's", "[live][config]") {
  // every rate the drivers support, and only those (publish.nmea_baud also 0: keep the speed)
  for (int b : furrow::drivers::io::kSupportedBauds) {
    const fs::path p = writeConfig("gnss.baud: " + std::to_string(b) + "\npublish.nmea_baud: " + std::to_string(b) + "\n");
    const auto c = loadRobotConfig(p);
    fs::remove(p);
    CHECK(c.gnss.baud == b);
    CHECK(c.publish.nmea_baud == b);
  }
  CHECK(errorOf("publish.nmea_baud: 0\n").empty());
  const std::string list = "4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600";
  CHECK(errorOf("gnss.baud: 0\n").find("key 'gnss.baud': value 0 is not one of " + list) != std::string::npos);
  CHECK(errorOf("gnss.baud: 1200\n").find("value 1200 is not one of " + list) != std::string::npos);
  CHECK(errorOf("publish.nmea_baud: 1200\n").find("value 1200 is not one of 0, " + list) != std::string::npos);
}
