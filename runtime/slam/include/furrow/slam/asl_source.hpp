#pragma once
/// @file
/// `AslSource`: an EuRoC/ASL folder (real EuRoC or `furrow-sim` output) as a `SensorSource`.
///
/// The IMU samples, the stereo pairs and the GNSS fixes (`DIR/gnss.csv` when present, or a
/// given file) are merged into one stream in non-decreasing time order; at equal stamps IMU
/// comes before GNSS and GNSS before the stereo pair, so that a frame's IMU data is complete
/// when the frame arrives. The images are read lazily, one pair per `next()`, as 8-bit grey (a
/// colour image is converted); only file paths are held in memory.
///
/// A pair whose image is missing, unreadable, or of another size than the calibration becomes
/// a `SourceProblem` (with its stamp and the file) and the stream goes on. Pairs that
/// `loadAslDataset` could not match (an image with no partner in the other camera) are reported
/// once, as a `SourceProblem` with t_ns = 0 before the first event.
///
///     slam::AslSource src("/data/V1_01_easy");
///     while (auto e = src.next()) system.add(*e);
///
/// Feed order: a folder with a `feed.csv` (a `furrow-run --record` recording,
/// runtime/live/include/furrow/live/recorder.hpp) is delivered in the order that file gives,
/// the order in which the live SLAM thread was fed (by arrival, not by stamp), instead of the
/// merge by time. Each of its lines "kind,t_ns" (kind imu|gnss|stereo) names the next event:
/// the next IMU sample of mav0/imu0, fix of the GNSS file or pair of mav0/cam0+cam1 with exactly
/// that stamp (per kind the lines follow the data's order). A line that names an event the
/// data does not have, is malformed, or goes back in time within its kind is a
/// `furrow::InvalidInput` "feed.csv:LINE: ..." at construction. Events of the data that the
/// feed does not name (a recording whose writer dropped a line) are not delivered; their number
/// is reported once, as a `SourceProblem` with t_ns = 0 before the first event. In feed order
/// `stop_after_last_frame` does not apply (the feed ends the stream), `max_frames` ends it
/// after the N-th pair, and with `disable_gnss` the gnss lines are skipped.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "furrow/slam/asl_dataset.hpp"
#include "furrow/slam/sensor_source.hpp"

namespace furrow::slam {

/// The kind of a feed.csv line: which call of the SLAM it stands for.
enum class FeedKind : std::uint8_t {
  kImu,     ///< "imu": System::addImu
  kGnss,    ///< "gnss": System::addGnss
  kStereo,  ///< "stereo": System::addStereo
};

/// One line of a feed.csv.
struct FeedEntry {
  FeedKind kind = FeedKind::kImu;
  TimeNs t_ns = 0;        ///< the event's stamp [ns]
  std::size_t line = 0;   ///< line number in the file (1-based)
};

/// Parses one data line "kind,t_ns" of a feed.csv (kind imu|gnss|stereo, t_ns a decimal
/// integer [ns], spaces around fields allowed). `where` ("file:line") prefixes every error;
/// throws `furrow::InvalidInput` for any other content.
FeedEntry parseFeedLine(const std::string& line, const std::string& where);

/// Reads a feed.csv (lines starting with '#' and empty lines skipped). Strict: a malformed line
/// (`parseFeedLine`), or an imu or stereo stamp not after the previous one of its kind, or a
/// gnss stamp before the previous one, is a `furrow::InvalidInput` starting "file:line:".
std::vector<FeedEntry> loadFeedCsv(const std::filesystem::path& file);

struct AslSourceOptions {
  /// GNSS fixes: nullopt → `DIR/gnss.csv` if that file exists (else none); a path → that file
  /// (it must exist).
  std::optional<std::filesystem::path> gnss_file;
  /// Deliver no GNSS at all (`gnss_file` and `DIR/gnss.csv` are not read).
  bool disable_gnss = false;
  /// Deliver only the first `max_frames` stereo pairs (0: all).
  std::int64_t max_frames = 0;
  /// End the stream with the last delivered stereo pair (IMU and GNSS after it are dropped;
  /// EuRoC excerpts carry the whole flight's IMU).
  bool stop_after_last_frame = true;
  /// Feed order (see the file comment): nullopt → `DIR/feed.csv` if that file exists (else the
  /// merge by time); a path → that file (it must exist).
  std::optional<std::filesystem::path> feed_file;
  /// Ignore any feed.csv: merge by time.
  bool ignore_feed = false;
  /// Options of the folder reader (ground truth is not needed by the stream).
  AslOptions asl{.max_pair_dt_ns = 1'000'000, .load_ground_truth = false};
};

class AslSource : public SensorSource {
 public:
  /// Reads the folder's index files (`loadAslDataset`) and the GNSS file. Throws
  /// `furrow::InvalidInput` naming the file (and line) when one is missing or malformed, or when
  /// the folder has no stereo pair.
  explicit AslSource(const std::filesystem::path& root, const AslSourceOptions& options = {});

  std::optional<SensorEvent> next() override;
  /// Stereo pairs the stream delivers (including those that will turn out unreadable).
  std::int64_t expectedFrames() const override { return static_cast<std::int64_t>(frames_end_); }

  /// The folder's index (cameras, frame records, IMU samples).
  const AslDataset& dataset() const { return ds_; }
  /// The GNSS fixes the stream delivers (empty when there are none).
  const std::vector<gnss::Fix>& gnssFixes() const { return gnss_; }
  /// The GNSS file that was read, if any.
  const std::optional<std::filesystem::path>& gnssFile() const { return gnss_file_; }
  /// The feed.csv whose order the stream follows, if any.
  const std::optional<std::filesystem::path>& feedFile() const { return feed_file_; }
  /// Feed order: events of the data the feed does not name (not delivered).
  std::size_t eventsNotInFeed() const { return not_in_feed_; }

 private:
  SensorEvent readPair(const StereoFrameRecord& rec) const;
  void resolveFeed(const std::filesystem::path& file, bool gnss_disabled, std::int64_t max_frames);

  AslDataset ds_;
  std::vector<gnss::Fix> gnss_;
  std::optional<std::filesystem::path> gnss_file_;
  std::size_t frames_end_ = 0;   ///< number of frame records delivered
  bool stop_after_last_ = true;
  std::size_t i_imu_ = 0, i_gnss_ = 0, i_frame_ = 0;
  bool unpaired_reported_ = false;
  // feed order: (kind, index into ds_.imu / gnss_ / ds_.frames) per delivered event
  std::optional<std::filesystem::path> feed_file_;
  std::vector<std::pair<FeedKind, std::size_t>> order_;
  std::size_t i_order_ = 0, not_in_feed_ = 0;
  bool not_in_feed_reported_ = false;
};

}  // namespace furrow::slam
