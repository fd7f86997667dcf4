// Exercises each target library once and prints what it saw; exits 1 on any surprise.
#include <GeographicLib/LocalCartesian.hpp>
#include <cairo.h>
#include <gpiod.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace {
bool check(bool ok, const char* what) {
  std::printf("%-12s %s\n", what, ok ? "ok" : "FAILED");
  return ok;
}
}  // namespace

int main() {
  bool ok = true;

  // OpenCV: ORB on a synthetic checkerboard, PNG round trip, and a Rodrigues round trip.
  cv::Mat img(376, 672, CV_8UC1, cv::Scalar(0));
  for (int r = 0; r < img.rows; r += 32)
    for (int c = (r / 32) % 2 * 32; c < img.cols; c += 64) cv::rectangle(img, cv::Rect(c, r, 32, 32), 255, -1);
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  cv::ORB::create(500)->detectAndCompute(img, cv::noArray(), kps, desc);
  std::printf("opencv %s: %zu ORB keypoints\n", CV_VERSION, kps.size());
  ok = check(kps.size() > 50 && desc.rows == static_cast<int>(kps.size()), "orb") && ok;
  std::vector<unsigned char> png;
  ok = check(cv::imencode(".png", img, png) && cv::norm(cv::imdecode(png, cv::IMREAD_GRAYSCALE), img, cv::NORM_INF) == 0,
             "imgcodecs") && ok;
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.1, -0.2, 0.3), R, back;
  cv::Rodrigues(rvec, R);
  cv::Rodrigues(R, back);
  ok = check(cv::norm(back, rvec) < 1e-12, "calib3d") && ok;

  // GeographicLib: 100 m north in ENU.
  const GeographicLib::LocalCartesian enu(-33.0, -60.0, 25.0);
  double e = 0, n = 0, u = 0;
  enu.Forward(-33.0 + 100.0 / 110900.0, -60.0, 25.0, e, n, u);
  ok = check(std::abs(e) < 1e-6 && std::abs(n - 100.0) < 0.5, "geographic") && ok;

  // libgpiod: the library answers (no GPIO chip is needed for the version string).
  std::printf("libgpiod %s\n", gpiod_version_string());
  ok = check(gpiod_version_string()[0] != '\0', "gpiod") && ok;

  // yaml-cpp: parse a small map.
  const YAML::Node node = YAML::Load("camera: {fx: 458.654, width: 752}");
  ok = check(node["camera"]["width"].as<int>() == 752 && std::abs(node["camera"]["fx"].as<double>() - 458.654) < 1e-12,
             "yaml-cpp") && ok;

  // cairo: draw into an image surface and read a pixel back.
  cairo_surface_t* surf = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 16, 16);
  cairo_t* cr = cairo_create(surf);
  cairo_set_source_rgb(cr, 1.0, 0.0, 0.0);
  cairo_paint(cr);
  cairo_surface_flush(surf);
  const auto* px = reinterpret_cast<const unsigned int*>(cairo_image_surface_get_data(surf));
  ok = check(px[0] == 0xffff0000u, "cairo") && ok;
  cairo_destroy(cr);
  cairo_surface_destroy(surf);

  std::printf("probe: %s\n", ok ? "OK" : "FAILED");
  return ok ? 0 : 1;
}
