// The mixed NMEA/UBX framer: checksums, resynchronisation, bounds, counters.
#include <catch2/catch.hpp>

#include <random>

#include "gnss_builders.hpp"

using furrow::drivers::gnss::StreamLexer;
using namespace gnsstest;

namespace {
const std::string kGga = "GNGGA,132819.60,4134.49795459,N,09345.03431408,W,2,10,0.9,278.161,M,-31.442,M,6.6,0133";
}

TEST_CASE("checksums: NMEA XOR and UBX Fletcher on known frames", "[gnss][lexer]") {
  // from gpsd's nmea-rtk.log: "...,0133*6A"
  CHECK(furrow::drivers::gnss::nmeaChecksum(kGga) == 0x6A);
  // UBX-ACK-ACK for CFG-PRT: B5 62 05 01 02 00 06 00 0E 37 (u-blox interface description example)
  std::uint8_t a, b;
  const std::uint8_t body[] = {0x05, 0x01, 0x02, 0x00, 0x06, 0x00};
  furrow::drivers::gnss::ubxChecksum(body, a, b);
  CHECK(a == 0x0E);
  CHECK(b == 0x37);
}

TEST_CASE("interleaved NMEA and UBX frames are all recovered", "[gnss][lexer]") {
  std::vector<std::uint8_t> s;
  append(s, sentence(kGga));
  append(s, ubxFrame(0x01, 0x07, std::vector<std::uint8_t>(92, 0x24)));  // payload full of '$'
  append(s, sentence("GNRMC,132819.60,A,4134.49795459,N,09345.03431408,W,0.148,124.888,180320,11.5985,E,D"));
  append(s, ubxFrame(0x01, 0x61, {1, 2, 3, 4}));
  append(s, ubxFrame(0x05, 0x01, {}));  // zero-length payload
  StreamLexer lx;
  const auto c = lexAll(lx, s);
  REQUIRE(c.nmea.size() == 2);
  CHECK(c.nmea[0] == "$" + kGga);
  REQUIRE(c.ubx.size() == 3);
  CHECK(c.ubx[0] == std::pair{1, 7});
  CHECK(c.ubx[1] == std::pair{1, 0x61});
  CHECK(c.ubx[2] == std::pair{5, 1});
  CHECK(lx.stats().nmea_sentences == 2);
  CHECK(lx.stats().ubx_frames == 3);
  CHECK(lx.stats().resyncs == 0);
  CHECK(lx.stats().garbage_bytes == 0);
}

TEST_CASE("bad checksums are counted and the next frame is still found", "[gnss][lexer]") {
  std::string bad = sentence(kGga);
  bad[bad.size() - 3] = bad[bad.size() - 3] == '0' ? '1' : '0';  // corrupt one checksum digit
  auto frame = ubxFrame(0x01, 0x07, std::vector<std::uint8_t>(92, 7));
  auto bad_ubx = frame;
  bad_ubx[20] ^= 0x40;  // payload bit flip
  std::vector<std::uint8_t> s;
  append(s, bad);
  append(s, bad_ubx);
  append(s, sentence(kGga));
  append(s, frame);
  append(s, "$GPGGA,no,checksum\r\n");
  StreamLexer lx;
  const auto c = lexAll(lx, s);
  CHECK(c.nmea.size() == 1);
  CHECK(c.ubx.size() == 1);
  CHECK(lx.stats().nmea_checksum_failures == 2);
  CHECK(lx.stats().ubx_checksum_failures == 1);
}

TEST_CASE("garbage, truncation and a sentence cut by a new one resynchronise", "[gnss][lexer]") {
  std::vector<std::uint8_t> s;
  append(s, std::vector<std::uint8_t>{0x00, 0xFF, 0x13, 'x', 'y'});        // line noise
  append(s, "$GPGGA,1328");                                               // cut short ...
  append(s, sentence(kGga));                                                  // ... by a new '$'
  append(s, std::vector<std::uint8_t>{0xB5, 0x00});                        // false UBX sync
  append(s, sentence(kGga));
  append(s, std::string("$GPRMC,12\x01\x02", 11));                         // binary inside NMEA
  append(s, ubxFrame(0x01, 0x04, std::vector<std::uint8_t>(18, 0)));
  StreamLexer lx;
  const auto c = lexAll(lx, s);
  CHECK(c.nmea.size() == 2);
  CHECK(c.ubx.size() == 1);
  CHECK(lx.stats().resyncs == 4);  // noise run, cut sentence, false sync, binary in NMEA
  CHECK(lx.stats().garbage_bytes >= 5);
}

TEST_CASE("length bounds: long NMEA lines and huge UBX lengths are dropped", "[gnss][lexer]") {
  std::vector<std::uint8_t> s;
  append(s, sentence("GPXXX," + std::string(200, 'A')));          // 200+ characters
  append(s, std::vector<std::uint8_t>{0xB5, 0x62, 0x01, 0x07, 0xFF, 0xFF});  // 65535-byte payload
  append(s, sentence(kGga));
  StreamLexer lx;
  const auto c = lexAll(lx, s);
  CHECK(lx.stats().oversize == 2);
  REQUIRE(c.nmea.size() == 1);
  CHECK(c.nmea[0] == "$" + kGga);
  // the longest accepted sentence: exactly kMaxNmeaChars from '$' to the last checksum digit
  std::string body = "GPZZZ,";
  body += std::string(StreamLexer::kMaxNmeaChars - 4 - body.size(), 'B');
  const std::string longest = sentence(body);
  CHECK(longest.size() == StreamLexer::kMaxNmeaChars + 2);  // + CR LF
  StreamLexer lx2;
  const auto c2 = lexAll(lx2, std::vector<std::uint8_t>(longest.begin(), longest.end()));
  CHECK(c2.nmea.size() == 1);
  StreamLexer lx3;
  const auto c3 = lexAll(lx3, [&] {
    std::vector<std::uint8_t> v;
    append(v, sentence(body + "B"));
    return v;
  }());
  CHECK(c3.nmea.empty());
  CHECK(lx3.stats().oversize == 1);
  // largest UBX payload accepted, one more refused
  StreamLexer lx4;
  CHECK(lexAll(lx4, ubxFrame(0x02, 0x15, std::vector<std::uint8_t>(StreamLexer::kMaxUbxPayload, 1))).ubx.size() == 1);
  StreamLexer lx5;
  CHECK(lexAll(lx5, ubxFrame(0x02, 0x15, std::vector<std::uint8_t>(StreamLexer::kMaxUbxPayload + 1, 1))).ubx.empty());
}

TEST_CASE("random bytes between valid frames never hide more than the frames they touch", "[gnss][lexer]") {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> byte(0, 255), len(0, 40);
  std::vector<std::uint8_t> s;
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    for (int k = len(rng); k > 0; --k) {
      int b = byte(rng);
      if (b == '$' || b == 0xB5) b = 'z';  // garbage without sync characters
      s.push_back(static_cast<std::uint8_t>(b));
    }
    if (i % 2) append(s, sentence(kGga));
    else append(s, ubxFrame(0x01, 0x04, std::vector<std::uint8_t>(18, static_cast<std::uint8_t>(i))));
  }
  StreamLexer lx;
  const auto c = lexAll(lx, s);
  CHECK(c.nmea.size() == n / 2);
  CHECK(c.ubx.size() == n / 2);
}

TEST_CASE("a corrupted UBX length does not swallow the frames behind it", "[gnss][lexer]") {
  // a NAV-PVT whose length field got a bit error (92 → 92 + 4096): without re-scanning, the
  // next 4 kB (the sentences and frames that follow) would be lost with it
  // n = 20: the input ends inside the false frame (recovered by drain); n = 60: the false frame
  // completes with a wrong checksum (recovered while streaming)
  for (int n : {20, 60}) {
    auto pvt = ubxFrame(0x01, 0x07, std::vector<std::uint8_t>(92, 0x11));
    pvt[5] ^= 0x10;
    std::vector<std::uint8_t> s;
    append(s, pvt);
    for (int i = 0; i < n; ++i) {
      append(s, sentence(kGga));
      append(s, ubxFrame(0x01, 0x04, std::vector<std::uint8_t>(18, static_cast<std::uint8_t>(i))));
    }
    StreamLexer lx;
    const auto c = lexAll(lx, s);
    CHECK(c.nmea.size() == static_cast<std::size_t>(n));
    CHECK(c.ubx.size() == static_cast<std::size_t>(n));
    CHECK(lx.stats().ubx_checksum_failures == (n == 60 ? 1u : 0u));
    CHECK(lx.idle());
  }
  // a false sync pair inside garbage, followed by a frame that starts within its "payload"
  std::vector<std::uint8_t> t = {0xB5, 0x62, 0x01, 0x07, 0x20, 0x00};
  append(t, ubxFrame(0x01, 0x61, {1, 2, 3, 4}));
  append(t, std::vector<std::uint8_t>(40, 'x'));
  StreamLexer lx2;
  const auto c2 = lexAll(lx2, t);
  CHECK(c2.ubx.size() == 1);
  // an oversize length: the header bytes are re-scanned too
  std::vector<std::uint8_t> u = {0xB5, 0x62, 0xB5, 0x62};  // "class/id" are a new sync pair
  auto eoe = ubxFrame(0x01, 0x61, {1, 2, 3, 4});
  u.insert(u.end(), eoe.begin() + 2, eoe.end());
  StreamLexer lx3;
  const auto c3 = lexAll(lx3, u);
  REQUIRE(c3.ubx.size() == 1);
  CHECK(c3.ubx[0] == std::pair{1, 0x61});
}

TEST_CASE("regression: a false UBX header inside another one near the end of the input", "[gnss][lexer]") {
  // found by test_gnss_corruption: two inserted false headers 6 bytes apart, the first running
  // past the end of the input; drain() must re-scan the second one as well
  std::vector<std::uint8_t> s;
  for (int i = 0; i < 10; ++i) append(s, sentence(kGga));
  const std::vector<std::uint8_t> hdr = {0xB5, 0x62, 0x01, 0x07, 0xFF, 0x10};
  s.insert(s.begin() + 300, hdr.begin(), hdr.end());
  s.insert(s.begin() + 306, hdr.begin(), hdr.end());
  StreamLexer lx;
  const auto c = lexAll(lx, s);
  CHECK(c.nmea.size() == 9);  // the sentence the headers were inserted into is lost
  CHECK(lx.idle());
  CHECK_FALSE(lx.binaryPending());
}
