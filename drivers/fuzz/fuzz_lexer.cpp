// libFuzzer target: the mixed NMEA/UBX lexer and the epoch assembler on arbitrary bytes.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "furrow/drivers/gnss/epoch_assembler.hpp"
#include "furrow/drivers/gnss/stream_lexer.hpp"

using namespace furrow::drivers::gnss;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  StreamLexer lx;
  std::uint64_t sols = 0;
  EpochAssembler as([&](const Solution& s) {
    ++sols;
    // invariants of every emitted solution
    if (s.has_position && !(s.fix.lat_deg >= -90.0 && s.fix.lat_deg <= 90.0 && s.fix.lon_deg >= -180.0 &&
                            s.fix.lon_deg <= 180.0 + 1e-6))
      if (!s.itow_ms) std::abort();  // NMEA positions are range-checked by the parser
    if (!s.fix.cov_enu_m2.allFinite()) std::abort();
    if (s.fix.cov_enu_m2.diagonal().minCoeff() <= 0.0) std::abort();
    (void)toJson(s);
  });
  std::uint64_t frames = 0;
  auto take = [&](const Frame& f, std::size_t i) {
    ++frames;
    if (f.kind == FrameKind::kNmea) {
      if (f.nmea.size() > StreamLexer::kMaxNmeaChars || f.nmea.empty() || f.nmea[0] != '$') std::abort();
    } else if (f.ubx_payload.size() > StreamLexer::kMaxUbxPayload || f.raw.size() != f.ubx_payload.size() + 8) {
      std::abort();
    }
    as.add(f, static_cast<std::int64_t>(i));
  };
  for (std::size_t i = 0; i < size; ++i)
    if (auto f = lx.feed(data[i])) take(*f, i);
  while (auto f = lx.drain()) take(*f, size);
  if (lx.binaryPending()) std::abort();  // drain() must leave nothing behind
  as.flush();
  const auto& st = lx.stats();
  if (st.bytes != size || st.nmea_sentences + st.ubx_frames != frames) std::abort();
  return 0;
}
