// Epoch assembly: grouping, early close on the learned cycle end, covariance sources, UTC.
#include <catch2/catch.hpp>

#include "furrow/drivers/gnss/epoch_assembler.hpp"
#include "gnss_builders.hpp"

using namespace furrow::drivers::gnss;
using furrow::gnss::CovarianceSource;
using furrow::gnss::FixQuality;
using namespace gnsstest;

namespace {

struct Harness {
  StreamLexer lx;
  std::vector<Solution> out;
  EpochAssembler as{[this](const Solution& s) { out.push_back(s); }};
  std::int64_t t = 0;
  void feed(const std::vector<std::uint8_t>& bytes) {
    for (auto b : bytes) {
      if (lx.idle() && (b == '$' || b == 0xB5)) t += 1000;  // each frame starts 1 µs after the previous
      if (auto f = lx.feed(b)) as.add(*f, t);
    }
  }
  void feed(const std::string& s) { feed(std::vector<std::uint8_t>(s.begin(), s.end())); }
};

std::string gga(const char* tod, int q, const char* hdop = "0.9", const char* sep = "-31.442") {
  return sentence(std::string("GNGGA,") + tod + ",4134.49795459,N,09345.03431408,W," + std::to_string(q) + ",10," + hdop +
              ",278.161,M," + sep + ",M,,");
}
std::string rmc(const char* tod, const char* date = "180320") {
  return sentence(std::string("GNRMC,") + tod + ",A,4134.49795459,N,09345.03431408,W,0.148,124.888," + date + ",,,D");
}

const std::int64_t kDay = 86400LL * 1000000000LL;

}  // namespace

TEST_CASE("NMEA epochs: grouping by time, date from RMC, carried to later GGA-only epochs", "[gnss][epoch]") {
  Harness h;
  h.feed(gga("235959.00", 4) + rmc("235959.00", "311220"));
  h.feed(gga("235959.50", 5));
  h.feed(gga("000000.00", 1));  // next day: the carried date advances past midnight
  h.as.flush();
  REQUIRE(h.out.size() == 3);
  const std::int64_t d0 = daysFromCivil(2020, 12, 31);
  CHECK(*h.out[0].fix.t_utc_ns == d0 * kDay + 86399LL * 1000000000LL);
  CHECK(h.out[0].fix.quality == FixQuality::kRtkFixed);
  CHECK(*h.out[1].fix.t_utc_ns == d0 * kDay + 86399LL * 1000000000LL + 500000000LL);
  CHECK(h.out[1].fix.quality == FixQuality::kRtkFloat);
  CHECK(*h.out[2].fix.t_utc_ns == (d0 + 1) * kDay);
  CHECK(h.out[2].fix.quality == FixQuality::kSingle);
  // heights: h_ellipsoid = MSL + N
  CHECK(h.out[0].fix.h_ellipsoid_m == Approx(278.161 - 31.442));
  CHECK(*h.out[0].fix.h_msl_m == Approx(278.161));
  int y, m, d;
  civilFromDays(d0 + 1, y, m, d);
  CHECK((y == 2021 && m == 1 && d == 1));
  // host time = first byte of the epoch's first message
  CHECK(h.out[0].fix.t_ns == 1000);
  CHECK(h.out[1].fix.t_ns == 3000);
}

TEST_CASE("the receiver's cycle end is learned and then closes epochs without delay", "[gnss][epoch]") {
  Harness h;
  const char* tods[] = {"100000.00", "100001.00", "100002.00", "100003.00", "100004.00"};
  std::size_t emitted_before_next[5];
  for (int i = 0; i < 5; ++i) {
    h.feed(gga(tods[i], 1) + sentence("GNGSA,A,3,01,02,03,04,,,,,,,,,1.5,0.9,1.2") + rmc(tods[i]));
    emitted_before_next[i] = h.out.size();
  }
  // epochs 0..1 are closed by the next epoch's first sentence; once RMC has ended two cycles
  // (known when epoch 2 starts) it closes the epoch at once
  CHECK(emitted_before_next[0] == 0);
  CHECK(emitted_before_next[1] == 1);
  CHECK(emitted_before_next[2] == 3);
  CHECK(emitted_before_next[3] == 4);
  CHECK(emitted_before_next[4] == 5);
  // a sentence of an already emitted epoch is late: counted, dropped, and the learning is reset
  h.feed(sentence("GNGST,100004.00,7.2,1.5,1.1,45.0,1.2,0.9,2.3"));
  CHECK(h.as.stats().late_messages == 1);
  h.feed(gga("100005.00", 1) + rmc("100005.00"));
  CHECK(h.out.size() == 5);  // not closed early any more
  h.as.flush();
  CHECK(h.out.size() == 6);
  for (const auto& s : h.out) CHECK(s.mode == 3);
}

TEST_CASE("covariance: GST, HDOP heuristic, UBX hAcc/vAcc, NAV-COV", "[gnss][epoch]") {
  {
    Harness h;
    h.feed(gga("100000.00", 2, "1.5") + sentence("GNGST,100000.00,7.2,1.5,1.1,45.0,1.2,0.9,2.3"));
    h.as.flush();
    REQUIRE(h.out.size() == 1);
    const auto& c = h.out[0].fix.cov_enu_m2;
    CHECK(h.out[0].fix.cov_source == CovarianceSource::kReceiver);
    CHECK(c(0, 0) == Approx(0.81));  // east from σ_lon
    CHECK(c(1, 1) == Approx(1.44));  // north from σ_lat
    CHECK(c(2, 2) == Approx(5.29));
    CHECK(c(0, 1) == 0.0);
  }
  {
    Harness h;
    h.feed(gga("100000.00", 2, "1.5") + sentence("GNGST,095959.00,7.2,1.5,1.1,45.0,1.2,0.9,2.3"));  // stale GST
    h.as.flush();
    REQUIRE(h.out.size() >= 1);
    const auto& s = h.out.front();
    CHECK(s.fix.cov_source == CovarianceSource::kHdop);
    CHECK(s.fix.cov_enu_m2(0, 0) == Approx(2.25));
    CHECK(s.fix.cov_enu_m2(1, 1) == Approx(2.25));
    CHECK(s.fix.cov_enu_m2(2, 2) == Approx(9.0));
  }
  {
    Harness h;  // PVT alone: hAcc/vAcc; RTK fixed from carrSoln
    h.feed(ubxFrame(0x01, 0x07, navPvt(1000, 2022, 10, 11, 11, 4, 25, 0, 3, 0x83, 471290927, 152120432, 869218, 826560, 14, 21)));
    h.feed(ubxFrame(0x01, 0x61, {0xE8, 0x03, 0, 0}));  // NAV-EOE for iTOW 1000
    REQUIRE(h.out.size() == 1);
    const auto& s = h.out[0];
    CHECK(s.fix.quality == FixQuality::kRtkFixed);
    CHECK(s.fix.cov_enu_m2(0, 0) == Approx(0.014 * 0.014));
    CHECK(s.fix.cov_enu_m2(2, 2) == Approx(0.021 * 0.021));
    CHECK(s.fix.lat_deg == Approx(47.1290927).epsilon(1e-14));
    CHECK(s.fix.h_ellipsoid_m == Approx(869.218));
    CHECK(*s.fix.t_utc_ns == daysFromCivil(2022, 10, 11) * kDay + (11 * 3600 + 4 * 60 + 25) * 1000000000LL);
    CHECK(s.fix.satellites == 12);
  }
  {
    Harness h;  // PVT + NAV-COV: full NED → ENU covariance
    Payload cv(64);
    cv.u4(0, 1000);
    cv.u1(5, 1);
    cv.r4(16, 4.0f);    // NN
    cv.r4(20, 0.5f);    // NE
    cv.r4(24, -0.25f);  // ND
    cv.r4(28, 9.0f);    // EE
    cv.r4(32, 0.125f);  // ED
    cv.r4(36, 16.0f);   // DD
    h.feed(ubxFrame(0x01, 0x07, navPvt(1000, 2022, 10, 11, 11, 4, 25, 0, 3, 0x01, 1, 2, 3, 4, 14, 21)));
    h.feed(ubxFrame(0x01, 0x36, cv.b));
    h.feed(ubxFrame(0x01, 0x61, {0xE8, 0x03, 0, 0}));
    REQUIRE(h.out.size() == 1);
    const auto& c = h.out[0].fix.cov_enu_m2;
    CHECK(h.out[0].fix.quality == FixQuality::kSingle);
    CHECK(c(0, 0) == 9.0);
    CHECK(c(1, 1) == 4.0);
    CHECK(c(2, 2) == 16.0);
    CHECK(c(0, 1) == 0.5);
    CHECK(c(1, 0) == 0.5);
    CHECK(c(0, 2) == -0.125);  // E-U = −(E-D)
    CHECK(c(1, 2) == 0.25);    // N-U = −(N-D)
    CHECK(c(2, 1) == 0.25);
  }
}

TEST_CASE("UBX epochs: HPPOSLLH refines PVT, gnssFixOK=0 is not a fix, epochs split by iTOW", "[gnss][epoch]") {
  Harness h;
  Payload hp(36);
  hp.u4(4, 1000);
  hp.i4(8, 152120432);
  hp.i4(12, 471290927);
  hp.i4(16, 869218);
  hp.i4(20, 826560);
  hp.u1(24, 37);
  hp.u1(25, static_cast<std::uint8_t>(-55));
  hp.u1(26, 4);
  hp.u4(28, 100);
  hp.u4(32, 200);
  h.feed(ubxFrame(0x01, 0x07, navPvt(1000, 2022, 10, 11, 11, 4, 25, 0, 3, 0x43, 471290927, 152120432, 869218, 826560, 14, 21)));
  h.feed(ubxFrame(0x01, 0x14, hp.b));
  // next epoch without EOE: split by iTOW; fixType 3 but gnssFixOK = 0
  h.feed(ubxFrame(0x01, 0x07, navPvt(2000, 2022, 10, 11, 11, 4, 26, 0, 3, 0x00, 471290927, 152120432, 869218, 826560, 14, 21)));
  h.as.flush();
  REQUIRE(h.out.size() == 2);
  CHECK(h.out[0].fix.lat_deg == Approx(47.1290927 - 55e-9).epsilon(1e-15));
  CHECK(h.out[0].fix.lon_deg == Approx(15.2120432 + 37e-9).epsilon(1e-15));
  CHECK(h.out[0].fix.h_ellipsoid_m == Approx(869.2184));
  CHECK(h.out[0].fix.quality == FixQuality::kRtkFloat);
  CHECK(h.out[0].fix.cov_enu_m2(0, 0) == Approx(1e-4));  // hAcc 100 × 0.1 mm = 1 cm
  CHECK(h.out[1].mode == 3);
  CHECK(h.out[1].fix.quality == FixQuality::kNone);
}

TEST_CASE("JSON line of furrow-gnss-cat", "[gnss][epoch]") {
  Harness h;
  h.feed(gga("132819.60", 2) + rmc("132819.60"));
  h.as.flush();
  REQUIRE(h.out.size() == 1);
  const std::string j = toJson(h.out[0]);
  CHECK(j.rfind("{\"t_utc\":\"2020-03-18T13:28:19.600Z\"", 0) == 0);
  CHECK(j.find("\"lat\":41.574965910,\"lon\":-93.750571901") != std::string::npos);
  CHECK(j.find("\"h_ellipsoid_m\":246.7190,\"h_msl_m\":278.1610") != std::string::npos);
  CHECK(j.find("\"quality\":\"dgps\"") != std::string::npos);
  CHECK(j.find("\"cov_enu_m2\":[0.81,0,0,0,0.81,0,0,0,3.24]") != std::string::npos);
  CHECK(j.back() == '}');
}

TEST_CASE("NAV-STATUS sets quality and mode when there is no NAV-PVT", "[gnss][epoch]") {
  Harness h;
  Payload hp(36);
  hp.u4(4, 5000);
  hp.i4(8, 152120432);
  hp.i4(12, 471290927);
  hp.u4(28, 140);
  hp.u4(32, 210);
  Payload st(16);
  st.u4(0, 5000);
  st.u1(4, 3);     // 3D
  st.u1(5, 0x03);  // gpsFixOk, diffSoln
  st.u1(7, 0x40);  // carrSoln = 1: float
  h.feed(ubxFrame(0x01, 0x14, hp.b));
  h.feed(ubxFrame(0x01, 0x03, st.b));
  h.feed(ubxFrame(0x01, 0x61, {0x88, 0x13, 0, 0}));
  REQUIRE(h.out.size() == 1);
  CHECK(h.out[0].fix.quality == FixQuality::kRtkFloat);
  CHECK(h.out[0].mode == 3);
  CHECK_FALSE(h.out[0].fix.t_utc_ns);  // no UTC date/time from these messages
  st.u1(5, 0x00);                      // the receiver says the fix is not OK
  st.u4(0, 6000);
  hp.u4(4, 6000);
  h.feed(ubxFrame(0x01, 0x14, hp.b));
  h.feed(ubxFrame(0x01, 0x03, st.b));
  h.feed(ubxFrame(0x01, 0x61, {0x70, 0x17, 0, 0}));
  REQUIRE(h.out.size() == 2);
  CHECK(h.out[1].fix.quality == FixQuality::kNone);
}

TEST_CASE("regression (fuzzer): absurd UBX dates give no UTC time instead of an overflow", "[gnss][epoch]") {
  // fuzz_lexer found NAV-PVT year 65535 overflowing int64 nanoseconds (UBSan: signed overflow)
  Harness h;
  h.feed(ubxFrame(0x01, 0x07, navPvt(1000, 65535, 12, 31, 23, 59, 59, 0, 3, 0x01, 1, 2, 3, 4, 14, 21)));
  h.feed(ubxFrame(0x01, 0x07, navPvt(2000, 2022, 13, 1, 0, 0, 0, 0, 3, 0x01, 1, 2, 3, 4, 14, 21)));   // month 13
  h.feed(ubxFrame(0x01, 0x07, navPvt(3000, 2022, 1, 1, 99, 0, 0, 0, 3, 0x01, 1, 2, 3, 4, 14, 21)));    // hour 99
  h.feed(ubxFrame(0x01, 0x07, navPvt(4000, 2022, 1, 1, 0, 0, 1, 0, 3, 0x01, 1, 2, 3, 4, 14, 21)));     // fine
  h.as.flush();
  REQUIRE(h.out.size() == 4);
  CHECK_FALSE(h.out[0].fix.t_utc_ns);
  CHECK_FALSE(h.out[1].fix.t_utc_ns);
  CHECK_FALSE(h.out[2].fix.t_utc_ns);
  REQUIRE(h.out[3].fix.t_utc_ns);
  CHECK(*h.out[3].fix.t_utc_ns == daysFromCivil(2022, 1, 1) * kDay + 1000000000LL);
}
