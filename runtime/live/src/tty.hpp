#pragma once
/// @file
/// Internal helpers of the live runtime for terminals: the pseudo-terminals of the HIL NMEA
/// player and of the NMEA publisher, and serial devices the NMEA stream is published to.
/// Every failure throws furrow::Error naming the device and the call that failed.
#include <string>

namespace furrow::live::detail {

/// A new pseudo-terminal: the master side (ours, non-blocking, close-on-exec) and the slave path
/// (raw mode set, closed again: the consumer opens it by name, as a device).
struct RawPty {
  int master_fd = -1;
  std::string slave_path;
};
RawPty openRawPty();

/// Raw mode (8N1, no echo, no flow control) at `baud` [bit/s] on the terminal `fd` (`device`
/// names it in errors); `baud` ≤ 0 keeps the current speed. Throws furrow::InvalidInput for a
/// speed termios has no constant for, furrow::Error when tcgetattr / tcsetattr fail or when the
/// settings read back after tcsetattr are not the ones set.
void setRawTty(int fd, const std::string& device, int baud);

/// Adds O_NONBLOCK to `fd`; throws furrow::Error naming `device` when fcntl fails.
void setNonBlocking(int fd, const std::string& device);

}  // namespace furrow::live::detail
