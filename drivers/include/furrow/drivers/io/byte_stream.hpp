#pragma once
/// @file
/// The byte-stream interface protocol drivers read from (serial port, file, test double).

#include <cstddef>
#include <cstdint>
#include <span>

namespace furrow::drivers::io {

/// Outcome of one read.
struct ReadResult {
  enum class Status : std::uint8_t {
    kData,          ///< `n` > 0 bytes were read
    kTimeout,       ///< nothing arrived within the timeout
    kDisconnected,  ///< the device went away (it may come back: see `SerialPort`)
    kEnd,           ///< end of a finite stream (file)
  };
  Status status = Status::kTimeout;
  std::size_t n = 0;      ///< bytes read
  std::int64_t t_ns = 0;  ///< CLOCK_MONOTONIC time at which the bytes were seen [ns]
};

class ByteStream {
 public:
  virtual ~ByteStream() = default;
  /// Read up to `buf.size()` bytes, waiting at most `timeout_ms` [ms] for the first one.
  virtual ReadResult read(std::span<std::uint8_t> buf, int timeout_ms) = 0;
};

/// CLOCK_MONOTONIC now [ns].
std::int64_t monotonicNowNs();

}  // namespace furrow::drivers::io
