#pragma once
/// @file
/// Recording of the sensor streams exactly as the live loop of `runLive` handed them to the SLAM
/// (`furrow-run --record DIR`), in the EuRoC/ASL layout `slam::loadAslDataset` reads, so that
/// `furrow-slam --euroc DIR` replays it:
///
///     DIR/furrow.yaml                 a copy of the rig file the SLAM ran with (the rig's
///                                     source; a rig changed in memory, RunOptions::rig_tweak,
///                                     is not written)
///     DIR/feed.csv                    "kind,t_ns" per line, kind imu|gnss|stereo: the order of
///                                     the hand-overs to the SLAM (addImu / addGnss / addStereo).
///                                     The live loop interleaves the sensors by arrival, not by
///                                     stamp; furrow-slam feeds a folder with a feed.csv in this
///                                     order (slam::AslSource), so a deterministic replay
///                                     repeats the live run exactly
///     DIR/mav0/imu0/data.csv          "t_ns,w_x,w_y,w_z [rad/s],a_x,a_y,a_z [m/s²]", %.17g
///                                     (doubles round-trip exactly)
///     DIR/mav0/imu0/sensor.yaml       the rig's IMU noise densities and rate
///     DIR/mav0/cam0/data.csv          "t_ns,<t_ns>.png"; cam1 the same stamps (the pair's
///                                     stamp, the left exposure, as the SLAM got it)
///     DIR/mav0/cam0/data/<t_ns>.png   the 8-bit grey image exactly as fed (lossless PNG)
///     DIR/mav0/cam{0,1}/sensor.yaml   the rig's rectified pinhole cameras (T_BS, intrinsics,
///                                     resolution, rate_hz; cam1 at +baseline along cam0's x)
///     DIR/gnss.csv                    the fixes as fed (after the runtime's UTC → monotonic
///                                     stamping and latency), the `slam/gnss_csv.hpp` format,
///                                     numbers %.17g. A fix earlier than the previous one is
///                                     not recorded (gnss.csv is time-ordered; the SLAM rejects
///                                     it anyway), counted in `gnss_out_of_order`
///     DIR/recording.json              written at the end: the counters below and whether the
///                                     recording is complete (nothing dropped, no write error)
///
/// Stamps are the recording's time base, chosen by the caller: `runLive` records
/// CLOCK_MONOTONIC [ns] live, and in HIL mode the sequence's time (`HilClock::toSeq`, as
/// trajectory.tum), so that a recording compares with the sequence's ground truth.
///
/// Threads: `imu`, `gnss` and `stereo` are called by the live loop and never block: they queue
/// the item for the recorder's own writer thread (`BoundedQueue`, drop-newest: the recording
/// keeps its beginning continuous); an item the full queue refuses is counted as dropped. The
/// samples (IMU, GNSS and a marker per stereo pair, in call order) share one queue; the images,
/// whose PNG encoding is the slow part, have their own, shorter one. A write error (disk full)
/// is counted, kept (the first message) and logged to the run log as a `record_error` event
/// (the 1st, 2nd, 4th, 8th, ... of them); the run goes on. A stereo pair is recorded whole or
/// not at all; `finish()` drains both queues, flushes and closes every file (errors checked),
/// takes the pairs a write error lost out of feed.csv (so that the rest still replays) and
/// writes recording.json.
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <variant>

#include "furrow/gnss/fix.hpp"
#include "furrow/imu/imu_sample.hpp"
#include "furrow/slam/config.hpp"
#include "furrow/slam/run_log.hpp"
#include "furrow/slam/sensor_source.hpp"

#include "furrow/live/bounded_queue.hpp"

namespace furrow::live {

/// Options of a `Recorder`.
struct RecorderOptions {
  /// IMU samples, GNSS fixes and stereo markers queued for the writer (8192: ~50 s at 142 Hz).
  std::size_t queue_samples = 8192;
  /// Stereo pairs queued for PNG encoding (32: ~2 s at 15 Hz, 16 MB at 672x376).
  std::size_t queue_frames = 32;
  /// PNG compression level 0..9 (lossless at every level; 1: fastest that still compresses).
  int png_compression = 1;
  /// Written into recording.json: "sequence" (HIL) or "monotonic" (live).
  std::string time_base = "monotonic";
};

/// Counters of a recording (a consistent snapshot).
struct RecorderStats {
  std::uint64_t imu = 0, gnss = 0, stereo = 0;  ///< written to the recording (feed.csv lines by kind)
  std::uint64_t imu_dropped = 0, gnss_dropped = 0, stereo_dropped = 0;  ///< refused by a full queue
  std::uint64_t gnss_out_of_order = 0;  ///< fixes not recorded: earlier than the previous fix
  std::uint64_t write_errors = 0;       ///< failed writes (a line, a PNG, a flush, a close)
  std::uint64_t bytes = 0;              ///< bytes written (CSV lines and PNG files)
  std::size_t samples_high_water = 0, frames_high_water = 0;  ///< of the two queues
  std::string first_error;              ///< the first write error's message (empty: none)
  /// Every item handed to the recorder was written.
  bool complete() const {
    return imu_dropped + gnss_dropped + stereo_dropped + gnss_out_of_order + write_errors == 0;
  }
};

/// The writer of a recording (see the file comment for the format and the threads).
class Recorder {
 public:
  /// Creates `dir` and its mav0 folders, writes the sensor.yaml files and furrow.yaml (a copy of
  /// `rig.source`) and opens the CSV files; the writer thread starts with `start()`. Throws
  /// furrow::Error naming the folder or file that cannot be created or written, and when
  /// `rig.source` is not a readable file. `log` (may be null, must outlive the recorder)
  /// receives the `record_error` events.
  Recorder(const std::filesystem::path& dir, const slam::RigConfig& rig, const RecorderOptions& options = {},
           slam::RunLog* log = nullptr);
  /// `finish()` if it was not called (errors are swallowed there).
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  /// Starts the writer thread. Items recorded before are queued (or dropped when a queue is full).
  void start();

  /// One IMU sample as fed to the SLAM (stamp in the recording's time base [ns]). Never blocks.
  void imu(const imu::ImuSampled& s);
  /// One GNSS fix as fed to the SLAM (stamp in the recording's time base [ns]). Never blocks.
  void gnss(const gnss::Fix& f);
  /// One stereo pair as fed to the SLAM (stamp in the recording's time base [ns]; grey
  /// CV_8UC1 images, copied here). Never blocks.
  void stereo(const slam::StereoImages& st);

  /// Stops accepting items, lets the writer drain both queues, joins it, flushes and closes
  /// every file and writes recording.json. Idempotent: later calls return the same counters.
  /// Write errors are counted, not thrown.
  RecorderStats finish();
  /// The counters so far.
  RecorderStats stats() const;
  /// The recording's folder.
  const std::filesystem::path& dir() const { return dir_; }

 private:
  struct Marker {  ///< a stereo pair's place in the feed order (its images are in frames_q_)
    TimeNs t_ns = 0;
  };
  using Sample = std::variant<imu::ImuSampled, gnss::Fix, Marker>;
  struct File {
    std::filesystem::path path;
    std::FILE* f = nullptr;
  };

  void run();

  void runLoop();
  void writeSample(const Sample& s);
  void writeFrame(const slam::StereoImages& st);
  void writeLine(File& file, const std::string& line);
  bool writePng(const std::filesystem::path& path, const cv::Mat& image);
  void flushAll();
  void error(const std::string& what);
  bool closeFile(File& file);
  void dropLostPairsFromFeed();

  std::filesystem::path dir_;
  RecorderOptions opt_;
  slam::RunLog* log_;
  BoundedQueue<Sample> samples_q_;
  BoundedQueue<slam::StereoImages> frames_q_;
  File feed_, imu_, gnss_, cam0_, cam1_;
  std::thread thread_;
  std::atomic<bool> started_{false};
  bool finished_ = false;
  std::mutex finish_m_;
  mutable std::mutex stats_m_;
  RecorderStats stats_;  ///< written counts, errors, bytes (guarded by stats_m_)
  std::uint64_t imu_dropped_ = 0, gnss_dropped_ = 0, stereo_dropped_ = 0;  ///< live loop side (guarded by stats_m_)
  TimeNs last_gnss_ns_ = 0;
  bool have_gnss_ = false;
  std::set<TimeNs> lost_pairs_;  ///< stamps of the pairs a write error lost (writer thread)
};

/// One JSON object of the counters ({"imu":..,...,"complete":true}).
std::string recorderStatsJson(const RecorderStats& s);

}  // namespace furrow::live
