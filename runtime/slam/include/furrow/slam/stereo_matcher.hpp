#pragma once
/// @file
/// Sparse stereo matching of ORB features on a rectified pair, after ORB-SLAM's
/// `ComputeStereoMatches` (Mur-Artal & Tardós, ORB-SLAM2, T-RO 2017):
///
/// 1. right keypoints are indexed by image row, each spread over a band of ±2·s^octave rows;
/// 2. each left keypoint takes the right keypoint of its row band, within one pyramid level and
///    a disparity range [0, bf / z_min], with the smallest Hamming distance below a threshold;
/// 3. sub-pixel refinement: the sum of absolute differences of a small window slid along the row
///    around the matched right keypoint, and a parabola through the minimum and its two
///    neighbours (rejected if the vertex is more than one pixel away). Unlike ORB-SLAM, which
///    slides an 11x11 window on the keypoint's own pyramid level, furrow refines on level 0
///    with a 5x5 window for every keypoint (the search widened by the keypoint's scale). A coarse
///    level's window covers up to 40 px of the full image: leaves and the soil behind them,
///    whose disparity pulls the match too far. Measured on rendered field pairs against the
///    true depth (tests/runtime/test_stereo_depth_bias.cpp): ORB-SLAM's refinement gives
///    disparities 1.3-2.5 % too small on levels 4-7, and the map a 1.24 % scale error
///    (stereo-inertial ATE 0.236 m on rosario_like_01, 120 s). Level 0 with 5x5: within 0.4 %
///    overall and 0.9 % on every level, the map scale within 0.2 %, and the ATE 0.079 m
///    (0.080 / 0.085 m on 02 / 03, against 0.214 / 0.213 m);
/// 4. outliers by window distance: matches whose SAD exceeds 1.5·1.4·median are dropped.

#include <opencv2/core.hpp>
#include <vector>

#include "furrow/slam/orb_extractor.hpp"

namespace furrow::slam {

struct StereoMatcherParams {
  double fx = 0;              ///< focal length of the rectified pair [px]
  double baseline_m = 0;      ///< [m]
  double min_depth_m = 0;     ///< nearest accepted depth [m]; 0 → one baseline
  int max_hamming = 75;       ///< descriptor distance threshold (ORB-SLAM: (100 + 50) / 2)
  int window_half = 2;        ///< SAD window half-size [px on the refinement level]
  int search_half = 5;        ///< SAD search half-range [px on the refinement level], widened
                              ///< by ceil(s^octave / s^level) - 1 for coarser keypoints
  int refine_level_max = 0;   ///< refinement on level min(octave, this); ORB-SLAM: the octave
};

/// Per left keypoint: the right-image column (`u_right`, level-0 px) and depth, or -1 for none.
struct StereoMatches {
  std::vector<float> u_right;
  std::vector<float> depth_m;
  int matched = 0;
};

/// Matches left features against right features of a rectified pair. `left_pyramid` and
/// `right_pyramid` are the pyramids the features were extracted from (`OrbExtractor::pyramid`).
StereoMatches matchStereo(const OrbFeatures& left, const std::vector<cv::Mat>& left_pyramid,
                          const OrbFeatures& right, const std::vector<cv::Mat>& right_pyramid,
                          const std::vector<float>& scales, const StereoMatcherParams& params);

}  // namespace furrow::slam
