// furrow-cam-cat: capture greyscale frames from a V4L2 camera, optionally split a side-by-side
// stereo stream, write them as PNG files and print one JSON line per frame.
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/drivers/camera/v4l2_camera.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }
int usage() {
  std::fprintf(stderr,
               "usage: furrow-cam-cat --device /dev/video0 --out DIR [--width W --height H] [--fps F]\n"
               "  [--exposure-ms MS] [--format yuyv|mjpeg|grey] [--sbs] [--count N]\n"
               "  --sbs: the stream is side-by-side stereo (e.g. ZED 2560x720): write left/ and right/\n");
  return 2;
}
}  // namespace

int main(int argc, char** argv) {
  using namespace furrow::drivers::camera;
  V4l2Config cfg;
  std::string out;
  bool sbs = false;
  long count = -1;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw furrow::InvalidInput(a + " needs a value");
        return argv[++i];
      };
      if (a == "--device") cfg.device = value();
      else if (a == "--out") out = value();
      else if (a == "--width") cfg.width = std::stoi(value());
      else if (a == "--height") cfg.height = std::stoi(value());
      else if (a == "--fps") cfg.fps = std::stod(value());
      else if (a == "--exposure-ms") cfg.exposure_s = std::stod(value()) * 1e-3;
      else if (a == "--count") count = std::stol(value());
      else if (a == "--sbs") sbs = true;
      else if (a == "--format") {
        const std::string v = value();
        cfg.formats = {v == "mjpeg" ? PixelFormat::kMjpeg : v == "grey" ? PixelFormat::kGrey : PixelFormat::kYuyv};
      } else return usage();
    }
    if (out.empty()) return usage();
    namespace fs = std::filesystem;
    fs::create_directories(sbs ? fs::path(out) / "left" : fs::path(out));
    if (sbs) fs::create_directories(fs::path(out) / "right");
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
    V4l2Camera cam(cfg);
    std::fprintf(stderr, "furrow-cam-cat: %dx%d %s at %.2f Hz\n", cam.width(), cam.height(),
                 cam.format() == PixelFormat::kMjpeg ? "MJPEG" : cam.format() == PixelFormat::kGrey ? "GREY" : "YUYV",
                 cam.fps());
    long n = 0;
    while (!g_stop && (count < 0 || n < count)) {
      auto raw = cam.next(1000);
      if (!raw) continue;
      const GreyFrame g = toGrey(*raw);
      const std::string name = std::to_string(g.t_ns) + ".png";
      if (sbs) {
        const StereoFrame s = splitSideBySide(g);
        cv::imwrite((fs::path(out) / "left" / name).string(), s.left.image);
        cv::imwrite((fs::path(out) / "right" / name).string(), s.right.image);
      } else {
        cv::imwrite((fs::path(out) / name).string(), g.image);
      }
      std::printf("{\"t_ns\":%lld,\"sequence\":%u,\"dropped_total\":%llu,\"file\":\"%s\"}\n",
                  static_cast<long long>(g.t_ns), g.sequence, static_cast<unsigned long long>(cam.drops().dropped()),
                  name.c_str());
      std::fflush(stdout);
      ++n;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "furrow-cam-cat: %s\n", e.what());
    return 1;
  }
  return 0;
}
