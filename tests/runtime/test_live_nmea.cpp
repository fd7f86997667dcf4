// The NMEA 0183 pose publisher: known sentences (checksums and field formats), a round trip of
// many poses through furrow's own lexer, parsers and epoch assembler (1e-7 deg, 1 mm), the
// quality/HDOP policy and the UTC clock.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "furrow/drivers/gnss/epoch_assembler.hpp"
#include "furrow/drivers/gnss/nmea.hpp"
#include "furrow/drivers/gnss/stream_lexer.hpp"
#include "furrow/live/nmea_publisher.hpp"

using namespace furrow::live;
namespace dg = furrow::drivers::gnss;

namespace {

// 2020-09-13 12:26:40 UTC (the generator's sequence start) in ns since 1970.
constexpr std::int64_t kUtc0 = 1'600'000'000'000'000'000LL;

GeoPose samplePose() {
  GeoPose p;
  p.has_position = true;
  p.lat_deg = -33.0349909974;
  p.lon_deg = -60.8859973042;
  p.h_ellipsoid_m = 25.1837;
  p.heading_deg = 87.654;
  p.speed_m_s = 1.2;
  p.course_deg = 88.1;
  p.quality = NmeaQuality::kDgps;
  p.satellites = 10;
  p.hdop = 0.5;
  return p;
}

/// Split a stream into sentences and check each one's checksum by hand.
std::vector<std::string> sentences(const std::string& s) {
  std::vector<std::string> out;
  std::size_t a = 0;
  while (a < s.size()) {
    const std::size_t e = s.find("\r\n", a);
    REQUIRE(e != std::string::npos);
    out.push_back(s.substr(a, e - a));
    a = e + 2;
  }
  return out;
}

struct Parsed {
  std::vector<dg::Solution> solutions;
  dg::LexerStats lexer;
};
Parsed parseStream(const std::string& text) {
  Parsed p;
  dg::StreamLexer lexer;
  dg::EpochAssembler assembler([&](const dg::Solution& s) { p.solutions.push_back(s); });
  std::int64_t t = 0;
  for (char c : text) {
    if (auto f = lexer.feed(static_cast<std::uint8_t>(c))) assembler.add(*f, t);
    ++t;
  }
  while (auto f = lexer.drain()) assembler.add(*f, t);
  assembler.flush();
  p.lexer = lexer.stats();
  return p;
}

}  // namespace

TEST_CASE("NMEA checksum and sentence framing", "[live][nmea]") {
  // A textbook sentence (NMEA 0183 examples): the checksum of its body is 0x47.
  const std::string body = "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
  CHECK(nmeaChecksum(body) == 0x47);
  CHECK(nmeaSentence(body) == "$" + body + "*47\r\n");
  CHECK(nmeaSentence("GPHDT,274.07,T") == "$GPHDT,274.07,T*03\r\n");
}

TEST_CASE("NMEA sentences of a known pose, field by field", "[live][nmea]") {
  const GeoPose p = samplePose();
  const std::int64_t utc = kUtc0 + 200'000'000;  // 12:26:40.20
  NmeaOptions o;
  o.geoid_sep_m = 15.0;
  // lat 33.0349909974° = 33° 2.099459844' ; lon 60.8859973042° = 60° 53.159838252'
  CHECK(formatGga(p, utc, o) == nmeaSentence("GPGGA,122640.20,3302.0994598,S,06053.1598383,W,2,10,0.5,10.1837,M,15.0000,M,,"));
  CHECK(formatRmc(p, utc, o) == nmeaSentence("GPRMC,122640.20,A,3302.0994598,S,06053.1598383,W,2.333,88.10,130920,,,D"));
  CHECK(formatHdt(p, o) == nmeaSentence("GPHDT,87.65,T"));
  // The generator's own GGA of the same position and time (gnss.nmea of rosario_like_01):
  // identical except for the HDOP digits furrow prints (2 there, 1 here).
  const std::string gen = "$GPGGA,122640.00,3302.0994598,S,06053.1598383,W,2,10,0.50,10.1837,M,15.0000,M,,*60";
  CHECK(nmeaChecksum(gen.substr(1, gen.size() - 4)) == 0x60);

  SECTION("north-east hemispheres, leading zeros, talker") {
    GeoPose q = p;
    q.lat_deg = 5.5;      // 05° 30'
    q.lon_deg = 7.25;     // 007° 15'
    q.h_ellipsoid_m = -3.21;
    q.quality = NmeaQuality::kRtkFixed;
    q.satellites = 7;
    q.heading_deg = 359.999;  // rounds to 0.00, never 360.00
    NmeaOptions g;
    g.talker = "GN";
    CHECK(formatGga(q, kUtc0, g) == nmeaSentence("GNGGA,122640.00,0530.0000000,N,00715.0000000,E,4,07,0.5,-3.2100,M,0.0000,M,,"));
    CHECK(formatHdt(q, g) == nmeaSentence("GNHDT,0.00,T"));
    CHECK(formatRmc(q, kUtc0, g).find(",130920,,,R*") != std::string::npos);
  }
  SECTION("minutes that round up carry into the degrees") {
    GeoPose q = p;
    q.lat_deg = 10.0 - 1e-12;  // 9° 59.99999999994' → 10° 00.0000000'
    CHECK(formatGga(q, kUtc0, o).find(",1000.0000000,N,") != std::string::npos);
  }
  SECTION("time rounding carries across midnight into the date") {
    // 2020-09-13 23:59:59.996 → 00:00:00.00 on 14 September
    const std::int64_t midnight = kUtc0 + (11LL * 3600 + 33 * 60 + 20) * 1'000'000'000LL;  // 2020-09-14 00:00:00
    const std::string rmc = formatRmc(p, midnight - 4'000'000, o);
    CHECK(rmc.rfind("$GPRMC,000000.00,A,", 0) == 0);
    CHECK(rmc.find(",140920,") != std::string::npos);
  }
  SECTION("no position: quality 0, status V, mode N, no HDT") {
    GeoPose q;
    q.heading_deg = 10.0;
    CHECK(formatGga(q, kUtc0) == nmeaSentence("GPGGA,122640.00,,,,,0,00,99.9,,M,,M,,"));
    CHECK(formatRmc(q, kUtc0) == nmeaSentence("GPRMC,122640.00,V,,,,,,,130920,,,N"));
    CHECK(formatHdt(q).empty());
  }
}

TEST_CASE("NMEA output parses with furrow's parsers and assembler to 1e-7 deg and 1 mm", "[live][nmea]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> lat(-89.9, 89.9), lon(-179.99, 179.99), h(-100.0, 4000.0), hd(0.0, 360.0),
      sp(0.0, 8.0);
  NmeaOptions o;
  o.geoid_sep_m = 17.25;
  std::string stream;
  std::vector<GeoPose> poses;
  std::vector<std::int64_t> utcs;
  for (int i = 0; i < 300; ++i) {
    GeoPose p = samplePose();
    p.lat_deg = lat(rng), p.lon_deg = lon(rng), p.h_ellipsoid_m = h(rng);
    p.heading_deg = hd(rng), p.speed_m_s = sp(rng), p.course_deg = hd(rng);
    const std::int64_t utc = kUtc0 + i * 200'000'000LL;  // 5 Hz
    poses.push_back(p);
    utcs.push_back(utc);
    stream += formatPose(p, utc, o);
  }
  const Parsed parsed = parseStream(stream);
  CHECK(parsed.lexer.nmea_checksum_failures == 0);
  CHECK(parsed.lexer.nmea_sentences == 3u * poses.size());  // GGA, RMC, HDT (HDT: unknown type, ignored)
  REQUIRE(parsed.solutions.size() == poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const dg::Solution& s = parsed.solutions[i];
    INFO("pose " << i);
    REQUIRE(s.has_position);
    CHECK(std::fabs(s.fix.lat_deg - poses[i].lat_deg) < 1e-7);
    CHECK(std::fabs(s.fix.lon_deg - poses[i].lon_deg) < 1e-7);
    REQUIRE(s.has_h_ellipsoid);
    CHECK(std::fabs(s.fix.h_ellipsoid_m - poses[i].h_ellipsoid_m) < 1e-3);
    CHECK(s.fix.quality == furrow::gnss::FixQuality::kDgps);
    CHECK(s.fix.satellites == 10);
    CHECK(s.fix.hdop == Approx(0.5));
    REQUIRE(s.fix.t_utc_ns.has_value());
    CHECK(*s.fix.t_utc_ns == utcs[i]);
    REQUIRE(s.speed_m_s.has_value());
    CHECK(std::fabs(*s.speed_m_s - poses[i].speed_m_s) < 1e-3);
    REQUIRE(s.course_deg.has_value());
    CHECK(std::fabs(*s.course_deg - std::fmod(*poses[i].course_deg, 360.0)) < 0.006);
  }
  // HDT by hand: "$GPHDT,x.xx,T"
  const auto lines = sentences(formatPose(poses[0], utcs[0], o));
  REQUIRE(lines.size() == 3);
  const std::string& hdt = lines[2];
  REQUIRE(hdt.rfind("$GPHDT,", 0) == 0);
  const double heading = std::stod(hdt.substr(7));
  CHECK(std::fabs(heading - *poses[0].heading_deg) < 0.006);
  CHECK(hdt.substr(hdt.size() - 5, 2) == ",T");
}

TEST_CASE("Published quality and HDOP follow the SLAM state", "[live][nmea]") {
  QualityInputs in;
  CHECK(deriveQuality(in).quality == NmeaQuality::kInvalid);
  in.pose_valid = true;
  CHECK(deriveQuality(in).quality == NmeaQuality::kInvalid);  // not geo-referenced
  in.geo_referenced = true;
  in.visual_ok = true;
  in.since_gnss_s = 0.1;
  in.gnss_quality_code = 2;
  in.gnss_sigma_h_m = 0.5;
  in.gnss_satellites = 12;
  DerivedQuality d = deriveQuality(in);
  CHECK(d.quality == NmeaQuality::kDgps);
  CHECK(d.satellites == 12);
  CHECK(d.hdop == Approx(0.505));
  in.gnss_quality_code = 4;
  CHECK(deriveQuality(in).quality == NmeaQuality::kRtkFixed);
  in.gnss_quality_code = 1;
  CHECK(deriveQuality(in).quality == NmeaQuality::kGps);
  in.visual_ok = false;  // IMU only
  CHECK(deriveQuality(in).quality == NmeaQuality::kDeadReckoning);
  in.visual_ok = true;
  in.since_gnss_s = 30.0;  // GNSS silent
  d = deriveQuality(in);
  CHECK(d.quality == NmeaQuality::kDeadReckoning);
  CHECK(d.satellites == 0);
  CHECK(d.hdop == Approx(0.5 + 0.05 * 30.0));
  in.since_gnss_s.reset();  // never had GNSS
  CHECK(deriveQuality(in).hdop == Approx(99.9));
}

TEST_CASE("UtcClock: system offset until GNSS, then the least-delayed epoch", "[live][nmea]") {
  UtcClock c;
  CHECK_FALSE(c.fromGnss());
  CHECK(c.offsetNs() > 1'500'000'000'000'000'000LL);  // CLOCK_REALTIME is after 2017
  const std::int64_t off = kUtc0 - 1'000'000'000'000LL;  // UTC − monotonic
  const std::int64_t lat = 40'000'000;                   // configured latency 40 ms
  c.observe(1'000'000'000'000LL + 70'000'000, kUtc0, lat);                    // 70 ms late
  c.observe(1'000'200'000'000LL + 40'000'000, kUtc0 + 200'000'000, lat);      // 40 ms late (the minimum)
  c.observe(1'000'400'000'000LL + 95'000'000, kUtc0 + 400'000'000, lat);      // 95 ms late
  CHECK(c.fromGnss());
  CHECK(c.offsetNs() == off);
  CHECK(c.monoFromUtc(kUtc0 + 400'000'000) == 1'000'400'000'000LL);
  CHECK(c.utcFromMono(1'000'000'000'000LL) == kUtc0);
  // The monotonic clock runs 20 ppm fast: 40 s later the offset has moved by 0.8 ms. Once the
  // first epochs are older than the window (30 s) the estimate follows, lagging by at most the
  // window's drift (30 s x 20 ppm = 0.6 ms) instead of holding the first value for ever.
  std::int64_t last = 0;
  for (int i = 1; i <= 200; ++i) {  // 5 Hz for 40 s, every epoch 40 ms late (the minimum)
    const std::int64_t dt = i * 200'000'000LL;
    const std::int64_t host = 1'000'200'000'000LL + dt + dt / 50'000 + 40'000'000;
    c.observe(host, kUtc0 + 200'000'000 + dt, lat);
    last = dt;
  }
  CHECK(c.offsetNs() < off - 100'000);  // moved by more than 0.1 ms
  CHECK(c.offsetNs() >= off - last / 50'000);
  CHECK(c.offsetNs() <= off - (last - 30'200'000'000LL) / 50'000);
}
