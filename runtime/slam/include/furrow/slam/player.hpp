#pragma once
/// @file
/// The dataset player: feeds a `SensorSource` into the SLAM (`System`, or any event sink),
/// either as fast as possible or paced like a live robot.
///
/// - Deterministic mode: every event is delivered, in stream order, without waiting; with a
///   deterministic `System` the same input gives the same output.
/// - Real-time mode: event k is delivered at wall time w0 + (t_k − t0) / speed on
///   `std::chrono::steady_clock` (w0, t0: wall time and stamp of the first event). When the
///   sink is slower than that, a stereo pair whose stamp the playback is already behind by more
///   than one frame period, (now − w0)·speed − (t_k − t0) > frame_period, is dropped (not
///   delivered) and counted, as a robot drops camera frames; IMU and GNSS are never dropped.
///
/// Defined behaviour for bad streams (never fatal): an event not later than the previous one of
/// its sensor is skipped; a `SourceProblem` is not delivered; an event the sink rejects with
/// `furrow::InvalidInput` is skipped. Each is counted and written to the run log as
///
///     {"event":"source_problem","kind":"out_of_order|unreadable|rejected","t_ns":...,"message":"..."}
///
/// Progress: a one-line bar on the given stream (frames done/expected, rate [frames/s],
/// estimated time left), redrawn at most 5 times per second, shown when the stream is a
/// terminal (stderr on a tty) or when forced; the one-line summary of `summaryText()` is always
/// printed at the end of `run()`.

#include <atomic>
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>

#include "furrow/slam/run_log.hpp"
#include "furrow/slam/sensor_source.hpp"
#include "furrow/slam/system.hpp"

namespace furrow::slam {

struct PlayerOptions {
  /// false: deterministic (every event, no waiting); true: paced by the stamps (see above).
  bool realtime = false;
  /// Real-time factor of the pacing (2: twice as fast as recorded); > 0.
  double speed = 1.0;
  /// Nominal stereo frame period [ns] (1/Camera.fps); the drop threshold of real-time mode.
  /// Required (> 0) in real-time mode.
  TimeNs frame_period_ns = 0;
  enum class Progress : std::uint8_t { kAuto, kAlways, kNever };
  /// kAuto: the bar only when the progress stream is std::cerr and stderr is a terminal.
  Progress progress = Progress::kAuto;
  /// Where the bar and the summary go (nullptr: std::cerr).
  std::ostream* progress_out = nullptr;
  /// Set to true (e.g. from a signal handler) to stop the playback after the current event.
  const std::atomic<bool>* stop = nullptr;
};

/// What the playback did.
struct PlayerStats {
  std::int64_t events = 0;           ///< events read from the source
  std::int64_t imu = 0, gnss = 0;    ///< IMU samples and GNSS fixes delivered
  std::int64_t frames = 0;           ///< stereo pairs delivered
  std::int64_t frames_dropped = 0;   ///< stereo pairs dropped by real-time pacing
  std::int64_t out_of_order = 0;     ///< events skipped for their time stamp
  std::int64_t source_problems = 0;  ///< SourceProblem events (unreadable records)
  std::int64_t rejected = 0;         ///< events the sink rejected (furrow::InvalidInput)
  double wall_s = 0;                 ///< wall time of run() [s]
  double data_s = 0;                 ///< stamp span of the delivered events [s]
  bool stopped = false;              ///< ended by the stop flag
};

// ---- run summaries ---------------------------------------------------------------------------
// The one home of the end-of-run summary lines (log keys and printed text) of the player and of
// the SLAM, shared by `Player::run` and the furrow-slam command.

/// Appends the playback counts to a log line, keys in this order: frames (stereo pairs
/// delivered), frames_dropped, imu, gnss, out_of_order, source_problems, rejected, stopped. No
/// wall times, so that deterministic runs give identical logs.
JsonLine& addSummary(JsonLine& line, const PlayerStats& s);

/// Appends the SLAM counters of `System::stats()` to a log line, keys in this order: frames
/// (processed), keyframes, map_points, resets, imu_initialised, gnss_fixes, gnss_rejected,
/// gnss_attached, gnss_unattached, gnss_factor_uses, gnss_gated (meanings in `System::Stats`).
JsonLine& addSummary(JsonLine& line, const System::Stats& s);

/// The playback in one line of text:
/// "deterministic: 300 frames in 41.2 s (7.3 frames/s, 0.49x real time), 0 dropped, 4001 IMU,
/// 100 GNSS, 0 source problems, 0 out of order, 0 rejected" (", stopped" when stopped);
/// "real-time: ..." in real-time mode. Rates are 0 when no wall time elapsed.
std::string summaryText(const PlayerStats& s, bool realtime);

/// The map in one line of text: "map: 25 keyframes, 1830 map points, 0 resets, IMU initialised"
/// and, unless `mode` is kVi, ", GNSS 40/100 fixes attached" (gnss_attached / gnss_fixes).
std::string summaryText(const System::Stats& s, FusionMode mode);

class Player {
 public:
  /// Receives every delivered event.
  using Sink = std::function<void(const SensorEvent&)>;

  /// Plays `source` into `sink`. `log` (may be null) receives the source_problem lines and a
  /// final `{"event":"player",...}` line with the counts (no wall times, so that deterministic
  /// runs give identical logs). Throws `furrow::InvalidInput` for a speed ≤ 0 or, in real-time
  /// mode, a frame period ≤ 0.
  Player(SensorSource& source, Sink sink, const PlayerOptions& options, RunLog* log = nullptr);
  /// Plays `source` into `system` (`System::add`); `System::finish()` is left to the caller.
  Player(SensorSource& source, System& system, const PlayerOptions& options, RunLog* log = nullptr)
      : Player(source, [&system](const SensorEvent& e) { system.add(e); }, options, log) {}

  /// Plays the whole stream (until its end or the stop flag) and prints the summary line.
  /// Exceptions of the sink other than `furrow::InvalidInput` propagate.
  PlayerStats run();

 private:
  void problem(const char* kind, TimeNs t_ns, const std::string& message);
  void drawProgress(bool final_draw);

  SensorSource& source_;
  Sink sink_;
  PlayerOptions opt_;
  RunLog* log_;
  PlayerStats stats_;
  bool show_bar_ = false;
  std::int64_t expected_ = 0;
  double last_draw_s_ = -1.0;
  double elapsed_s_ = 0.0;
};

}  // namespace furrow::slam
