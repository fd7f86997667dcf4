#pragma once
/// @file
/// The robot configuration of `furrow-run` (configs/robot/NAME.yaml): which devices to open,
/// the SLAM mode and rig, queue capacities, what to publish where. A flat YAML mapping of dotted
/// keys; every key is validated (type, plausible range with its unit), unknown keys are refused,
/// and errors name the file, the line and the key (furrow::InvalidInput).
///
/// | key | default | meaning |
/// |---|---|---|
/// | `name` | file stem | robot name (logs) |
/// | `mode` | tight | vi \| loose \| tight (`furrow-slam --mode`) |
/// | `rig` | — | SLAM rig YAML, relative to this file (live mode; `--hil` uses the sequence's furrow.yaml) |
/// | `gnss.device` | /dev/gnss0 | serial device of the receiver |
/// | `gnss.baud` | 115200 | [bit/s] (one of `drivers::io::kSupportedBauds`: 4800 ... 921600) |
/// | `gnss.rate_hz` | 5 | nominal epoch rate [Hz] (health) |
/// | `gnss.latency_ms` | 50 | least delay from measurement to the first byte of an epoch [ms] |
/// | `imu.i2c` | /dev/i2c-1 | I2C adapter of the MPU-9250 |
/// | `imu.address` | 104 (0x68) | 7-bit I2C address (104 or 105) |
/// | `imu.gpio` | gpiochip0:17 | data-ready line "chip:offset" |
/// | `imu.rate_hz` | 200 | output data rate [Hz] (4..1000) |
/// | `imu.gyro_dps` | 500 | full scale 250 \| 500 \| 1000 \| 2000 [deg/s] |
/// | `imu.accel_g` | 4 | full scale 2 \| 4 \| 8 \| 16 [g] |
/// | `camera.left`, `camera.right` | /dev/video0, "" | V4L2 devices (right empty with `camera.sbs`) |
/// | `camera.sbs` | false | one side-by-side device (ZED) |
/// | `camera.width`, `camera.height` | 1280, 720 | per eye [px] |
/// | `camera.fps` | 15 | [Hz] |
/// | `queue.imu`, `queue.gnss`, `queue.stereo` | 2000, 64, 4 | reader → live-loop queue capacities [items] (drop-oldest); `queue.imu + queue.gnss` also sizes the hand-over to the SLAM thread (slam_worker.hpp) |
/// | `publish.nmea` | "" | "" none, "pty" a new pseudo-terminal (its slave path in OUT/nmea_pty), or a device / file path |
/// | `publish.nmea_baud` | 0 | line speed when `publish.nmea` is a serial device [bit/s] (`drivers::io::kSupportedBauds`, or 0: keep the device's) |
/// | `publish.nmea_talker` | GP | talker id of the sentences |
/// | `publish.geoid_sep_m` | 0 | geoid separation written in GGA [m] |
/// | `publish.udp_address` | 127.0.0.1 | JSON lines destination (numeric IPv4) |
/// | `publish.udp_port` | 0 | destination port (0: no UDP) |
/// | `publish.health_period_s` | 1 | health line period [s] |
/// | `publish.point` | antenna | the point whose position NMEA and the "nav" JSON lines give: `antenna` (the rig's GNSS.lever_arm_m, where a receiver would say it is), `body` (the IMU), or "x,y,z" in the body frame [m] |
/// | `publish.nmea_rate_hz` | 10 | NMEA epochs (GGA, RMC, HDT) per second, from the navigator [Hz] (1..50) |
/// | `publish.nav_rate_hz` | 50 | "nav" JSON lines (the IMU-propagated pose) per second over UDP [Hz] (0 none, ..1000; at most the IMU rate: a line goes out after an IMU sample, on its time) |
/// | `nav.visual_timeout_s` | 0.5 | no tracked frame for this long: the navigator leaves visual mode [s] |
/// | `nav.gnss_timeout_s` | 2 | GNSS-inertial needs a fix applied within this [s] |
/// | `nav.max_inertial_s` | 5 | IMU-only dead reckoning publishes a pose for at most this [s] |
/// | `hil.gnss_latency_ms` | 50 | HIL: delay the pty player adds between an epoch's time and its bytes [ms] |
/// | `hil.start_delay_s` | 0.5 | HIL: monotonic time between start and the sequence's first sample [s] |
#include <filesystem>
#include <optional>
#include <string>

#include "furrow/common/types.hpp"

namespace furrow::live {

/// A robot configuration (the key table above; defaults as listed there).
struct RobotConfig {
  std::filesystem::path source;  ///< the file this was read from
  std::string name;              ///< robot name (logs)
  std::string mode = "tight";    ///< vi | loose | tight
  std::optional<std::filesystem::path> rig;  ///< absolute or relative to the working directory

  struct Gnss {
    std::string device = "/dev/gnss0";  ///< serial device of the receiver
    int baud = 115200;                  ///< [bit/s]
    double rate_hz = 5.0;               ///< nominal epoch rate [Hz]
    double latency_ms = 50.0;           ///< least delay measurement → first byte of an epoch [ms]
  } gnss;  ///< the GNSS receiver
  struct Imu {
    std::string i2c = "/dev/i2c-1";     ///< I2C adapter
    int address = 0x68;                 ///< 7-bit I2C address (0x68 or 0x69)
    std::string gpio = "gpiochip0:17";  ///< data-ready line "chip:offset"
    double rate_hz = 200.0;             ///< output data rate [Hz]
    int gyro_dps = 500;                 ///< gyro full scale [deg/s]
    int accel_g = 4;                    ///< accelerometer full scale [g]
  } imu;  ///< the MPU-9250
  struct Camera {
    std::string left = "/dev/video0", right;  ///< V4L2 devices (right empty with `sbs`)
    bool sbs = false;                         ///< one side-by-side device
    int width = 1280, height = 720;           ///< per eye [px]
    double fps = 15.0;                        ///< [Hz]
  } camera;  ///< the stereo camera
  struct Queues {
    int imu = 2000, gnss = 64, stereo = 4;  ///< capacities [items]
  } queue;  ///< reader → live-loop queues (drop-oldest); imu + gnss: the SLAM thread's hand-over too
  struct Publish {
    std::string nmea;                        ///< "" none, "pty", or a device / file path
    int nmea_baud = 0;  ///< [bit/s], when `nmea` is a serial device (0: keep its speed; raw mode is set either way)
    std::string nmea_talker = "GP";          ///< talker id of the sentences
    double geoid_sep_m = 0.0;                ///< geoid separation written in GGA [m]
    std::string udp_address = "127.0.0.1";   ///< JSON lines destination (numeric IPv4)
    int udp_port = 0;                        ///< destination port (0: no UDP)
    double health_period_s = 1.0;            ///< health line period [s]
    std::string point = "antenna";           ///< "antenna", "body" or "x,y,z" [m] (body frame)
    std::optional<Vec3<double>> point_B_m;   ///< the "x,y,z" of `point` [m], parsed
    double nmea_rate_hz = 10.0;              ///< NMEA epochs per second [Hz]
    double nav_rate_hz = 50.0;               ///< "nav" JSON lines per second [Hz] (0: none)
  } publish;  ///< outputs
  struct Nav {
    double visual_timeout_s = 0.5;  ///< [s] (live::NavigatorOptions)
    double gnss_timeout_s = 2.0;    ///< [s]
    double max_inertial_s = 5.0;    ///< [s]
  } nav;  ///< the published pose between and without SLAM frames (navigator.hpp)
  struct Hil {
    double gnss_latency_ms = 50.0;  ///< delay the pty player adds to an epoch [ms]
    double start_delay_s = 0.5;     ///< monotonic time from start to the first sample [s]
  } hil;  ///< hardware-in-the-loop playback
};

/// Reads and validates a robot configuration; throws furrow::InvalidInput.
RobotConfig loadRobotConfig(const std::filesystem::path& file);

}  // namespace furrow::live
