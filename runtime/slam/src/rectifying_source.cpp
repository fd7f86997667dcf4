#include "furrow/slam/rectifying_source.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <string>

#include "furrow/common/error.hpp"

namespace furrow::slam {
namespace {

cv::Matx33d intrinsics(const PinholeCamera& c) { return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1}; }

cv::Mat distortion(const PinholeCamera& c) { return (cv::Mat_<double>(1, 5) << c.k1, c.k2, c.p1, c.p2, c.k3); }

}  // namespace

StereoRectification::StereoRectification(const RigConfig& rig, double alpha) : rectified_(rig) {
  const std::string where = "rectification of " + (rig.source.empty() ? std::string("the rig") : rig.source.string());
  if (rig.width <= 0 || rig.height <= 0)
    throw InvalidInput(where + ": image size " + std::to_string(rig.width) + "x" + std::to_string(rig.height) +
                       " (Camera.width/height) must be positive");
  for (const PinholeCamera* c : {&rig.left, &rig.right})
    if (!(c->fx > 0 && c->fy > 0 && std::isfinite(c->cx) && std::isfinite(c->cy)))
      throw InvalidInput(where + ": focal lengths (Camera1/Camera2.fx, fy) must be positive and finite");
  if (!(alpha >= 0.0 && alpha <= 1.0)) throw InvalidInput(where + ": alpha must be in [0, 1]");

  // OpenCV wants the left camera in the right one: x_c2 = R x_c1 + T.
  SE3d T_c2_c1;
  if (rig.T_c1_c2) {
    T_c2_c1 = rig.T_c1_c2->inverse();
  } else {
    T_c2_c1 = SE3d(SO3d::identity(), Vec3<double>(-rig.baseline_m, 0, 0));
  }
  const Vec3<double> t_c1_c2 = rig.T_c1_c2 ? rig.T_c1_c2->translation() : Vec3<double>(rig.baseline_m, 0, 0);
  if (!t_c1_c2.allFinite() || t_c1_c2.norm() <= 0.0)
    throw InvalidInput(where + ": zero or non-finite baseline (Stereo.T_c1_c2 / Stereo.b)");
  if (t_c1_c2.x() <= 0.0)
    throw InvalidInput(where + ": the right camera must be on the +x side of the left one (Stereo.T_c1_c2 x = " +
                       std::to_string(t_c1_c2.x()) + " m)");

  cv::Matx33d R;
  cv::Vec3d T;
  const Mat3<double> Rm = T_c2_c1.rotationMatrix();
  for (int i = 0; i < 3; ++i) {
    T[i] = T_c2_c1.translation()[i];
    for (int j = 0; j < 3; ++j) R(i, j) = Rm(i, j);
  }
  size_ = cv::Size(rig.width, rig.height);
  const cv::Mat K1(intrinsics(rig.left)), K2(intrinsics(rig.right));
  const cv::Mat D1 = distortion(rig.left), D2 = distortion(rig.right);
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, D1, K2, D2, size_, cv::Mat(R), cv::Mat(T), R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, alpha,
                    size_);
  cv::initUndistortRectifyMap(K1, D1, R1, P1, size_, CV_16SC2, map_l1_, map_l2_);
  cv::initUndistortRectifyMap(K2, D2, R2, P2, size_, CV_16SC2, map_r1_, map_r2_);

  const double f = P1.at<double>(0, 0);
  const double b = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
  if (!(std::isfinite(f) && f > 0 && std::isfinite(b) && b > 0))
    throw InvalidInput(where + ": rectification failed (focal length " + std::to_string(f) + " px, baseline " +
                       std::to_string(b) + " m); check the intrinsics and Stereo.T_c1_c2");
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R_rect_c1_(i, j) = R1.at<double>(i, j);

  PinholeCamera cam;
  cam.fx = f;
  cam.fy = P1.at<double>(1, 1);
  cam.cx = P1.at<double>(0, 2);
  cam.cy = P1.at<double>(1, 2);
  rectified_.left = cam;
  rectified_.right = cam;
  rectified_.baseline_m = b;
  rectified_.T_c1_c2.reset();
  rectified_.T_B_C = rig.T_B_C * SE3d(SO3d::fromMatrix(R_rect_c1_.transpose()), Vec3<double>::Zero());
}

StereoImages StereoRectification::rectify(const StereoImages& in) const {
  for (const cv::Mat* m : {&in.left, &in.right})
    if (m->empty() || m->type() != CV_8UC1 || m->size() != size_)
      throw InvalidInput("rectification: stereo pair " + std::to_string(in.t_ns) + " is not two " +
                         std::to_string(size_.width) + "x" + std::to_string(size_.height) +
                         " 8-bit grey images (got " + std::to_string(m->cols) + "x" + std::to_string(m->rows) +
                         ", type " + std::to_string(m->type()) + ")");
  StereoImages out;
  out.t_ns = in.t_ns;
  cv::remap(in.left, out.left, map_l1_, map_l2_, cv::INTER_LINEAR);
  cv::remap(in.right, out.right, map_r1_, map_r2_, cv::INTER_LINEAR);
  return out;
}

RigConfig rectifiedRig(const RigConfig& rig) {
  return rig.rectified() ? rig : StereoRectification(rig).rectifiedRig();
}

RectifyingSource::RectifyingSource(std::unique_ptr<SensorSource> inner, const RigConfig& rig, double alpha)
    : inner_(std::move(inner)), rect_(rig, alpha) {
  if (!inner_) throw InvalidInput("RectifyingSource: no source to wrap");
}

std::optional<SensorEvent> RectifyingSource::next() {
  std::optional<SensorEvent> e = inner_->next();
  if (!e) return e;
  if (const auto* pair = std::get_if<StereoImages>(&*e)) {
    try {
      return SensorEvent(rect_.rectify(*pair));
    } catch (const InvalidInput& ex) {
      return SensorEvent(SourceProblem{pair->t_ns, ex.what()});
    }
  }
  return e;
}

std::unique_ptr<SensorSource> rectifiedSource(std::unique_ptr<SensorSource> source, const RigConfig& rig) {
  if (rig.rectified()) return source;
  return std::make_unique<RectifyingSource>(std::move(source), rig);
}

}  // namespace furrow::slam
