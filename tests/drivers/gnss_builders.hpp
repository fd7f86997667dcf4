#pragma once
// Test helpers that build NMEA sentences and UBX frames with correct checksums.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "furrow/drivers/gnss/stream_lexer.hpp"

namespace gnsstest {

/// "$" + body + "*hh\r\n"
inline std::string sentence(const std::string& body) {
  char ck[8];
  std::snprintf(ck, sizeof ck, "*%02X\r\n", furrow::drivers::gnss::nmeaChecksum(body));
  return "$" + body + ck;
}

/// Little-endian payload writer.
struct Payload {
  std::vector<std::uint8_t> b;
  explicit Payload(std::size_t n) : b(n, 0) {}
  void u1(std::size_t o, std::uint8_t v) { b.at(o) = v; }
  void u2(std::size_t o, std::uint16_t v) { u1(o, v & 0xFF), u1(o + 1, v >> 8); }
  void u4(std::size_t o, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) u1(o + i, static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void i4(std::size_t o, std::int32_t v) { u4(o, static_cast<std::uint32_t>(v)); }
  void r4(std::size_t o, float f) {
    std::uint32_t bits;
    std::memcpy(&bits, &f, 4);
    u4(o, bits);
  }
};

inline std::vector<std::uint8_t> ubxFrame(std::uint8_t cls, std::uint8_t id, const std::vector<std::uint8_t>& payload) {
  std::vector<std::uint8_t> f{0xB5, 0x62, cls, id, static_cast<std::uint8_t>(payload.size() & 0xFF),
                              static_cast<std::uint8_t>(payload.size() >> 8)};
  for (auto x : payload) f.push_back(x);
  std::uint8_t a, b;
  furrow::drivers::gnss::ubxChecksum(std::span<const std::uint8_t>(f.data() + 2, f.size() - 2), a, b);
  f.push_back(a);
  f.push_back(b);
  return f;
}

inline void append(std::vector<std::uint8_t>& out, const std::string& s) { out.insert(out.end(), s.begin(), s.end()); }
inline void append(std::vector<std::uint8_t>& out, const std::vector<std::uint8_t>& s) {
  out.insert(out.end(), s.begin(), s.end());
}

/// A NAV-PVT payload for a given UTC time and position.
inline std::vector<std::uint8_t> navPvt(std::uint32_t itow_ms, int y, int mo, int d, int h, int mi, int s,
                                        std::int32_t nano, std::uint8_t fix_type, std::uint8_t flags,
                                        std::int32_t lat_1e7, std::int32_t lon_1e7, std::int32_t height_mm,
                                        std::int32_t hmsl_mm, std::uint32_t hacc_mm, std::uint32_t vacc_mm,
                                        std::uint8_t num_sv = 12) {
  Payload p(92);
  p.u4(0, itow_ms);
  p.u2(4, static_cast<std::uint16_t>(y));
  p.u1(6, mo), p.u1(7, d), p.u1(8, h), p.u1(9, mi), p.u1(10, s);
  p.u1(11, 0x07);
  p.i4(16, nano);
  p.u1(20, fix_type);
  p.u1(21, flags);
  p.u1(23, num_sv);
  p.i4(24, lon_1e7);
  p.i4(28, lat_1e7);
  p.i4(32, height_mm);
  p.i4(36, hmsl_mm);
  p.u4(40, hacc_mm);
  p.u4(44, vacc_mm);
  p.i4(60, 1500);
  p.i4(64, 9000000);
  p.u2(76, 150);
  return p.b;
}

/// Feed all bytes, collecting frames as (kind, text-or-class/id) strings.
struct Collected {
  std::vector<std::string> nmea;
  std::vector<std::pair<int, int>> ubx;
};
inline Collected lexAll(furrow::drivers::gnss::StreamLexer& lx, const std::vector<std::uint8_t>& bytes) {
  Collected c;
  auto take = [&](const furrow::drivers::gnss::Frame& f) {
    if (f.kind == furrow::drivers::gnss::FrameKind::kNmea) c.nmea.emplace_back(f.nmea);
    else c.ubx.emplace_back(f.ubx_class, f.ubx_id);
  };
  for (auto b : bytes)
    if (auto f = lx.feed(b)) take(*f);
  while (auto f = lx.drain()) take(*f);
  return c;
}

}  // namespace gnsstest
