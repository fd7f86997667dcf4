#include "furrow/live/robot_config.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>

#include "furrow/common/error.hpp"
#include "furrow/drivers/io/serial_port.hpp"
#include "furrow/slam/yaml_keys.hpp"

namespace furrow::live {
namespace fs = std::filesystem;

namespace {
using drivers::io::kSupportedBauds;
// publish.nmea_baud may also be 0: the device keeps the speed it has (stty, udev).
constexpr auto kBaudsOrKeep = [] {
  std::array<int, kSupportedBauds.size() + 1> a{};  // a[0] = 0
  std::copy(kSupportedBauds.begin(), kSupportedBauds.end(), a.begin() + 1);
  return a;
}();
}  // namespace

RobotConfig loadRobotConfig(const fs::path& file) {
  if (!fs::is_regular_file(file)) throw InvalidInput(file.string() + ": no such file");
  slam::YamlKeys k(file, slam::loadYamlFile(file), /*scalars_only=*/true);
  RobotConfig c;
  c.source = file;
  c.name = k.text("name", file.stem().string());
  c.mode = k.text("mode", c.mode);
  if (c.mode != "vi" && c.mode != "loose" && c.mode != "tight") k.failKey("mode", "'" + c.mode + "' is not one of vi, loose, tight");
  if (k.has("rig")) {
    const fs::path r = k.text("rig", "");
    if (r.empty()) k.failKey("rig", "empty path");
    c.rig = r.is_absolute() ? r : file.parent_path() / r;
  }
  c.gnss.device = k.text("gnss.device", c.gnss.device);
  c.gnss.baud = k.oneOf("gnss.baud", c.gnss.baud, kSupportedBauds);
  c.gnss.rate_hz = k.number("gnss.rate_hz", c.gnss.rate_hz, 0.1, 100.0, "Hz");
  c.gnss.latency_ms = k.number("gnss.latency_ms", c.gnss.latency_ms, 0.0, 1000.0, "ms");
  c.imu.i2c = k.text("imu.i2c", c.imu.i2c);
  c.imu.address = k.oneOf("imu.address", c.imu.address, {0x68, 0x69});
  c.imu.gpio = k.text("imu.gpio", c.imu.gpio);
  if (c.imu.gpio.find(':') == std::string::npos) k.failKey("imu.gpio", "'" + c.imu.gpio + "' is not chip:offset");
  c.imu.rate_hz = k.number("imu.rate_hz", c.imu.rate_hz, 4.0, 1000.0, "Hz");
  c.imu.gyro_dps = k.oneOf("imu.gyro_dps", c.imu.gyro_dps, {250, 500, 1000, 2000});
  c.imu.accel_g = k.oneOf("imu.accel_g", c.imu.accel_g, {2, 4, 8, 16});
  c.camera.left = k.text("camera.left", c.camera.left);
  c.camera.right = k.text("camera.right", c.camera.right);
  c.camera.sbs = k.boolean("camera.sbs", c.camera.sbs);
  c.camera.width = k.integer("camera.width", c.camera.width, 16, 8192);
  c.camera.height = k.integer("camera.height", c.camera.height, 16, 8192);
  c.camera.fps = k.number("camera.fps", c.camera.fps, 1.0, 240.0, "Hz");
  if (!c.camera.sbs && c.camera.right.empty() && k.has("camera.left"))
    k.failKey("camera.right", "missing: two devices are needed unless camera.sbs is true");
  c.queue.imu = k.integer("queue.imu", c.queue.imu, 16, 1'000'000);
  c.queue.gnss = k.integer("queue.gnss", c.queue.gnss, 2, 100'000);
  c.queue.stereo = k.integer("queue.stereo", c.queue.stereo, 1, 1000);
  c.publish.nmea = k.text("publish.nmea", c.publish.nmea);
  c.publish.nmea_baud = k.oneOf("publish.nmea_baud", c.publish.nmea_baud, kBaudsOrKeep);
  c.publish.nmea_talker = k.text("publish.nmea_talker", c.publish.nmea_talker);
  if (c.publish.nmea_talker.size() != 2 || !std::isupper(static_cast<unsigned char>(c.publish.nmea_talker[0])) ||
      !std::isupper(static_cast<unsigned char>(c.publish.nmea_talker[1])))
    k.failKey("publish.nmea_talker", "two capital letters expected (GP, GN, ...)");
  c.publish.geoid_sep_m = k.number("publish.geoid_sep_m", c.publish.geoid_sep_m, -120.0, 120.0, "m");
  c.publish.udp_address = k.text("publish.udp_address", c.publish.udp_address);
  in_addr a{};
  if (inet_pton(AF_INET, c.publish.udp_address.c_str(), &a) != 1)
    k.failKey("publish.udp_address", "'" + c.publish.udp_address + "' is not a numeric IPv4 address");
  c.publish.udp_port = k.integer("publish.udp_port", c.publish.udp_port, 0, 65535);
  c.publish.health_period_s = k.number("publish.health_period_s", c.publish.health_period_s, 0.1, 3600.0, "s");
  c.publish.point = k.text("publish.point", c.publish.point);
  if (c.publish.point != "antenna" && c.publish.point != "body") {
    // "x,y,z": three finite numbers [m], comma-separated
    Vec3<double> v;
    std::size_t at = 0;
    bool ok = true;
    for (int i = 0; i < 3 && ok; ++i) {
      const std::size_t end = i < 2 ? c.publish.point.find(',', at) : c.publish.point.size();
      if (end == std::string::npos) {
        ok = false;
        break;
      }
      const std::string f = c.publish.point.substr(at, end - at);
      char* stop = nullptr;
      v[i] = std::strtod(f.c_str(), &stop);
      ok = !f.empty() && stop && *stop == '\0' && std::isfinite(v[i]) && std::abs(v[i]) <= 100.0;
      at = end + 1;
    }
    if (!ok) k.failKey("publish.point", "'" + c.publish.point + "' is not antenna, body or x,y,z in metres (|x| <= 100)");
    c.publish.point_B_m = v;
  }
  c.publish.nmea_rate_hz = k.number("publish.nmea_rate_hz", c.publish.nmea_rate_hz, 1.0, 50.0, "Hz");
  c.publish.nav_rate_hz = k.number("publish.nav_rate_hz", c.publish.nav_rate_hz, 0.0, 1000.0, "Hz");
  c.nav.visual_timeout_s = k.number("nav.visual_timeout_s", c.nav.visual_timeout_s, 0.05, 60.0, "s");
  c.nav.gnss_timeout_s = k.number("nav.gnss_timeout_s", c.nav.gnss_timeout_s, 0.1, 60.0, "s");
  c.nav.max_inertial_s = k.number("nav.max_inertial_s", c.nav.max_inertial_s, 0.1, 600.0, "s");
  c.hil.gnss_latency_ms = k.number("hil.gnss_latency_ms", c.hil.gnss_latency_ms, 0.0, 1000.0, "ms");
  c.hil.start_delay_s = k.number("hil.start_delay_s", c.hil.start_delay_s, 0.0, 60.0, "s");
  k.rejectUnknown({}, " (see runtime/live/include/furrow/live/robot_config.hpp)");
  return c;
}

}  // namespace furrow::live
