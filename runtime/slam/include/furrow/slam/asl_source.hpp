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

#include <cstdint>
#include <filesystem>
#include <optional>
#include <vector>

#include "furrow/slam/asl_dataset.hpp"
#include "furrow/slam/sensor_source.hpp"

namespace furrow::slam {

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

 private:
  SensorEvent readPair(const StereoFrameRecord& rec) const;

  AslDataset ds_;
  std::vector<gnss::Fix> gnss_;
  std::optional<std::filesystem::path> gnss_file_;
  std::size_t frames_end_ = 0;   ///< number of frame records delivered
  bool stop_after_last_ = true;
  std::size_t i_imu_ = 0, i_gnss_ = 0, i_frame_ = 0;
  bool unpaired_reported_ = false;
};

}  // namespace furrow::slam
