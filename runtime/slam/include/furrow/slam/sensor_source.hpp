#pragma once
/// @file
/// The SLAM's sensor-agnostic front door: a time-ordered stream of sensor events. Recorded
/// datasets (EuRoC/ASL folders, ROS1 bags) and the live drivers all produce `SensorEvent`s, and
/// `slam::System` consumes them through one code path.
///
/// Contract of a `SensorSource`:
/// - events come in non-decreasing `t_ns` order across all sensors (a source that merges several
///   files or devices sorts them; an out-of-order record is reported as a `SourceProblem` and
///   skipped, never passed on);
/// - stereo images are 8-bit grey (CV_8UC1), left and right of the same size, as recorded;
///   when the rig is not rectified (`RigConfig::rectified()` false) the player wraps the source
///   in a rectifying source, so `System` always receives row-aligned pairs of the rectified rig;
/// - a record that cannot be read (missing or corrupt image, malformed line) becomes a
///   `SourceProblem` event carrying a message and the time stamp when known; the stream goes on.
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <opencv2/core.hpp>
#include "furrow/common/types.hpp"
#include "furrow/gnss/fix.hpp"
#include "furrow/imu/imu_sample.hpp"

namespace furrow::slam {

/// A stereo pair of one exposure.
struct StereoImages {
  TimeNs t_ns = 0;     ///< exposure time stamp [ns]
  cv::Mat left, right; ///< CV_8UC1, same size
};

/// A record the source could not deliver (it is skipped; the stream continues).
struct SourceProblem {
  TimeNs t_ns = 0;      ///< time stamp of the record when known, else 0
  std::string message;  ///< what and where (file, line, topic)
};

/// One time-stamped sensor event.
using SensorEvent = std::variant<imu::ImuSampled, StereoImages, gnss::Fix, SourceProblem>;

/// Time stamp of any event [ns].
inline TimeNs eventTime(const SensorEvent& e) {
  return std::visit([](const auto& x) { return x.t_ns; }, e);
}

/// A time-ordered stream of sensor events (see the file comment for the contract).
class SensorSource {
 public:
  virtual ~SensorSource() = default;
  /// The next event, or nullopt at the end of the stream.
  virtual std::optional<SensorEvent> next() = 0;
  /// Number of stereo pairs the stream will deliver, when known (for progress), else 0.
  virtual std::int64_t expectedFrames() const { return 0; }
};

}  // namespace furrow::slam
