#pragma once
/// @file
/// Linux serial transport: termios raw mode, non-blocking reads with poll(2), and automatic
/// reconnection when the device disappears (a USB receiver unplugged, a tty hung up).

#include <array>
#include <chrono>
#include <cstdint>
#include <string>

#include "furrow/drivers/io/byte_stream.hpp"

struct termios;  // <termios.h>

namespace furrow::drivers::io {

/// The line speeds [bit/s] the serial layer supports (those termios has a constant for),
/// ascending: what `termiosSpeed` and `SerialPort` accept, and what configurations validate.
inline constexpr std::array<int, 9> kSupportedBauds = {4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600};

/// Whether `baud` [bit/s] is one of `kSupportedBauds`.
constexpr bool isSupportedBaud(int baud) {
  for (int b : kSupportedBauds)
    if (b == baud) return true;
  return false;
}

/// The termios speed constant (speed_t: B4800 ... B921600) of a line speed [bit/s] of
/// `kSupportedBauds`; throws furrow::InvalidInput "<who>: unsupported baud rate N (supported:
/// 4800, ..., 921600)" for any other.
unsigned int termiosSpeed(int baud, const std::string& who = "serial");

/// Reads the settings of the terminal `fd` back (tcgetattr) after a tcsetattr of `wanted`, and
/// returns what did not take ("" when everything did): POSIX lets tcsetattr succeed when any one
/// of the changes took. Compared: the input and output speeds, the flags cfmakeraw clears (raw
/// mode), the character size, parity and stop bits, VMIN and VTIME. A speed read back as BOTHER
/// (a driver that keeps the rate in termios2 only) is accepted.
std::string termiosMismatch(int fd, const ::termios& wanted);

struct SerialConfig {
  std::string device;               ///< e.g. /dev/ttyACM0 or a udev /dev/serial/by-id link
  int baud = 115200;                ///< line speed [bit/s] (ignored by USB CDC-ACM devices)
  int retry_period_ms = 2000;       ///< reconnection attempt period [ms]
};

/// Counters of the port.
struct SerialStats {
  std::uint64_t bytes = 0;
  std::uint64_t opens = 0;        ///< successful opens (1 + reconnections)
  std::uint64_t disconnects = 0;  ///< hang-ups / read errors that closed the device
  std::uint64_t failed_opens = 0;
};

/// A serial port that reopens itself. `read` never throws for a vanished device: it reports
/// `kDisconnected` once, then `kTimeout` while it retries every `retry_period_ms`.
class SerialPort final : public ByteStream {
 public:
  /// Opens the device; throws furrow::InvalidInput for an unsupported baud rate and
  /// furrow::Error if the device cannot be opened now (use `openLater` to tolerate that).
  explicit SerialPort(SerialConfig cfg);
  /// Like the constructor but a missing device is retried in `read` instead of thrown.
  static SerialPort openLater(SerialConfig cfg);
  SerialPort(SerialPort&&) noexcept;
  SerialPort& operator=(SerialPort&&) = delete;
  ~SerialPort() override;

  ReadResult read(std::span<std::uint8_t> buf, int timeout_ms) override;
  bool isOpen() const { return fd_ >= 0; }
  const SerialStats& stats() const { return stats_; }
  const std::string& lastError() const { return last_error_; }

 private:
  struct Later {};
  SerialPort(SerialConfig cfg, Later);
  bool tryOpen();
  void closeFd();

  SerialConfig cfg_;
  int fd_ = -1;
  std::int64_t next_retry_ns_ = 0;
  SerialStats stats_;
  std::string last_error_;
};

/// A capture file played as a byte stream (read as fast as asked; time = read time).
class FileStream final : public ByteStream {
 public:
  explicit FileStream(const std::string& path);  ///< throws furrow::Error if unreadable
  ~FileStream() override;
  FileStream(const FileStream&) = delete;
  FileStream& operator=(const FileStream&) = delete;
  ReadResult read(std::span<std::uint8_t> buf, int timeout_ms) override;

 private:
  int fd_ = -1;
};

}  // namespace furrow::drivers::io
