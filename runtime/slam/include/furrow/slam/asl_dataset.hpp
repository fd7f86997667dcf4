#pragma once
/// @file
/// Reader of the EuRoC/ASL folder layout, for real EuRoC sequences and for the sequences
/// `furrow-sim` generates (the same layout):
///
///     DIR/mav0/cam0/data.csv          #timestamp [ns],filename
///     DIR/mav0/cam0/data/<t_ns>.png
///     DIR/mav0/cam0/sensor.yaml       T_BS, intrinsics, distortion, resolution, rate_hz
///     DIR/mav0/cam1/...               the right camera, same
///     DIR/mav0/imu0/data.csv          #timestamp [ns],w_x,w_y,w_z [rad/s],a_x,a_y,a_z [m/s²]
///     DIR/mav0/imu0/sensor.yaml       noise densities, rate_hz (optional keys)
///     DIR/mav0/state_groundtruth_estimate0/data.csv or groundtruth_at_camera_rate.csv
///                                     t_ns, p, q (w x y z), v, b_g, b_a (optional)
///
/// Every problem (missing file, a line with the wrong number of columns, a non-number, NaN,
/// time going backwards) throws `furrow::InvalidInput` naming the file and the line.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "furrow/imu/imu_sample.hpp"
#include "furrow/state/nav_state.hpp"

namespace furrow::slam {

/// One camera of the ASL layout as its `sensor.yaml` describes it.
struct AslCamera {
  std::string name;                 ///< "cam0", "cam1"
  SE3d T_B_C;                       ///< camera → body (IMU) [m]
  int width = 0, height = 0;        ///< [px]
  double fx = 0, fy = 0, cx = 0, cy = 0;  ///< pinhole intrinsics [px]
  std::string distortion_model;     ///< "radial-tangential", "equidistant" or "none"
  std::vector<double> distortion;   ///< k1 k2 p1 p2 [k3] for radial-tangential
  double rate_hz = 0;               ///< nominal frame rate [Hz]
};

/// A stereo pair: the left and right image files of one exposure time.
struct StereoFrameRecord {
  TimeNs t_ns = 0;                  ///< exposure time stamp [ns]
  std::filesystem::path left, right;
};

/// A ground-truth state (position, orientation, velocity, biases) at `t_ns`.
struct GroundTruthState {
  NavStated state;                  ///< body (IMU) state; state.t_ns is the time stamp
};

struct AslDataset {
  std::filesystem::path root;                ///< the folder that contains mav0/
  AslCamera cam0, cam1;
  std::vector<StereoFrameRecord> frames;     ///< pairs present in both cameras, in time order
  std::size_t unpaired_frames = 0;           ///< images with no partner in the other camera
  std::vector<imu::ImuSampled> imu;          ///< in time order
  std::optional<imu::ImuNoise<double>> imu_noise;  ///< from imu0/sensor.yaml when it has them
  double imu_rate_hz = 0;                    ///< from imu0/sensor.yaml, else estimated
  std::vector<GroundTruthState> ground_truth;  ///< empty when the folder has none
};

/// Options of `loadAslDataset`.
struct AslOptions {
  /// Pair left/right images whose stamps differ by at most this [ns] (EuRoC: identical).
  TimeNs max_pair_dt_ns = 1'000'000;
  bool load_ground_truth = true;
};

/// Reads the ASL folder `root` (the folder containing `mav0/`).
AslDataset loadAslDataset(const std::filesystem::path& root, const AslOptions& options = {});

/// Reads a camera `sensor.yaml` (OpenCV-style `%YAML:1.0` header accepted).
AslCamera loadAslCamera(const std::filesystem::path& sensor_yaml, const std::string& name);

}  // namespace furrow::slam
