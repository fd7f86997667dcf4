#pragma once
/// @file
/// Generation of a whole sequence into a folder (the layout furrow's readers and scripts use):
///   mav0/{cam0,cam1}/data/<t_ns>.png, data.csv, sensor.yaml    EuRoC/ASL stereo images
///   mav0/imu0/data.csv, sensor.yaml                             IMU
///   mav0/state_groundtruth_estimate0/data.csv (IMU rate), groundtruth_at_camera_rate.csv
///   gnss.csv, gnss.nmea (GGA+RMC+GST), gnss_rtk.csv             GNSS (conventional, RTK)
///   groundtruth.tum (body pose, camera rate), groundtruth_xyz.txt (RTK antenna, `t x y z`)
///   sequence.bag (ROS1: /stereo/left/image_raw, /stereo/right/image_raw, /imu, /gps/fix)
///   furrow.yaml (SLAM configuration), scenario.yaml (the resolved scenario)
///   preview.png (sample stereo frames), trajectory.png (top view of the path and GNSS)

#include <iosfwd>
#include <string>

#include "furrow/sim/scenario.hpp"

namespace furrow::sim {

struct GenerateReport {
  int frames = 0;                ///< stereo pairs
  std::size_t imu_samples = 0;
  std::size_t gnss_fixes = 0;    ///< conventional fixes (valid ones)
  double render_s = 0;           ///< wall time spent rendering and encoding images
  double wall_s = 0;             ///< total wall time
};

/// Generates the sequence of `sc` into `out_dir` (created if needed). Progress lines go to
/// `progress` when given. Throws furrow::Error on bad scenarios or I/O failures.
GenerateReport generateSequence(const Scenario& sc, const std::string& out_dir, std::ostream* progress = nullptr);

}  // namespace furrow::sim
