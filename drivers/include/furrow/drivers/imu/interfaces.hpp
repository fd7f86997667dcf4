#pragma once
/// @file
/// Small interfaces the IMU driver talks through: a register bus (I2C) and a source of
/// data-ready edge events (GPIO). Linux implementations in `linux_transport.hpp`; tests use an
/// emulated chip (`mpu9250_emulator.hpp`, also the HIL mode of furrow-run).

#include <cstdint>
#include <span>

#include "furrow/common/error.hpp"

namespace furrow::drivers::imu {

/// A failed bus transaction (NACK, arbitration lost, timeout, device gone).
class BusError : public furrow::Error {
 public:
  using furrow::Error::Error;
};

/// Byte-wide register access of one device.
class RegisterBus {
 public:
  virtual ~RegisterBus() = default;
  /// Write one register; throws BusError.
  virtual void write(std::uint8_t reg, std::uint8_t value) = 0;
  /// Read `out.size()` consecutive registers (or one FIFO register repeatedly, as the device
  /// defines) starting at `reg` in one transaction; throws BusError.
  virtual void read(std::uint8_t reg, std::span<std::uint8_t> out) = 0;
  /// Wait `ms` milliseconds (the chip's reset and start-up times). Real buses sleep; an
  /// emulated chip advances its own clock.
  virtual void sleepMs(int ms);
};

/// Rising edges of an interrupt line with kernel time stamps.
class EdgeSource {
 public:
  virtual ~EdgeSource() = default;
  /// Wait at most `timeout_ms` for edges; writes the CLOCK_MONOTONIC time stamps [ns] of all
  /// pending edges (oldest first, at most out.size()) and returns how many (0 on timeout).
  virtual std::size_t wait(std::span<std::int64_t> out, int timeout_ms) = 0;
};

}  // namespace furrow::drivers::imu
