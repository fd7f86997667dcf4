#include "furrow/drivers/imu/linux_transport.hpp"

#include <fcntl.h>
#include <gpiod.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <vector>

namespace furrow::drivers::imu {

namespace {
std::int64_t clockNs(clockid_t c) {
  timespec ts{};
  clock_gettime(c, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}
}  // namespace

LinuxI2cBus::LinuxI2cBus(const std::string& device, std::uint8_t address) : addr_(address), device_(device) {
  if (address > 0x7F) throw InvalidInput("i2c: address must be 7-bit");
  fd_ = ::open(device.c_str(), O_RDWR | O_CLOEXEC);
  if (fd_ < 0) throw furrow::Error("i2c: cannot open " + device + ": " + std::strerror(errno));
  unsigned long funcs = 0;
  if (ioctl(fd_, I2C_FUNCS, &funcs) < 0 || !(funcs & I2C_FUNC_I2C)) {
    ::close(fd_);
    fd_ = -1;
    throw furrow::Error("i2c: " + device + " does not support plain I2C transfers (I2C_RDWR)");
  }
}

LinuxI2cBus::~LinuxI2cBus() {
  if (fd_ >= 0) ::close(fd_);
}

void LinuxI2cBus::write(std::uint8_t reg, std::uint8_t value) {
  std::uint8_t buf[2] = {reg, value};
  i2c_msg msg{addr_, 0, 2, buf};
  i2c_rdwr_ioctl_data data{&msg, 1};
  if (ioctl(fd_, I2C_RDWR, &data) != 1)
    throw BusError("i2c: write to " + device_ + " failed: " + std::strerror(errno));
}

void LinuxI2cBus::read(std::uint8_t reg, std::span<std::uint8_t> out) {
  // write the register address, repeated start, read the bytes (one transaction)
  std::uint8_t r = reg;
  i2c_msg msgs[2] = {{addr_, 0, 1, &r},
                     {addr_, I2C_M_RD, static_cast<std::uint16_t>(out.size()), out.data()}};
  i2c_rdwr_ioctl_data data{msgs, 2};
  if (out.size() > 0xFFFF) throw InvalidInput("i2c: read too long");
  if (ioctl(fd_, I2C_RDWR, &data) != 2)
    throw BusError("i2c: read from " + device_ + " failed: " + std::strerror(errno));
}

void GpioEdgeSource::parseSpec(const std::string& spec, std::string& chip, unsigned& offset) {
  const auto colon = spec.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= spec.size())
    throw InvalidInput("gpio: expected CHIP:LINE (e.g. gpiochip0:17), got '" + spec + "'");
  chip = spec.substr(0, colon);
  const std::string num = spec.substr(colon + 1);
  char* end = nullptr;
  const unsigned long v = std::strtoul(num.c_str(), &end, 10);
  if (end == num.c_str() || *end != '\0' || v > 1023) throw InvalidInput("gpio: bad line offset '" + num + "'");
  offset = static_cast<unsigned>(v);
}

GpioEdgeSource::GpioEdgeSource(const std::string& spec, const std::string& consumer) {
  std::string chip;
  unsigned offset = 0;
  parseSpec(spec, chip, offset);
  chip_ = gpiod_chip_open_lookup(chip.c_str());
  if (!chip_) throw furrow::Error("gpio: cannot open chip " + chip + ": " + std::strerror(errno));
  line_ = gpiod_chip_get_line(chip_, offset);
  if (!line_) {
    gpiod_chip_close(chip_);
    throw furrow::Error("gpio: " + chip + " has no line " + std::to_string(offset));
  }
  if (gpiod_line_request_rising_edge_events(line_, consumer.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    gpiod_chip_close(chip_);
    throw furrow::Error("gpio: cannot request edge events on " + spec + ": " + why);
  }
}

GpioEdgeSource::~GpioEdgeSource() {
  if (line_) gpiod_line_release(line_);
  if (chip_) gpiod_chip_close(chip_);
}

std::size_t GpioEdgeSource::wait(std::span<std::int64_t> out, int timeout_ms) {
  timespec to{timeout_ms / 1000, (timeout_ms % 1000) * 1000000L};
  const int r = gpiod_line_event_wait(line_, &to);
  if (r < 0) throw furrow::Error(std::string("gpio: wait failed: ") + std::strerror(errno));
  if (r == 0 || out.empty()) return 0;
  gpiod_line_event ev[64];
  const unsigned max = static_cast<unsigned>(std::min<std::size_t>(out.size(), 64));
  const int n = gpiod_line_event_read_multiple(line_, ev, max);
  if (n < 0) throw furrow::Error(std::string("gpio: read failed: ") + std::strerror(errno));
  const std::int64_t mono = clockNs(CLOCK_MONOTONIC), real = clockNs(CLOCK_REALTIME);
  std::size_t k = 0;
  for (int i = 0; i < n; ++i) {
    if (ev[i].event_type != GPIOD_LINE_EVENT_RISING_EDGE) continue;
    std::int64_t t = static_cast<std::int64_t>(ev[i].ts.tv_sec) * 1000000000LL + ev[i].ts.tv_nsec;
    if (realtime_base_ < 0) realtime_base_ = std::llabs(t - real) < std::llabs(t - mono) ? 1 : 0;
    if (realtime_base_ == 1) t += mono - real;
    out[k++] = t;
  }
  return k;
}

}  // namespace furrow::drivers::imu
