#pragma once
/// @file
/// GNSS receiver driver: byte stream → lexer → epoch assembler → solutions, with host time
/// stamps.
///
/// Host time stamp and latency: each solution's `fix.t_ns` is the CLOCK_MONOTONIC time at which
/// the read that delivered the first byte of the epoch's first message returned. The receiver
/// starts sending an epoch after computing it (u-blox M8/F9: typically 20-100 ms after the
/// measurement instant, growing with the number of messages and satellites), then the bytes
/// cross the UART (115200 baud: 87 µs per byte) or USB CDC (1 ms frames), then poll(2) wakes up.
/// So t_ns lags the true measurement time by a receiver-dependent, roughly constant 20-100 ms
/// plus at most one read of jitter; for fusion prefer `fix.t_utc_ns` with an estimated
/// UTC→monotonic offset, and use t_ns to estimate that offset.

#include <array>
#include <functional>

#include "furrow/drivers/gnss/epoch_assembler.hpp"
#include "furrow/drivers/gnss/stream_lexer.hpp"
#include "furrow/drivers/io/byte_stream.hpp"

namespace furrow::drivers::gnss {

class Receiver {
 public:
  using Sink = std::function<void(const Solution&)>;
  /// `idle_flush_ms`: emit an open epoch when no byte arrived for this long [ms].
  Receiver(io::ByteStream& stream, Sink sink, int idle_flush_ms = 300);

  /// Read once (waiting at most `timeout_ms`) and process what arrived. Returns the read
  /// status; solutions go to the sink.
  io::ReadResult::Status poll(int timeout_ms);
  /// Process a chunk of bytes that arrived at `t_ns` (for callers that own the I/O).
  void feed(std::span<const std::uint8_t> bytes, std::int64_t t_ns);
  /// End of input: process the bytes still being re-scanned, then emit the pending epoch.
  void flush();

  const LexerStats& lexerStats() const { return lexer_.stats(); }
  const AssemblerStats& assemblerStats() const { return assembler_.stats(); }

 private:
  io::ByteStream& stream_;
  StreamLexer lexer_;
  EpochAssembler assembler_;
  int idle_flush_ms_;
  std::int64_t last_data_ns_ = 0;
  std::int64_t frame_start_ns_ = 0;
  std::array<std::uint8_t, 4096> buf_{};
};

}  // namespace furrow::drivers::gnss
