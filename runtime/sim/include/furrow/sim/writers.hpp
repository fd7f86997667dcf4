#pragma once
/// @file
/// Writers of a generated sequence: EuRoC/ASL folder layout, GNSS CSV and NMEA, TUM and
/// Rosario-style ground truth, the SLAM configuration, and a ROS1 bag with the Rosario
/// dataset's topics. All text output is locale independent and byte-deterministic.

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "furrow/sim/scenario.hpp"
#include "furrow/sim/sensors.hpp"

namespace furrow::sim {

/// The stereo rig: left camera in the body frame and the right camera in the left's frame.
struct StereoRig {
  SE3<double> T_B_C0;  ///< left camera → body
  SE3<double> T_B_C1;  ///< right camera → body
};
StereoRig stereoRig(const Scenario& sc);

/// One ground-truth row (EuRoC state_groundtruth_estimate0 semantics).
struct TruthRow {
  TimeNs t_ns;
  MotionSample m;
  Vec3<double> bg, ba;
};

/// NMEA 0183 sentence with `$`, checksum and CRLF, from the body between `$` and `*`.
std::string nmeaSentence(const std::string& body);
/// GGA, RMC and GST sentences for one fix (GGA quality 0 and RMC status V during a dropout).
std::string nmeaForFix(const GnssSample& g, const Vec3<double>& velocity_enu_mps);

void writeCameraSensorYaml(const std::string& path, const Scenario& sc, const SE3<double>& T_B_C,
                           const std::string& comment);
void writeImuSensorYaml(const std::string& path, const Scenario& sc);
void writeImuCsv(const std::string& path, const std::vector<ImuSample>& imu);
void writeTruthCsv(const std::string& path, const std::vector<TruthRow>& rows);
void writeTum(const std::string& path, const std::vector<TruthRow>& rows);
void writeGnssCsv(const std::string& path, const std::vector<GnssSample>& fixes);
void writeRosarioXyz(const std::string& path, const std::vector<GnssSample>& rtk);
void writeSlamConfig(const std::string& path, const Scenario& sc, const StereoRig& rig);

/// Reads gnss.csv back (the format written by writeGnssCsv). Throws InvalidInput if malformed.
std::vector<gnss::Fix> readGnssCsv(const std::string& path);

/// A ROS1 bag with sensor_msgs/Image (mono8), sensor_msgs/Imu and sensor_msgs/NavSatFix.
class BagWriter {
 public:
  BagWriter(const std::string& path, const std::string& compression);
  ~BagWriter();
  BagWriter(const BagWriter&) = delete;
  BagWriter& operator=(const BagWriter&) = delete;
  void image(const std::string& topic, TimeNs t_ns, const cv::Mat& mono8, std::uint32_t seq);
  void imu(TimeNs t_ns, const ImuSample& s, const Scenario& sc, std::uint32_t seq);
  void fix(const GnssSample& g, std::uint32_t seq);
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace furrow::sim
