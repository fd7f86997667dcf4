#pragma once
/// @file
/// Reader of ROS1 bags (the Rosario soybean-field dataset, and the `sequence.bag` that
/// `furrow-sim` writes) as a `SensorSource`, through Debian's `librosbag-storage-dev`. This header
/// does not include any ROS header; the reader is compiled on its own (`runtime/slam/bag.cmake`).
///
/// Topics and message types (defaults are the Rosario dataset's):
///
/// | option        | default                    | type                    | becomes |
/// |---------------|----------------------------|-------------------------|---------|
/// | `left_topic`  | `/stereo/left/image_raw`   | sensor_msgs/Image       | `StereoImages::left` |
/// | `right_topic` | `/stereo/right/image_raw`  | sensor_msgs/Image       | `StereoImages::right` |
/// | `imu_topic`   | `/imu`                     | sensor_msgs/Imu         | `imu::ImuSampled` |
/// | `gnss_topic`  | `/gps/fix`                 | sensor_msgs/NavSatFix   | `gnss::Fix` |
///
/// Other topics (Rosario's `/odom`, ...) are not read. An empty topic name turns that sensor off.
///
/// **Time.** The sensor time of a message is its `header.stamp` [ns]; when the stamp is zero
/// the bag's record time is used instead. Messages are read in the bag's order (record time) and
/// passed through a reorder buffer sorted by sensor time: an event is delivered once the newest
/// time seen (the larger of the newest record time and the newest header stamp) is more than
/// `reorder_window_ns + 2·max_pair_dt_ns` past it. Stamps that lag their record time by up to the
/// window (driver latency) therefore come out in order; an event that would still go back in time
/// is replaced by a `SourceProblem` stamped with the last delivered time (so that the stream stays
/// non-decreasing; its message gives the event's own stamp). Memory stays bounded by the
/// window: the bag is streamed chunk by chunk, never loaded whole.
///
/// **Images** with encoding `mono8`, `bgr8`, `rgb8`, `bgra8` or `rgba8` are converted to 8-bit
/// grey (CV_8UC1; colour with OpenCV's BT.601 weights 0.299 R + 0.587 G + 0.114 B). A left and
/// a right image whose stamps differ by at most `max_pair_dt_ns` form a pair stamped with the
/// left image's time. An image with no partner, an unknown encoding, `step`/`data` sizes that do
/// not match `width`, `height` and the encoding, or a pair of different sizes becomes a
/// `SourceProblem`.
///
/// **IMU**: `angular_velocity` [rad/s] → `gyro`, `linear_acceleration` [m/s²] (specific force,
/// gravity included, as ROS defines it) → `accel`; orientation and covariances are not used. A
/// non-finite value becomes a `SourceProblem`.
///
/// **GNSS** (`sensor_msgs/NavSatFix`): `latitude`/`longitude` [deg], `altitude` [m above the
/// WGS84 ellipsoid] → `lat_deg`, `lon_deg`, `h_ellipsoid_m`. Status → quality:
/// STATUS_NO_FIX (−1) → kNone, STATUS_FIX (0) → kSingle, STATUS_SBAS_FIX (1) → kDgps,
/// STATUS_GBAS_FIX (2) → kRtkFloat (ROS does not tell float from fixed RTK: the lower one is
/// taken). `position_covariance` is row-major in East, North, Up as ROS defines it, so it is
/// `cov_enu_m2` unchanged; by `position_covariance_type`:
/// - COVARIANCE_TYPE_UNKNOWN (0): `cov_enu_m2 = σ² I` with σ = `unknown_covariance_sigma_m`,
///   source kDefault;
/// - COVARIANCE_TYPE_APPROXIMATED (1): source kHdop (the Rosario dataset fills
///   diag(HDOP², HDOP², (2·HDOP)²)); `hdop = √cov_EE`;
/// - COVARIANCE_TYPE_DIAGONAL_KNOWN (2): the diagonal only, source kReceiver;
/// - COVARIANCE_TYPE_KNOWN (3): the full matrix, source kReceiver.
///
/// `satellites` is 0 and `t_utc_ns` empty (NavSatFix carries neither). A non-finite position, an
/// unknown status or covariance type, or a covariance that is not symmetric positive definite
/// becomes a `SourceProblem`.
///
/// **Errors.** A missing file, a file that is not a readable ROS1 bag (corrupt, truncated,
/// unindexed), a configured topic with another message type, or a bag that has none of the
/// configured topics throws `furrow::InvalidInput` naming the bag (and the topic). A message that
/// cannot be read while streaming (a damaged chunk: decompression or record errors) or cannot be
/// deserialised becomes a `SourceProblem` naming the bag, the topic and the record time, and the
/// stream goes on with the next message.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "furrow/slam/sensor_source.hpp"

namespace furrow::slam {

/// Options of `BagSource` (defaults: the Rosario dataset).
struct BagSourceOptions {
  std::string left_topic = "/stereo/left/image_raw";   ///< sensor_msgs/Image, left camera
  std::string right_topic = "/stereo/right/image_raw"; ///< sensor_msgs/Image, right camera
  std::string imu_topic = "/imu";                      ///< sensor_msgs/Imu ("" = not read)
  std::string gnss_topic = "/gps/fix";                 ///< sensor_msgs/NavSatFix ("" = not read)
  /// Largest stamp difference of a left and a right image of one pair [ns] (the Rosario ZED
  /// stamps both images alike; the frame interval is 66.7 ms).
  TimeNs max_pair_dt_ns = 5'000'000;
  /// How far a header stamp may lag behind the bag's record order and still be delivered in
  /// order [ns] (see the file comment).
  TimeNs reorder_window_ns = 200'000'000;
  /// σ per axis given to fixes with COVARIANCE_TYPE_UNKNOWN [m].
  double unknown_covariance_sigma_m = 1.0;
};

/// One topic of a bag as its index describes it.
struct BagTopic {
  std::string name;       ///< e.g. "/imu"
  std::string datatype;   ///< e.g. "sensor_msgs/Imu"
  std::int64_t messages = 0;
};

/// A ROS1 bag as a time-ordered `SensorSource` (see the file comment for the mapping).
class BagSource : public SensorSource {
 public:
  /// Opens `bag` and checks the configured topics' message types. Throws `furrow::InvalidInput`
  /// when the file is missing, is not a readable ROS1 bag, a configured topic has another
  /// message type, or none of the configured topics is in the bag; and for invalid options
  /// (negative tolerances, no image topics, σ not finite and positive).
  explicit BagSource(const std::filesystem::path& bag, const BagSourceOptions& options = {});
  ~BagSource() override;
  BagSource(const BagSource&) = delete;
  BagSource& operator=(const BagSource&) = delete;

  /// The next event in time order, or nullopt at the end of the bag.
  std::optional<SensorEvent> next() override;
  /// min(left messages, right messages) from the bag's index: the pairs at most.
  std::int64_t expectedFrames() const override;

  /// Every topic of the bag (all of them, not only the configured ones), sorted by name.
  const std::vector<BagTopic>& topics() const;
  /// The bag's file.
  const std::filesystem::path& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace furrow::slam
