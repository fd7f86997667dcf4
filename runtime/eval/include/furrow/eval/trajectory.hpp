#pragma once
/// @file
/// Trajectories as the evaluation tool sees them, and their file formats.
///
/// | format  | line                                                        | stamps        |
/// |---------|-------------------------------------------------------------|---------------|
/// | `tum`   | `t x y z qx qy qz qw` (space separated)                     | seconds       |
/// | `kitti` | 12 numbers, the 3x4 matrix [R t] row-major                  | optional file |
/// | `euroc` | CSV `t_ns, px, py, pz, qw, qx, qy, qz[, ...]`                | nanoseconds   |
/// | `xyz`   | `t x y z` (position only, as the Rosario `sequence0X_gt.txt`) | seconds       |
///
/// Lines starting with `#` and blank lines are skipped. Malformed content (wrong column count,
/// unparsable or non-finite numbers, zero quaternion, stamps not increasing, no poses) throws
/// `furrow::InvalidInput` / `furrow::TimeOrderError` with "file:line: reason".

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace furrow::eval {

enum class Format { kAuto, kTum, kKitti, kEuroc, kXyz };

/// "tum", "kitti", "euroc", "xyz" or "auto"; throws InvalidInput otherwise.
Format parseFormat(const std::string& name);
const char* toString(Format f);

/// A sequence of poses T_world_body (4x4, kept exactly as read: evo-compatible arithmetic).
struct Trajectory {
  std::vector<double> t_s;                 ///< stamps [s] (frame index when `has_stamps` is false)
  std::vector<Eigen::Matrix4d> poses;      ///< T_world_body; rotation = I when position-only
  bool has_orientation = true;
  bool has_stamps = true;
  std::string source;                      ///< file it came from (for messages)

  std::size_t size() const { return poses.size(); }
  bool empty() const { return poses.empty(); }
  Eigen::Vector3d position(std::size_t i) const { return poses[i].block<3, 1>(0, 3); }
  /// Path length along the positions [m].
  double pathLength() const;
  /// Keep the poses whose index is in `idx` (in that order).
  Trajectory subset(const std::vector<std::size_t>& idx) const;
};

/// Read a trajectory file. With Format::kAuto the format is guessed from the first data line
/// (commas → euroc; 8 columns → tum; 12 → kitti; 4 → xyz). `times_file` (KITTI only) holds one
/// stamp [s] per line.
Trajectory readTrajectory(const std::string& path, Format format = Format::kAuto,
                          const std::optional<std::string>& times_file = std::nullopt);

/// Write in TUM format (seconds with 9 decimals, quaternion from the rotation block).
void writeTum(const std::string& path, const Trajectory& traj);

}  // namespace furrow::eval
