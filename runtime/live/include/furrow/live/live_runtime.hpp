#pragma once
/// @file
/// The live runtime behind `furrow-run`: one reader thread per device (GNSS serial → receiver,
/// MPU-9250 FIFO, stereo camera) pushing into a `BoundedQueue` each; the live loop (the calling
/// thread) that takes them, runs the navigator (navigator.hpp: the IMU-rate pose) and hands the
/// SLAM its input in time order (IMU samples as they come; GNSS fixes stamped on the monotonic
/// clock from their UTC time; a stereo pair only once the IMU data covers its time); the SLAM
/// on its own thread (slam_worker.hpp), so that tracking a frame never holds up the IMU-rate
/// output (in real-time mode; a deterministic run waits for a stalled SLAM); and the loop publishes every pose: NMEA 0183 (GGA/RMC/HDT) to a pty, device or file,
/// JSON lines over UDP, trajectory.tum; plus a health line every `publish.health_period_s`.
///
/// HIL mode (`RunOptions::hil_dir`) plays a generated sequence through the real drivers
/// (see hil.hpp); live mode opens the configured devices (serial GNSS, I2C + GPIO MPU-9250,
/// V4L2 cameras; rectified rigs only).
///
/// Outputs in `out` (created): trajectory.tum (T_W_B per published frame, flushed per line;
/// stamps on CLOCK_MONOTONIC, in HIL mode mapped back to the sequence's time so that it compares
/// with the sequence's ground truth and with `furrow-slam` on the same sequence),
/// published.nmea (every NMEA sentence published), health.jsonl (health lines, then a
/// "summary" line), run.jsonl (the SLAM's log), nmea_pty (slave path when publish.nmea is "pty").
/// With `RunOptions::record_dir` the streams are recorded as fed to the SLAM (recorder.hpp),
/// for `furrow-slam --euroc DIR` to replay.
#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "furrow/drivers/camera/frames.hpp"
#include "furrow/drivers/imu/mpu9250.hpp"
#include "furrow/drivers/imu/mpu9250_emulator.hpp"
#include "furrow/drivers/io/serial_port.hpp"
#include "furrow/slam/config.hpp"
#include "furrow/slam/system.hpp"

#include "furrow/live/bounded_queue.hpp"
#include "furrow/live/navigator.hpp"
#include "furrow/live/recorder.hpp"
#include "furrow/live/robot_config.hpp"
#include "furrow/live/udp_publisher.hpp"

namespace furrow::live {

/// Faults injected into a HIL run, each at a time after the sequence's first sample [s]
/// (fault-injection tests and bench/live/hil_faults.sh).
struct HilFaults {
  /// The GNSS receiver unplugged: its pty closed at `first` for `second` [s], then a new one
  /// behind the same device link (NmeaPtyPlayer::scheduleHangup).
  std::optional<std::pair<double, double>> gnss_hangup_s;
  /// `second` consecutive failed I2C transactions from `first` [s] (the MPU-9250 emulator).
  std::optional<std::pair<double, int>> i2c_errors;
  /// Both cameras deliver nothing from `first` for `second` [s] (frames lost, as a blinded or
  /// hung camera).
  std::optional<std::pair<double, double>> camera_drop_s;
};

/// What `runLive` runs.
struct RunOptions {
  RobotConfig robot;                ///< devices, mode, queues, outputs
  std::optional<std::filesystem::path> hil_dir;  ///< play this sequence instead of opening devices
  double duration_s = 0.0;          ///< stop after this much time [s] (0: until the end / a signal)
  std::filesystem::path out;        ///< output folder
  const std::atomic<bool>* stop = nullptr;  ///< set by a signal handler: shut down cleanly
  bool verbose = false;             ///< health lines on stderr too
  /// Record the sensor streams as fed to the SLAM into this folder (recorder.hpp; created, must
  /// not hold a recording already). Stamps: CLOCK_MONOTONIC live, the sequence's time in HIL mode.
  std::optional<std::filesystem::path> record_dir;
  /// Tracking waits for local mapping after each keyframe (`SystemOptions::deterministic`): the
  /// run's output then depends only on its input and its feed order, so that `furrow-slam
  /// --deterministic` replays a recording to the same trajectory. false (default): the
  /// mapper's BA yields to new keyframes, as a robot needs.
  bool deterministic = false;
  /// HIL: the rig changed before the SLAM starts (tests relax alignment thresholds).
  std::function<void(slam::RigConfig&)> rig_tweak;
  /// HIL: changes the emulated MPU-9250 before the driver opens it (fault injection in tests).
  std::function<void(drivers::imu::Mpu9250Emulator&)> hil_imu_tweak;
  /// HIL: replaces the left camera's frame source (gets the PNG source; fault injection in tests).
  /// A wrapped run does not end at the end of the sequence's images: set duration_s.
  std::function<std::unique_ptr<drivers::camera::FrameSource>(std::unique_ptr<drivers::camera::FrameSource>)>
      hil_camera_wrap;
  HilFaults hil_faults;  ///< HIL: faults injected mid-run
};

/// What a run did (also the "summary" line of health.jsonl, `reportJson`).
struct RunReport {
  std::uint64_t imu_samples = 0, gnss_fixes = 0, stereo_frames = 0;  ///< fed to the SLAM
  std::uint64_t frames_without_imu = 0;   ///< stereo pairs dropped: IMU never covered them
  std::uint64_t poses_published = 0;      ///< frames with a pose (trajectory.tum lines)
  std::uint64_t nmea_epochs = 0;          ///< NMEA epochs (GGA [+ RMC, HDT]) published from the navigator
  std::uint64_t geo_poses = 0;            ///< NMEA epochs with a position (quality > 0)
  std::uint64_t nav_published = 0;        ///< "nav" JSON lines sent (the IMU-propagated pose)
  Navigator::Stats nav;                   ///< the navigator's counters
  std::uint64_t nmea_sentences = 0;
  std::uint64_t nmea_dropped_bytes = 0;   ///< NMEA the pty/device consumer did not take (whole sentences)
  std::uint64_t udp_sent = 0, udp_failed = 0;  ///< UDP datagrams sent / failed
  std::uint64_t camera_errors = 0;        ///< camera read failures (retried with backoff, logged rate-limited)
  /// Reader → live-loop queues at the end (after the shutdown drain: nothing left queued).
  QueueStats imu_queue, gnss_queue, stereo_queue;
  Percentiles latency_ms;                 ///< exposure → publication over the whole run [ms]
  /// IMU sample stamp → publication of the navigator's pose for it (NMEA epoch or "nav" line),
  /// over the run's newest 65536 publications [ms]
  Percentiles nav_lag_ms;
  /// The hand-over to the SLAM thread (slam_worker.hpp): IMU samples, fixes and stereo pairs;
  /// `dropped`: refused when full (real-time mode only)
  QueueStats slam_queue;
  std::uint64_t slam_outputs_lost = 0;    ///< frames / fix verdicts the SLAM thread could not hand back (0 expected)
  drivers::imu::Mpu9250Stats imu_driver;  ///< the MPU-9250 driver's counters
  std::uint64_t gnss_epochs = 0, gnss_checksum_failures = 0;  ///< the GNSS receiver's epochs / bad checksums
  std::uint64_t hil_gnss_epochs_written = 0;  ///< HIL: NMEA epochs the pty player wrote
  std::uint64_t hil_gnss_hangups = 0;          ///< HIL: pty hang-ups injected
  std::uint64_t hil_camera_frames_dropped = 0; ///< HIL: frames the camera-drop fault swallowed
  drivers::io::SerialStats gnss_serial;        ///< the GNSS serial port's counters (opens = 1 + reconnections)
  /// The live loop stopped because `RunOptions::stop` was set.
  bool stopped_by_signal = false;
  bool clean_shutdown = false;            ///< every thread joined, outputs flushed and closed
  double wall_s = 0.0;                    ///< run time [s]
  std::string nmea_pty;                   ///< the pty slave path published to, if any
  slam::System::Stats slam;               ///< the SLAM's counters after finish()
  bool recording = false;                 ///< RunOptions::record_dir was set
  RecorderStats record;                   ///< the recording's counters after its finish()
};

/// Runs until the duration, the end of the HIL sequence or `stop`. Shutdown: the reader threads
/// are stopped and joined, everything still queued is fed to the SLAM (a stereo pair only if
/// the IMU data covers it, else counted in `frames_without_imu`), then the SLAM finishes and
/// the outputs are flushed. Throws furrow::InvalidInput for a bad configuration and
/// furrow::Error when a device or output cannot be opened.
RunReport runLive(const RunOptions& options);

/// One JSON line of a report (the "summary" line of health.jsonl).
std::string reportJson(const RunReport& r);

}  // namespace furrow::live
