#pragma once
/// @file
/// Byte-at-a-time framer for a mixed NMEA 0183 / u-blox UBX stream.
///
/// Receivers interleave ASCII NMEA sentences (`$....*hh\r\n`) and binary UBX frames
/// (`0xB5 0x62 class id len_lo len_hi payload ck_a ck_b`, Fletcher-8 checksum over class..payload,
/// u-blox interface description §3.4). The lexer never allocates, never reads past its fixed
/// buffers, bounds every length and resynchronises on the next sync character after garbage.
/// When a UBX frame fails (bad checksum, length beyond the bound), the bytes after its first
/// sync byte are scanned again, so frames hidden behind a false or corrupted UBX header (e.g. a
/// bit error in the length field) are still found; replayed bytes are consumed on the following
/// `feed` calls, and `drain` delivers what is left at the end of the input.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace furrow::drivers::gnss {

/// Kind of a complete, checksum-verified frame.
enum class FrameKind : std::uint8_t { kNmea, kUbx };

/// A verified frame. The views point into the lexer's buffer and stay valid until the next
/// call of `StreamLexer::feed`.
struct Frame {
  FrameKind kind = FrameKind::kNmea;
  /// NMEA: the sentence from '$' up to (excluding) '*'; UBX: empty.
  std::string_view nmea;
  /// UBX: message class and id, and the payload (without header and checksum).
  std::uint8_t ubx_class = 0;
  std::uint8_t ubx_id = 0;
  std::span<const std::uint8_t> ubx_payload;
  /// The whole frame as received (NMEA without the line terminator).
  std::span<const std::uint8_t> raw;
};

/// Counters of the lexer since construction (or `resetStats`).
struct LexerStats {
  std::uint64_t bytes = 0;                   ///< bytes fed
  std::uint64_t nmea_sentences = 0;          ///< NMEA sentences with a valid checksum
  std::uint64_t ubx_frames = 0;              ///< UBX frames with a valid checksum
  std::uint64_t nmea_checksum_failures = 0;  ///< NMEA sentences with a wrong or missing checksum
  std::uint64_t ubx_checksum_failures = 0;   ///< UBX frames with a wrong Fletcher checksum
  std::uint64_t oversize = 0;                ///< frames dropped for exceeding the length bounds
  std::uint64_t resyncs = 0;  ///< times the lexer lost a frame or skipped garbage and re-hunted
  std::uint64_t garbage_bytes = 0;  ///< bytes skipped while hunting for a sync character
};

/// The framer. One instance per byte stream; not thread-safe.
class StreamLexer {
 public:
  /// Longest NMEA sentence accepted, from '$' to the last checksum digit [characters].
  /// NMEA 0183 allows 82 with CR LF; real receivers (u-blox PUBX, Trimble) exceed it.
  static constexpr std::size_t kMaxNmeaChars = 130;
  /// Largest UBX payload accepted [bytes] (u-blox's largest messages, e.g. NAV-SAT with many
  /// satellites or RXM-RAWX, stay below this).
  static constexpr std::size_t kMaxUbxPayload = 9216;

  /// Feed one byte; returns a frame when this byte (or a byte being re-scanned) completes one.
  std::optional<Frame> feed(std::uint8_t byte);

  /// At the end of the input: the next frame among the bytes still to be re-scanned (including
  /// those of a UBX frame left incomplete), if any. Call until it returns nullopt.
  std::optional<Frame> drain();

  /// True while a UBX frame is incomplete or bytes wait to be re-scanned (after `drain` has
  /// returned nullopt this is false).
  bool binaryPending() const {
    return replay_n_ > 0 || state_ == State::kUbxHeader || state_ == State::kUbxPayload ||
           state_ == State::kUbxCkA || state_ == State::kUbxCkB;
  }

  /// True when no frame is in progress and nothing waits to be re-scanned.
  bool idle() const { return state_ == State::kHunt && replay_n_ == 0; }

  /// Forget a partially received frame (e.g. after a reconnection).
  void reset();

  const LexerStats& stats() const { return stats_; }
  void resetStats() { stats_ = {}; }

 private:
  enum class State : std::uint8_t { kHunt, kNmea, kUbxSync2, kUbxHeader, kUbxPayload, kUbxCkA, kUbxCkB };

  std::optional<Frame> step(std::uint8_t byte);
  std::optional<Frame> pump();
  void failUbx();                      // re-scan the failed frame's bytes after its first one
  std::optional<Frame> endNmea();
  void startFrom(std::uint8_t byte);  // hunt state: look at one byte
  void lose();                        // abandon the current frame (count a resync)

  State state_ = State::kHunt;
  std::size_t n_ = 0;          // bytes in buf_
  std::size_t ubx_len_ = 0;    // payload length announced
  std::uint8_t ck_a_ = 0, ck_b_ = 0;
  bool hunting_garbage_ = false;
  LexerStats stats_;
  std::array<std::uint8_t, 6 + kMaxUbxPayload + 2> buf_{};
  // bytes waiting to be re-scanned (ring buffer)
  static constexpr std::size_t kReplayCap = 2 * (8 + kMaxUbxPayload);
  std::array<std::uint8_t, kReplayCap> replay_{};
  std::size_t replay_head_ = 0, replay_n_ = 0;
};

/// Fletcher-8 checksum of u-blox over `bytes` (class, id, length, payload).
void ubxChecksum(std::span<const std::uint8_t> bytes, std::uint8_t& ck_a, std::uint8_t& ck_b);

/// XOR checksum of an NMEA sentence body (characters between '$' and '*').
std::uint8_t nmeaChecksum(std::string_view body);

}  // namespace furrow::drivers::gnss
