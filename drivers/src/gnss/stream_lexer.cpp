#include "furrow/drivers/gnss/stream_lexer.hpp"

namespace furrow::drivers::gnss {

namespace {
constexpr std::uint8_t kUbxSync1 = 0xB5;
constexpr std::uint8_t kUbxSync2 = 0x62;

int hexValue(std::uint8_t c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}
}  // namespace

void ubxChecksum(std::span<const std::uint8_t> bytes, std::uint8_t& ck_a, std::uint8_t& ck_b) {
  std::uint8_t a = 0, b = 0;
  for (std::uint8_t x : bytes) {
    a = static_cast<std::uint8_t>(a + x);
    b = static_cast<std::uint8_t>(b + a);
  }
  ck_a = a;
  ck_b = b;
}

std::uint8_t nmeaChecksum(std::string_view body) {
  std::uint8_t x = 0;
  for (char c : body) x ^= static_cast<std::uint8_t>(c);
  return x;
}

void StreamLexer::reset() {
  replay_n_ = 0;
  state_ = State::kHunt;
  n_ = 0;
  ubx_len_ = 0;
  hunting_garbage_ = false;
}

void StreamLexer::lose() {
  ++stats_.resyncs;
  hunting_garbage_ = true;  // the garbage that follows belongs to this resync
  state_ = State::kHunt;
  n_ = 0;
}

void StreamLexer::startFrom(std::uint8_t byte) {
  if (byte == '$') {
    hunting_garbage_ = false;
    buf_[0] = byte;
    n_ = 1;
    state_ = State::kNmea;
  } else if (byte == kUbxSync1) {
    hunting_garbage_ = false;
    buf_[0] = byte;
    n_ = 1;
    state_ = State::kUbxSync2;
  } else if (byte == '\r' || byte == '\n') {
    // line terminators between sentences are not garbage
  } else {
    ++stats_.garbage_bytes;
    if (!hunting_garbage_) {
      hunting_garbage_ = true;
      ++stats_.resyncs;
    }
  }
}

std::optional<Frame> StreamLexer::endNmea() {
  state_ = State::kHunt;
  const std::size_t n = n_;
  n_ = 0;
  // shortest useful: "$XXXXX*hh" ; checksum is mandatory here
  if (n < 4 || buf_[n - 3] != '*') {
    ++stats_.nmea_checksum_failures;
    return std::nullopt;
  }
  const int hi = hexValue(buf_[n - 2]);
  const int lo = hexValue(buf_[n - 1]);
  const std::string_view body(reinterpret_cast<const char*>(buf_.data()) + 1, n - 4);
  if (hi < 0 || lo < 0 || nmeaChecksum(body) != static_cast<std::uint8_t>(hi * 16 + lo)) {
    ++stats_.nmea_checksum_failures;
    return std::nullopt;
  }
  ++stats_.nmea_sentences;
  Frame f;
  f.kind = FrameKind::kNmea;
  f.nmea = std::string_view(reinterpret_cast<const char*>(buf_.data()), n - 3);
  f.raw = std::span<const std::uint8_t>(buf_.data(), n);
  return f;
}

std::optional<Frame> StreamLexer::feed(std::uint8_t byte) {
  ++stats_.bytes;
  if (replay_n_ == 0) return step(byte);
  if (replay_n_ == kReplayCap) {  // cannot happen by construction (see failUbx); stay safe
    replay_head_ = (replay_head_ + 1) % kReplayCap;
    --replay_n_;
    ++stats_.resyncs;
  }
  replay_[(replay_head_ + replay_n_) % kReplayCap] = byte;
  ++replay_n_;
  return pump();
}

std::optional<Frame> StreamLexer::drain() {
  for (;;) {
    if (auto f = pump()) return f;
    // the input ended inside a UBX frame that can no longer complete: re-scan its bytes (each
    // round drops at least that frame's first byte, so this ends)
    if (state_ == State::kUbxHeader || state_ == State::kUbxPayload || state_ == State::kUbxCkA ||
        state_ == State::kUbxCkB) {
      failUbx();
      continue;
    }
    return std::nullopt;
  }
}

std::optional<Frame> StreamLexer::pump() {
  while (replay_n_ > 0) {
    const std::uint8_t b = replay_[replay_head_];
    replay_head_ = (replay_head_ + 1) % kReplayCap;
    --replay_n_;
    if (auto f = step(b)) return f;
  }
  return std::nullopt;
}

void StreamLexer::failUbx() {
  // bytes of the failed frame after its first sync byte go back in front of the queue
  std::size_t k = n_ > 0 ? n_ - 1 : 0;
  if (k + replay_n_ > kReplayCap) k = kReplayCap - replay_n_;  // bounded (never reached: k ≤ 9225)
  replay_head_ = (replay_head_ + kReplayCap - k) % kReplayCap;
  for (std::size_t i = 0; i < k; ++i) replay_[(replay_head_ + i) % kReplayCap] = buf_[1 + i];
  replay_n_ += k;
  ++stats_.resyncs;
  hunting_garbage_ = true;
  state_ = State::kHunt;
  n_ = 0;
}

std::optional<Frame> StreamLexer::step(std::uint8_t byte) {
  switch (state_) {
    case State::kHunt:
      startFrom(byte);
      return std::nullopt;

    case State::kNmea:
      if (byte == '\r' || byte == '\n') return endNmea();
      if (byte == '$' || byte == kUbxSync1 || byte < 0x20 || byte > 0x7E) {
        lose();  // a new frame starts inside a sentence, or binary garbage
        startFrom(byte);
        return std::nullopt;
      }
      if (n_ >= kMaxNmeaChars) {
        ++stats_.oversize;
        lose();  // the rest of this line is garbage, counted with this resync
        return std::nullopt;
      }
      buf_[n_++] = byte;
      return std::nullopt;

    case State::kUbxSync2:
      if (byte == kUbxSync2) {
        buf_[n_++] = byte;
        state_ = State::kUbxHeader;
      } else {
        lose();
        startFrom(byte);
      }
      return std::nullopt;

    case State::kUbxHeader:
      buf_[n_++] = byte;
      if (n_ == 6) {
        ubx_len_ = static_cast<std::size_t>(buf_[4]) | (static_cast<std::size_t>(buf_[5]) << 8);
        if (ubx_len_ > kMaxUbxPayload) {
          ++stats_.oversize;
          failUbx();
        } else {
          state_ = ubx_len_ == 0 ? State::kUbxCkA : State::kUbxPayload;
        }
      }
      return std::nullopt;

    case State::kUbxPayload:
      buf_[n_++] = byte;
      if (n_ == 6 + ubx_len_) state_ = State::kUbxCkA;
      return std::nullopt;

    case State::kUbxCkA:
      ck_a_ = byte;
      buf_[n_++] = byte;
      state_ = State::kUbxCkB;
      return std::nullopt;

    case State::kUbxCkB: {
      ck_b_ = byte;
      buf_[n_++] = byte;
      std::uint8_t a = 0, b = 0;
      ubxChecksum(std::span<const std::uint8_t>(buf_.data() + 2, 4 + ubx_len_), a, b);
      const std::size_t len = ubx_len_;
      if (a != ck_a_ || b != ck_b_) {
        ++stats_.ubx_checksum_failures;
        failUbx();
        return std::nullopt;
      }
      state_ = State::kHunt;
      n_ = 0;
      ++stats_.ubx_frames;
      Frame f;
      f.kind = FrameKind::kUbx;
      f.ubx_class = buf_[2];
      f.ubx_id = buf_[3];
      f.ubx_payload = std::span<const std::uint8_t>(buf_.data() + 6, len);
      f.raw = std::span<const std::uint8_t>(buf_.data(), 8 + len);
      return f;
    }
  }
  return std::nullopt;
}

}  // namespace furrow::drivers::gnss
