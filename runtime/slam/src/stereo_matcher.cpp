#include "furrow/slam/stereo_matcher.hpp"

#include <opencv2/core/hal/hal.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "furrow/common/error.hpp"

namespace furrow::slam {

namespace {

constexpr int kMaxSearchHalf = 16;

int hamming(const cv::Mat& a, int ia, const cv::Mat& b, int ib) {
  return cv::hal::normHamming(a.ptr<uchar>(ia), b.ptr<uchar>(ib), a.cols);
}

// SAD of two (2w+1)² windows centred at (xl, y) in L and (xr, y) in R; -1 if out of bounds.
int sad(const cv::Mat& L, const cv::Mat& R, int xl, int xr, int y, int w) {
  if (y - w < 0 || y + w >= L.rows || xl - w < 0 || xl + w >= L.cols || xr - w < 0 || xr + w >= R.cols) return -1;
  int s = 0;
  for (int dy = -w; dy <= w; ++dy) {
    const uchar* pl = L.ptr<uchar>(y + dy) + xl;
    const uchar* pr = R.ptr<uchar>(y + dy) + xr;
    for (int dx = -w; dx <= w; ++dx) s += std::abs(int(pl[dx]) - int(pr[dx]));
  }
  return s;
}

}  // namespace

StereoMatches matchStereo(const OrbFeatures& left, const std::vector<cv::Mat>& left_pyramid, const OrbFeatures& right,
                          const std::vector<cv::Mat>& right_pyramid, const std::vector<float>& scales,
                          const StereoMatcherParams& p) {
  if (!(p.fx > 0) || !(p.baseline_m > 0)) throw InvalidInput("matchStereo: fx and baseline must be > 0");
  if (p.search_half < 1 || p.search_half > kMaxSearchHalf || p.window_half < 1)
    throw InvalidInput("matchStereo: search_half must be in [1, 16] and window_half >= 1");
  if (left_pyramid.empty() || right_pyramid.empty() || left_pyramid[0].size() != right_pyramid[0].size())
    throw InvalidInput("matchStereo: the two pyramids must be non-empty and of one image size");
  const std::size_t n = left.keypoints.size();
  StereoMatches out;
  out.u_right.assign(n, -1.f);
  out.depth_m.assign(n, -1.f);
  if (n == 0 || right.keypoints.empty()) return out;

  const double bf = p.fx * p.baseline_m;
  const double min_depth = p.min_depth_m > 0 ? p.min_depth_m : p.baseline_m;
  const float max_disp = float(bf / min_depth);
  const int rows = left_pyramid[0].rows;

  // 1. Row index of the right keypoints.
  std::vector<std::vector<int>> by_row(static_cast<std::size_t>(rows));
  for (std::size_t j = 0; j < right.keypoints.size(); ++j) {
    const cv::KeyPoint& kp = right.keypoints[j];
    const float r = 2.f * scales[std::size_t(kp.octave)];
    const int lo = std::max(0, int(std::floor(kp.pt.y - r))), hi = std::min(rows - 1, int(std::ceil(kp.pt.y + r)));
    for (int y = lo; y <= hi; ++y) by_row[std::size_t(y)].push_back(int(j));
  }

  std::vector<std::pair<int, int>> sad_of_match;  // (best SAD, left index)
  sad_of_match.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const cv::KeyPoint& kl = left.keypoints[i];
    const int y = std::clamp(int(std::lround(kl.pt.y)), 0, rows - 1);
    const float u_min = kl.pt.x - max_disp, u_max = kl.pt.x;
    // 2. Best descriptor among the candidates of the row band.
    int best = std::numeric_limits<int>::max(), best_j = -1;
    for (int j : by_row[std::size_t(y)]) {
      const cv::KeyPoint& kr = right.keypoints[std::size_t(j)];
      if (kr.octave < kl.octave - 1 || kr.octave > kl.octave + 1) continue;
      if (kr.pt.x < u_min || kr.pt.x > u_max) continue;
      const int d = hamming(left.descriptors, int(i), right.descriptors, j);
      if (d < best) best = d, best_j = j;
    }
    if (best_j < 0 || best > p.max_hamming) continue;

    // 3. Sub-pixel refinement by SAD on level min(octave, refine_level_max) (0 by default: a
    //    coarse level's window mixes leaves with the soil behind them, see StereoMatcherParams).
    const int level = std::min(kl.octave, p.refine_level_max);
    const float s = scales[std::size_t(level)];
    const cv::Mat& L = left_pyramid[std::size_t(level)];
    const cv::Mat& R = right_pyramid[std::size_t(level)];
    const int xl = int(std::lround(kl.pt.x / s)), yl = int(std::lround(kl.pt.y / s));
    const int xr0 = int(std::lround(right.keypoints[std::size_t(best_j)].pt.x / s));
    const int w = p.window_half,
              L5 = std::min(kMaxSearchHalf, p.search_half + int(std::ceil(scales[std::size_t(kl.octave)] / s)) - 1);
    std::array<int, 2 * kMaxSearchHalf + 1> costs;
    costs.fill(-1);
    int best_sad = std::numeric_limits<int>::max(), best_k = -1;
    for (int k = -L5; k <= L5; ++k) {
      const int c = sad(L, R, xl, xr0 + k, yl, w);
      costs[std::size_t(k + L5)] = c;
      if (c >= 0 && c < best_sad) best_sad = c, best_k = k;
    }
    if (best_k <= -L5 || best_k >= L5) continue;  // minimum at the edge of the search
    const int c0 = costs[std::size_t(best_k + L5 - 1)], c1 = costs[std::size_t(best_k + L5)],
              c2 = costs[std::size_t(best_k + L5 + 1)];
    if (c0 < 0 || c2 < 0) continue;
    const float denom = 2.f * float(c0 + c2 - 2 * c1);
    const float delta = denom != 0.f ? float(c0 - c2) / denom : 0.f;
    if (delta < -1.f || delta > 1.f) continue;
    const float u_r = (float(xr0 + best_k) + delta) * s;
    float disparity = kl.pt.x - u_r;
    if (disparity <= 0.f || disparity >= max_disp) {
      if (disparity <= 0.f && disparity > -1.f) disparity = 0.01f;  // at infinity, as ORB-SLAM
      else continue;
    }
    out.u_right[i] = kl.pt.x - disparity;
    out.depth_m[i] = float(bf / disparity);
    sad_of_match.emplace_back(best_sad, int(i));
  }

  // 4. Drop matches whose window distance is far above the median.
  if (!sad_of_match.empty()) {
    std::vector<std::pair<int, int>> sorted = sad_of_match;
    std::sort(sorted.begin(), sorted.end());
    const double median = sorted[sorted.size() / 2].first;
    const double th = 1.5 * 1.4 * median;
    for (const auto& [c, i] : sad_of_match)
      if (double(c) > th) out.u_right[std::size_t(i)] = out.depth_m[std::size_t(i)] = -1.f;
  }
  out.matched = int(std::count_if(out.depth_m.begin(), out.depth_m.end(), [](float d) { return d > 0.f; }));
  return out;
}

}  // namespace furrow::slam
