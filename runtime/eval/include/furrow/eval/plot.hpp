#pragma once
/// @file
/// Trajectory plots drawn once with cairo and written as both SVG and PNG (anti-aliased text):
/// - a top view of one or several estimates against the ground truth (metres on both axes,
///   equal aspect, grid, legend, start/end marks), as the trajectory figures of Cremona et al.;
/// - error over time with the rmse / mean / median lines and the ±std band around the mean.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "furrow/eval/metrics.hpp"

namespace furrow::eval {

/// One polyline to draw.
struct Series {
  std::string label;
  std::vector<Eigen::Vector3d> points;  ///< positions [m]
};

/// Which two coordinates the top view shows. kAuto drops the axis of least spread of the
/// reference (z for ENU/EuRoC, y for KITTI's camera frame).
enum class Plane { kAuto, kXY, kXZ, kYZ };
Plane parsePlane(const std::string& s);  ///< auto xy xz yz

struct PlotStyle {
  std::string title;
  int width_px = 900;    ///< SVG size in points; the PNG is rendered at `png_scale` times this
  int height_px = 760;
  double png_scale = 2.0;
};

/// Series positions → the paths of the files written: `<prefix>.svg` and `<prefix>.png`.
/// `reference` may have no points (estimates only). Throws InvalidInput when there is nothing
/// to draw, furrow::Error when a file cannot be written.
std::vector<std::string> plotTopView(const Series& reference, const std::vector<Series>& estimates,
                                     Plane plane, const PlotStyle& style, const std::string& prefix);

/// Error against time (t relative to the first stamp [s]); `unit` labels the y axis ("m", "deg"),
/// `x_label` the x axis ("frame" for trajectories without stamps).
std::vector<std::string> plotErrorOverTime(const std::vector<double>& t_s, const std::vector<double>& error,
                                           const ErrorStats& stats, const std::string& unit,
                                           const PlotStyle& style, const std::string& prefix,
                                           const std::string& x_label = "t [s]");

/// Positions of a trajectory as a series.
Series toSeries(const Trajectory& t, const std::string& label);

}  // namespace furrow::eval
