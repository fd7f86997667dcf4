#include "furrow/slam/orb_extractor.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "furrow/common/error.hpp"

namespace furrow::slam {

namespace {

constexpr int kCellSize = 35;  // detection grid cell [px], as ORB-SLAM's W = 35

// Intensity-centroid orientation [deg] of a circular patch of radius r around (x, y).
float icAngle(const cv::Mat& img, cv::Point2f pt, const std::vector<int>& umax) {
  const int r = int(umax.size()) - 1;
  const int cx = cvRound(pt.x), cy = cvRound(pt.y);
  const uchar* center = img.ptr<uchar>(cy) + cx;
  const int step = int(img.step1());
  int m01 = 0, m10 = 0;
  for (int u = -r; u <= r; ++u) m10 += u * center[u];
  for (int v = 1; v <= r; ++v) {
    int v_sum = 0;
    const int d = umax[std::size_t(v)];
    for (int u = -d; u <= d; ++u) {
      const int below = center[u + v * step], above = center[u - v * step];
      v_sum += below - above;
      m10 += u * (below + above);
    }
    m01 += v * v_sum;
  }
  float deg = float(cv::fastAtan2(float(m01), float(m10)));
  return deg;
}

struct QuadNode {
  cv::Point2f tl, br;
  std::vector<const cv::KeyPoint*> kps;
};

// Splits the node into up to four children that hold keypoints.
void split(const QuadNode& n, std::vector<QuadNode>& out) {
  const float mx = 0.5f * (n.tl.x + n.br.x), my = 0.5f * (n.tl.y + n.br.y);
  QuadNode c[4];
  c[0].tl = n.tl, c[0].br = {mx, my};
  c[1].tl = {mx, n.tl.y}, c[1].br = {n.br.x, my};
  c[2].tl = {n.tl.x, my}, c[2].br = {mx, n.br.y};
  c[3].tl = {mx, my}, c[3].br = n.br;
  for (const cv::KeyPoint* kp : n.kps) {
    const int i = (kp->pt.x < mx ? 0 : 1) + (kp->pt.y < my ? 0 : 2);
    c[i].kps.push_back(kp);
  }
  for (auto& child : c)
    if (!child.kps.empty()) out.push_back(std::move(child));
}

// Keeps about `budget` keypoints, the strongest in each cell of an adaptive quadtree.
std::vector<cv::KeyPoint> distributeQuadtree(const std::vector<cv::KeyPoint>& kps, cv::Point2f tl, cv::Point2f br,
                                             int budget) {
  if (kps.empty() || budget <= 0) return {};
  const float w = br.x - tl.x, h = br.y - tl.y;
  const int n_roots = std::max(1, int(std::lround(w / std::max(h, 1.f))));
  const float root_w = w / float(n_roots);
  std::vector<QuadNode> nodes(static_cast<std::size_t>(n_roots));
  for (int i = 0; i < n_roots; ++i) {
    nodes[std::size_t(i)].tl = {tl.x + root_w * float(i), tl.y};
    nodes[std::size_t(i)].br = {tl.x + root_w * float(i + 1), br.y};
  }
  for (const auto& kp : kps) {
    const int i = std::clamp(int((kp.pt.x - tl.x) / root_w), 0, n_roots - 1);
    nodes[std::size_t(i)].kps.push_back(&kp);
  }
  nodes.erase(std::remove_if(nodes.begin(), nodes.end(), [](const QuadNode& n) { return n.kps.empty(); }),
              nodes.end());
  // Split the most populated nodes first until the budget is reached or nothing can split.
  while (int(nodes.size()) < budget) {
    std::sort(nodes.begin(), nodes.end(), [](const QuadNode& a, const QuadNode& b) {
      if (a.kps.size() != b.kps.size()) return a.kps.size() > b.kps.size();
      if (a.tl.y != b.tl.y) return a.tl.y < b.tl.y;  // deterministic order
      return a.tl.x < b.tl.x;
    });
    if (nodes.front().kps.size() <= 1) break;
    std::vector<QuadNode> next;
    next.reserve(nodes.size() * 2);
    std::size_t i = 0;
    for (; i < nodes.size() && nodes[i].kps.size() > 1; ++i) {
      split(nodes[i], next);  // FAST corners are on distinct pixels, so splitting terminates
      // Stop splitting once the nodes already split plus the rest reach the budget.
      if (next.size() + (nodes.size() - i - 1) >= std::size_t(budget)) {
        ++i;
        break;
      }
    }
    for (; i < nodes.size(); ++i) next.push_back(std::move(nodes[i]));
    nodes.swap(next);
  }
  std::vector<cv::KeyPoint> out;
  out.reserve(nodes.size());
  for (const auto& n : nodes) {
    const cv::KeyPoint* best = n.kps.front();
    for (const cv::KeyPoint* kp : n.kps)
      if (kp->response > best->response) best = kp;
    out.push_back(*best);
  }
  // A split can overshoot the budget by up to three: keep the strongest (ties by position).
  auto by_position = [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    return a.pt.y != b.pt.y ? a.pt.y < b.pt.y : a.pt.x < b.pt.x;
  };
  std::sort(out.begin(), out.end(), by_position);
  if (int(out.size()) > budget) {
    std::stable_sort(out.begin(), out.end(),
                     [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    out.resize(std::size_t(budget));
    std::sort(out.begin(), out.end(), by_position);
  }
  return out;
}

}  // namespace

OrbExtractor::OrbExtractor(const OrbParams& params) : params_(params) {
  if (params.n_features <= 0 || params.n_levels <= 0 || !(params.scale_factor > 1.0) ||
      params.min_th_fast <= 0 || params.ini_th_fast < params.min_th_fast)
    throw InvalidInput("OrbExtractor: invalid parameters (need n_features > 0, n_levels > 0, scale > 1, "
                       "0 < minThFAST <= iniThFAST)");
  scales_.resize(std::size_t(params.n_levels));
  scales_[0] = 1.f;
  for (int i = 1; i < params.n_levels; ++i) scales_[std::size_t(i)] = scales_[std::size_t(i - 1)] * float(params.scale_factor);
  // Budget per level: geometric in 1/s so that the sum is n_features (ORB-SLAM's rule).
  const double f = 1.0 / params.scale_factor;
  double n = params.n_features * (1 - f) / (1 - std::pow(f, params.n_levels));
  budget_.resize(std::size_t(params.n_levels));
  int sum = 0;
  for (int i = 0; i < params.n_levels - 1; ++i) {
    budget_[std::size_t(i)] = int(std::lround(n));
    sum += budget_[std::size_t(i)];
    n *= f;
  }
  budget_.back() = std::max(0, params.n_features - sum);
  umax_.resize(kPatchRadius + 1);
  for (int v = 0; v <= kPatchRadius; ++v)
    umax_[std::size_t(v)] = int(std::floor(std::sqrt(double(kPatchRadius * kPatchRadius - v * v)) + 0.5));
  describer_ = cv::ORB::create(params.n_features, 1.2f, 1, kBorder, 0, 2, cv::ORB::FAST_SCORE, 2 * kPatchRadius + 1,
                               params.min_th_fast);
}

void OrbExtractor::buildPyramid(const cv::Mat& gray) {
  pyramid_.resize(scales_.size());
  pyramid_[0] = gray;
  for (std::size_t i = 1; i < scales_.size(); ++i) {
    const cv::Size sz(int(std::lround(gray.cols / scales_[i])), int(std::lround(gray.rows / scales_[i])));
    if (sz.width <= 2 * kBorder || sz.height <= 2 * kBorder) {
      pyramid_[i] = cv::Mat();
      continue;
    }
    cv::resize(pyramid_[i - 1], pyramid_[i], sz, 0, 0, cv::INTER_LINEAR);
  }
}

std::vector<cv::KeyPoint> OrbExtractor::detectLevel(int level, int budget) const {
  const cv::Mat& img = pyramid_[std::size_t(level)];
  if (img.empty() || budget <= 0) return {};
  // One FAST pass at the low threshold over the detection region (FAST needs 3 px around).
  const int x0 = kBorder - 3, y0 = kBorder - 3;
  const cv::Rect region(x0, y0, img.cols - 2 * x0, img.rows - 2 * y0);
  std::vector<cv::KeyPoint> all;
  cv::FAST(img(region), all, params_.min_th_fast, true);
  // Per grid cell: the corners above the high threshold if there are any, else all of them.
  const int w = img.cols - 2 * kBorder, h = img.rows - 2 * kBorder;
  const int cols = std::max(1, w / kCellSize), rows = std::max(1, h / kCellSize);
  const float cw = float(w) / float(cols), ch = float(h) / float(rows);
  std::vector<std::vector<cv::KeyPoint>> cells(std::size_t(cols * rows));
  for (auto kp : all) {
    kp.pt.x += float(x0);
    kp.pt.y += float(y0);
    if (kp.pt.x < kBorder || kp.pt.y < kBorder || kp.pt.x >= img.cols - kBorder || kp.pt.y >= img.rows - kBorder)
      continue;
    const int cx = std::min(cols - 1, int((kp.pt.x - kBorder) / cw));
    const int cy = std::min(rows - 1, int((kp.pt.y - kBorder) / ch));
    cells[std::size_t(cy * cols + cx)].push_back(kp);
  }
  std::vector<cv::KeyPoint> candidates;
  for (auto& cell : cells) {
    const bool strong = std::any_of(cell.begin(), cell.end(),
                                    [&](const cv::KeyPoint& k) { return k.response >= params_.ini_th_fast; });
    for (const auto& k : cell)
      if (!strong || k.response >= params_.ini_th_fast) candidates.push_back(k);
  }
  std::vector<cv::KeyPoint> kept =
      distributeQuadtree(candidates, {float(kBorder), float(kBorder)},
                         {float(img.cols - kBorder), float(img.rows - kBorder)}, budget);
  for (auto& kp : kept) {
    kp.angle = icAngle(img, kp.pt, umax_);
    kp.octave = level;
    kp.size = float(2 * kPatchRadius + 1);
  }
  return kept;
}

OrbFeatures OrbExtractor::extract(const cv::Mat& gray) {
  if (gray.empty()) throw InvalidInput("OrbExtractor: empty image");
  if (gray.type() != CV_8UC1) throw InvalidInput("OrbExtractor: an 8-bit single-channel image is required");
  OrbFeatures out;
  if (gray.cols <= 2 * kBorder || gray.rows <= 2 * kBorder) return out;
  buildPyramid(gray);
  std::vector<cv::Mat> descs;
  for (int level = 0; level < params_.n_levels; ++level) {
    std::vector<cv::KeyPoint> kps = detectLevel(level, budget_[std::size_t(level)]);
    if (kps.empty()) continue;
    for (std::size_t i = 0; i < kps.size(); ++i) {
      kps[i].class_id = int(i);
      kps[i].octave = 0;  // the describer sees a one-level pyramid
    }
    std::vector<cv::KeyPoint> described = kps;
    cv::Mat d;
    describer_->compute(pyramid_[std::size_t(level)], described, d);
    const float s = scales_[std::size_t(level)];
    for (std::size_t i = 0; i < described.size(); ++i) {
      cv::KeyPoint kp = kps[std::size_t(described[i].class_id)];  // our angle and response
      kp.octave = level;
      kp.pt *= s;
      kp.size *= s;
      kp.class_id = -1;
      out.keypoints.push_back(kp);
    }
    descs.push_back(d);
  }
  if (!descs.empty()) cv::vconcat(descs, out.descriptors);
  return out;
}

double gridCoverage(const std::vector<cv::KeyPoint>& kps, cv::Size image, int cols, int rows) {
  std::vector<char> hit(std::size_t(cols * rows), 0);
  for (const auto& kp : kps) {
    const int cx = std::clamp(int(kp.pt.x * float(cols) / float(image.width)), 0, cols - 1);
    const int cy = std::clamp(int(kp.pt.y * float(rows) / float(image.height)), 0, rows - 1);
    hit[std::size_t(cy * cols + cx)] = 1;
  }
  return double(std::count(hit.begin(), hit.end(), 1)) / double(hit.size());
}

}  // namespace furrow::slam
