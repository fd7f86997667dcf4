#pragma once
/// @file
/// Linux transports for the IMU: an I2C register bus over /dev/i2c-N (ioctl I2C_RDWR, one
/// combined write-register/read transaction with a repeated start) and data-ready edges from a
/// GPIO line through libgpiod 1.6 with kernel time stamps.

#include <cstdint>
#include <string>

#include "furrow/drivers/imu/interfaces.hpp"

struct gpiod_chip;
struct gpiod_line;

namespace furrow::drivers::imu {

class LinuxI2cBus final : public RegisterBus {
 public:
  /// Opens `device` (e.g. /dev/i2c-1) for the 7-bit `address`; throws furrow::Error with the
  /// reason if the adapter cannot be opened or lacks plain I2C transfers.
  LinuxI2cBus(const std::string& device, std::uint8_t address);
  ~LinuxI2cBus() override;
  LinuxI2cBus(const LinuxI2cBus&) = delete;
  LinuxI2cBus& operator=(const LinuxI2cBus&) = delete;
  void write(std::uint8_t reg, std::uint8_t value) override;
  void read(std::uint8_t reg, std::span<std::uint8_t> out) override;

 private:
  int fd_ = -1;
  std::uint8_t addr_;
  std::string device_;
};

/// Rising edges of one GPIO line ("gpiochip0:17": chip name, path or number, and line offset).
///
/// Time base: the GPIO character device stamps events in-kernel, with CLOCK_MONOTONIC since
/// Linux 5.7 and CLOCK_REALTIME before. The first events are compared with both clocks and, if
/// they are on the realtime base, shifted onto CLOCK_MONOTONIC (re-measured each call).
class GpioEdgeSource final : public EdgeSource {
 public:
  explicit GpioEdgeSource(const std::string& spec, const std::string& consumer = "furrow-imu");
  ~GpioEdgeSource() override;
  GpioEdgeSource(const GpioEdgeSource&) = delete;
  GpioEdgeSource& operator=(const GpioEdgeSource&) = delete;
  std::size_t wait(std::span<std::int64_t> out, int timeout_ms) override;

  /// Parse "chip:offset"; throws furrow::InvalidInput.
  static void parseSpec(const std::string& spec, std::string& chip, unsigned& offset);

 private:
  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
  int realtime_base_ = -1;  // -1 unknown, 0 monotonic, 1 realtime
};

}  // namespace furrow::drivers::imu
