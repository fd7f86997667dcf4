#include "furrow/drivers/gnss/receiver.hpp"

namespace furrow::drivers::gnss {

Receiver::Receiver(io::ByteStream& stream, Sink sink, int idle_flush_ms)
    : stream_(stream), assembler_(std::move(sink)), idle_flush_ms_(idle_flush_ms) {}

void Receiver::feed(std::span<const std::uint8_t> bytes, std::int64_t t_ns) {
  for (std::uint8_t b : bytes) {
    if (lexer_.idle()) frame_start_ns_ = t_ns;
    if (auto f = lexer_.feed(b)) assembler_.add(*f, frame_start_ns_);
  }
  last_data_ns_ = t_ns;
}

void Receiver::flush() {
  while (auto f = lexer_.drain()) assembler_.add(*f, frame_start_ns_);
  assembler_.flush();
}

io::ReadResult::Status Receiver::poll(int timeout_ms) {
  const io::ReadResult r = stream_.read(buf_, timeout_ms);
  using S = io::ReadResult::Status;
  switch (r.status) {
    case S::kData:
      feed(std::span<const std::uint8_t>(buf_.data(), r.n), r.t_ns);
      break;
    case S::kTimeout:
      if (r.t_ns - last_data_ns_ > static_cast<std::int64_t>(idle_flush_ms_) * 1000000LL) flush();
      break;
    case S::kDisconnected:
      // a partial frame cannot be completed by the next connection; the epoch state and the
      // counters survive
      lexer_.reset();
      assembler_.flush();
      break;
    case S::kEnd:
      flush();
      break;
  }
  return r.status;
}

}  // namespace furrow::drivers::gnss
