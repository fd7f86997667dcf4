#include "furrow/drivers/camera/v4l2_camera.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "furrow/common/error.hpp"

namespace furrow::drivers::camera {

namespace {
int xioctl(int fd, unsigned long req, void* arg) {
  int r;
  do r = ioctl(fd, req, arg);
  while (r < 0 && errno == EINTR);
  return r;
}
std::string err(const std::string& what) { return "v4l2: " + what + ": " + std::strerror(errno); }
}  // namespace

V4l2Camera::V4l2Camera(V4l2Config cfg) : cfg_(std::move(cfg)) {
  if (cfg_.width <= 0 || cfg_.height <= 0 || cfg_.buffers < 2 || cfg_.formats.empty() || !(cfg_.fps >= 0.0) ||
      !(cfg_.exposure_s >= 0.0))
    throw InvalidInput("v4l2: invalid configuration");
  fd_ = ::open(cfg_.device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw furrow::Error(err("cannot open " + cfg_.device));
  try {
    v4l2_capability cap{};
    if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) throw furrow::Error(err(cfg_.device + " is not a V4L2 device"));
    const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) throw furrow::Error("v4l2: " + cfg_.device + " cannot capture video");
    if (!(caps & V4L2_CAP_STREAMING)) throw furrow::Error("v4l2: " + cfg_.device + " does not support streaming I/O");

    // format negotiation: the first preferred format the driver accepts at the asked size
    bool ok = false;
    for (PixelFormat pf : cfg_.formats) {
      v4l2_format fmt{};
      fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      fmt.fmt.pix.width = static_cast<std::uint32_t>(cfg_.width);
      fmt.fmt.pix.height = static_cast<std::uint32_t>(cfg_.height);
      fmt.fmt.pix.pixelformat = static_cast<std::uint32_t>(pf);
      fmt.fmt.pix.field = V4L2_FIELD_NONE;
      if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) continue;
      if (fmt.fmt.pix.pixelformat != static_cast<std::uint32_t>(pf)) continue;  // driver substituted
      format_ = pf;
      width_ = static_cast<int>(fmt.fmt.pix.width);
      height_ = static_cast<int>(fmt.fmt.pix.height);
      stride_ = static_cast<int>(fmt.fmt.pix.bytesperline);
      ok = true;
      break;
    }
    if (!ok) throw furrow::Error("v4l2: " + cfg_.device + " offers none of the requested pixel formats");

    if (cfg_.fps > 0.0) {
      v4l2_streamparm parm{};
      parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(cfg_.fps * 1000.0));
      if (xioctl(fd_, VIDIOC_S_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0)
        fps_ = static_cast<double>(parm.parm.capture.timeperframe.denominator) / parm.parm.capture.timeperframe.numerator;
    }
    if (cfg_.exposure_s > 0.0) {
      setControl(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "manual exposure");
      setControl(V4L2_CID_EXPOSURE_ABSOLUTE, static_cast<std::int32_t>(std::lround(cfg_.exposure_s * 1e4)),
                 "exposure [100 µs]");
    }

    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(cfg_.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) throw furrow::Error(err("REQBUFS"));
    if (req.count < 2) throw furrow::Error("v4l2: driver granted fewer than 2 buffers");
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) throw furrow::Error(err("QUERYBUF"));
      void* p = mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
      if (p == MAP_FAILED) throw furrow::Error(err("mmap"));
      bufs_.push_back({p, b.length});
      if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) throw furrow::Error(err("QBUF"));
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) throw furrow::Error(err("STREAMON"));
    streaming_ = true;
  } catch (...) {
    for (auto& b : bufs_) munmap(b.start, b.length);
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

V4l2Camera::~V4l2Camera() {
  if (fd_ < 0) return;
  if (streaming_) {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(fd_, VIDIOC_STREAMOFF, &type);
  }
  for (auto& b : bufs_) munmap(b.start, b.length);
  ::close(fd_);
}

void V4l2Camera::setControl(std::uint32_t id, std::int32_t value, const char* what) {
  v4l2_control c{id, value};
  if (xioctl(fd_, VIDIOC_S_CTRL, &c) < 0) throw furrow::Error(err(std::string("cannot set ") + what));
}

std::optional<RawFrame> V4l2Camera::next(int timeout_ms) {
  if (queued_index_ >= 0) {  // give the previous buffer back to the driver
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = static_cast<std::uint32_t>(queued_index_);
    if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) throw furrow::Error(err("QBUF"));
    queued_index_ = -1;
  }
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0 && errno != EINTR) throw furrow::Error(err("poll"));
  if (r <= 0) return std::nullopt;
  if (p.revents & (POLLERR | POLLHUP)) throw furrow::Error("v4l2: device error or disconnect");
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
    if (errno == EAGAIN) return std::nullopt;
    throw furrow::Error(err("DQBUF"));
  }
  queued_index_ = static_cast<int>(b.index);
  if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC)
    throw furrow::Error("v4l2: buffer time stamps are not CLOCK_MONOTONIC");
  if (b.flags & V4L2_BUF_FLAG_ERROR) return std::nullopt;  // corrupted frame: skip (sequence shows it)
  RawFrame f;
  f.data = std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(bufs_[b.index].start), b.bytesused);
  f.format = format_;
  f.width = width_;
  f.height = height_;
  f.stride_bytes = stride_;
  f.t_ns = static_cast<TimeNs>(b.timestamp.tv_sec) * 1000000000LL + static_cast<TimeNs>(b.timestamp.tv_usec) * 1000LL;
  f.sequence = b.sequence;
  drops_.update(b.sequence);
  return f;
}

}  // namespace furrow::drivers::camera
