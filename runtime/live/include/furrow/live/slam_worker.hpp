#pragma once
/// @file
/// The SLAM on its own thread (furrow-run). The live loop hands the sensor data over in the
/// order the SLAM is to be fed, through one FIFO, and goes on serving the navigator (the
/// IMU-rate pose, NMEA, UDP) while a frame is tracked, instead of leaving the IMU samples of a
/// frame's tracking time queued and publishing them in a burst after it (in real-time mode;
/// a deterministic run may make the loop wait, below). The tracked frames and
/// the outcome of each fix come back through a second FIFO, in the order they happened.
///
/// `slam::System` is touched by the worker thread only (its front door is single-threaded);
/// other threads read its counters and geo-reference from a snapshot the worker takes after
/// every frame and fix.
///
/// Bounds: at most `max_stereo_in_flight` stereo pairs are handed over and not yet tracked (the
/// caller keeps the others, and applies its own drop policy to them); IMU samples and fixes
/// wait in a queue of `capacity` inputs. When it is full, a real-time worker refuses the new
/// input (counted in `inputStats().dropped`: a slow SLAM loses the newest samples, the
/// navigator has them all), and a deterministic one makes the caller wait (a deterministic run
/// loses nothing, so that its recording replays to the same trajectory).
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>
#include <variant>

#include "furrow/gnss/fix.hpp"
#include "furrow/imu/imu_sample.hpp"
#include "furrow/live/bounded_queue.hpp"
#include "furrow/slam/system.hpp"

namespace furrow::live {

class SlamWorker {
 public:
  /// A frame the SLAM tracked: its pose and the geo-reference right after it (none in vi mode).
  struct FrameDone {
    slam::FramePose pose;
    std::optional<slam::System::GeoReference> geo;
  };
  /// A fix the SLAM took (accepted) or refused at its door.
  struct FixDone {
    gnss::Fix fix;
    bool accepted = false;
  };
  using Output = std::variant<FrameDone, FixDone>;
  /// The SLAM's counters and geo-reference after the newest frame or fix.
  struct Snapshot {
    slam::System::Stats stats;
    std::optional<slam::System::GeoReference> geo;
  };

  struct Options {
    std::size_t capacity = 4096;          ///< IMU samples and fixes waiting [inputs]
    std::size_t max_stereo_in_flight = 1; ///< stereo pairs handed over and not yet tracked [pairs]
    bool deterministic = false;           ///< a full queue makes the caller wait (see the file comment)
    bool geo = true;                      ///< take the geo-reference (false in vi mode)
  };

  /// Starts the thread. The system's `on_frame` is taken over (frames come back as outputs).
  SlamWorker(slam::System& system, const Options& options);
  /// Without finish() (an exception in the caller): lets the worker process what is queued
  /// (at most one pair and `capacity` samples and fixes), joins it, and does not finish the SLAM.
  ~SlamWorker();
  SlamWorker(const SlamWorker&) = delete;
  SlamWorker& operator=(const SlamWorker&) = delete;

  /// Hand-over of an IMU sample or a fix (one caller thread, stamps in the SLAM's time base
  /// [ns]). False: refused (queue full in real-time mode, or the worker failed or finished).
  bool addImu(const imu::ImuSampled& s);
  /// As addImu.
  bool addGnss(const gnss::Fix& fix);
  /// Precondition: canTakeStereo(); then refused only when the worker failed or finished.
  bool addStereo(const slam::StereoImages& images);
  /// Fewer than max_stereo_in_flight pairs are handed over and not yet tracked.
  bool canTakeStereo() const { return stereo_in_flight_.load() < o_.max_stereo_in_flight; }

  /// The next output, if any (never waits).
  std::optional<Output> pop() { return out_.tryPop(); }

  /// Lets the worker process everything handed over and joins it, then `System::finish()` (on
  /// the caller's thread: the worker has ended). Rethrows what the SLAM threw on the worker, if
  /// it did. Idempotent.
  void finish();
  /// The SLAM threw on the worker (it stopped taking inputs; finish() rethrows it).
  bool failed() const { return failed_.load(); }

  /// The counters and geo-reference after the newest frame or fix the worker processed (after
  /// finish(): the System's final ones). Any thread.
  Snapshot snapshot() const;
  /// Outputs lost because the caller did not drain them (0 when it drains every turn).
  std::uint64_t outputsLost() const { return out_.stats().dropped; }
  /// The hand-over queue's counters (IMU samples, fixes and pairs; `dropped`: refused for room).
  QueueStats inputStats() const;

 private:
  using Input = std::variant<imu::ImuSampled, gnss::Fix, slam::StereoImages>;
  bool hand(Input&& in, std::size_t limit);
  void run();
  void takeSnapshot();

  slam::System& slam_;
  Options o_;
  BoundedQueue<Input> in_;
  BoundedQueue<Output> out_;
  std::atomic<std::size_t> stereo_in_flight_{0};
  std::atomic<bool> failed_{false};
  std::atomic<std::uint64_t> refused_{0};
  std::exception_ptr error_;  // written by the worker before failed_, read after the join
  mutable std::mutex snap_m_;
  Snapshot snap_;
  std::thread thread_;
  bool finished_ = false;
};

}  // namespace furrow::live
