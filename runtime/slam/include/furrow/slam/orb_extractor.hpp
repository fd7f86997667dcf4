#pragma once
/// @file
/// ORB features with a spatially even distribution, as ORB-SLAM extracts them (Mur-Artal et
/// al., ORB-SLAM, T-RO 2015, sec. III-A): an image pyramid (scale s, n levels), a per-level
/// feature budget proportional to the level's area, FAST on a grid of cells with a high
/// threshold and a fallback low threshold for cells where nothing is found, then a quadtree that
/// keeps the strongest corner in each of about `budget` regions. Even distribution matters in crop
/// rows, where the texture repeats and clusters of corners on one plant say little.
///
/// Orientation is the intensity centroid of a circular patch (Rublee et al., ICCV 2011); the
/// 256-bit rotated BRIEF descriptor is OpenCV's ORB descriptor computed on each level.

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <vector>

#include "furrow/slam/config.hpp"

namespace furrow::slam {

/// Keypoints of one image: `keypoints[i].pt` in level-0 pixels, `.octave` the pyramid level,
/// `.angle` [deg], `.response` the FAST score; `descriptors` row i is keypoint i (32 bytes).
struct OrbFeatures {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;  ///< N x 32, CV_8U
};

class OrbExtractor {
 public:
  explicit OrbExtractor(const OrbParams& params);

  /// Extracts features from an 8-bit grey image. An empty or non-CV_8UC1 image throws
  /// `furrow::InvalidInput`; an image without texture gives no features (not an error).
  OrbFeatures extract(const cv::Mat& gray);

  /// The pyramid of the last `extract` call (level 0 is the input image).
  const std::vector<cv::Mat>& pyramid() const { return pyramid_; }
  /// Scale of each level relative to level 0: s^level.
  const std::vector<float>& scales() const { return scales_; }
  const OrbParams& params() const { return params_; }

  /// Border excluded from detection so that every patch is inside the level image [px].
  static constexpr int kBorder = 19;
  /// Radius of the orientation / descriptor patch [px] (patch size 31).
  static constexpr int kPatchRadius = 15;

 private:
  void buildPyramid(const cv::Mat& gray);
  std::vector<cv::KeyPoint> detectLevel(int level, int budget) const;

  OrbParams params_;
  std::vector<float> scales_;
  std::vector<int> budget_;         ///< features per level
  std::vector<int> umax_;           ///< circular patch half-widths per row
  std::vector<cv::Mat> pyramid_;
  cv::Ptr<cv::ORB> describer_;      ///< descriptor computation only
};

/// Fraction of the cells of a cols x rows grid over the image that contain at least one
/// keypoint: a simple measure of spatial distribution, used by tests and the run log.
double gridCoverage(const std::vector<cv::KeyPoint>& kps, cv::Size image, int cols, int rows);

}  // namespace furrow::slam
