#pragma once
/// @file
/// V4L2 capture with mmap streaming: format negotiation (YUYV preferred, MJPEG fallback, or
/// GREY), frame rate and exposure controls, CLOCK_MONOTONIC buffer time stamps, sequence numbers.

#include <string>
#include <vector>

#include "furrow/drivers/camera/frames.hpp"

namespace furrow::drivers::camera {

struct V4l2Config {
  std::string device = "/dev/video0";
  int width = 1280, height = 720;
  std::vector<PixelFormat> formats = {PixelFormat::kYuyv, PixelFormat::kMjpeg, PixelFormat::kGrey};  ///< preference order
  double fps = 30.0;            ///< requested frame rate [Hz] (0: leave the driver's)
  double exposure_s = 0.0;      ///< manual exposure [s] (0: automatic)
  int buffers = 4;              ///< mmap buffers
};

class V4l2Camera final : public FrameSource {
 public:
  /// Opens, negotiates and starts streaming; throws furrow::Error with the reason (missing
  /// device, not a capture device, no streaming, no acceptable format, mmap failure).
  explicit V4l2Camera(V4l2Config cfg);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  std::optional<RawFrame> next(int timeout_ms) override;

  PixelFormat format() const { return format_; }
  int width() const { return width_; }
  int height() const { return height_; }
  double fps() const { return fps_; }  ///< frame rate in force [Hz]
  /// Sequence-number drop accounting of the frames delivered so far.
  const DropCounter& drops() const { return drops_; }

 private:
  void setControl(std::uint32_t id, std::int32_t value, const char* what);

  V4l2Config cfg_;
  int fd_ = -1;
  struct Buffer {
    void* start = nullptr;
    std::size_t length = 0;
  };
  std::vector<Buffer> bufs_;
  int queued_index_ = -1;  // buffer handed out by the last next(), re-queued on the next call
  PixelFormat format_ = PixelFormat::kYuyv;
  int width_ = 0, height_ = 0, stride_ = 0;
  double fps_ = 0.0;
  bool streaming_ = false;
  DropCounter drops_;
};

}  // namespace furrow::drivers::camera
