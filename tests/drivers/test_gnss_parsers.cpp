// NMEA and UBX record parsers: every field, empty fields, talkers, malformed input.
#include <catch2/catch.hpp>

#include "furrow/drivers/gnss/nmea.hpp"
#include "furrow/drivers/gnss/ubx.hpp"
#include "gnss_builders.hpp"

namespace nm = furrow::drivers::gnss::nmea;
namespace ub = furrow::drivers::gnss::ubx;

TEST_CASE("NMEA address: every talker and the seven sentence types", "[gnss][nmea]") {
  const std::pair<const char*, nm::Talker> talkers[] = {
      {"GP", nm::Talker::kGP}, {"GN", nm::Talker::kGN}, {"GL", nm::Talker::kGL}, {"GA", nm::Talker::kGA},
      {"GB", nm::Talker::kGB}, {"BD", nm::Talker::kBD}, {"GQ", nm::Talker::kGQ}, {"XX", nm::Talker::kOther}};
  const std::pair<const char*, nm::SentenceType> types[] = {
      {"GGA", nm::SentenceType::kGGA}, {"RMC", nm::SentenceType::kRMC}, {"GST", nm::SentenceType::kGST},
      {"GSA", nm::SentenceType::kGSA}, {"GNS", nm::SentenceType::kGNS}, {"VTG", nm::SentenceType::kVTG},
      {"ZDA", nm::SentenceType::kZDA}, {"GSV", nm::SentenceType::kOther}};
  for (auto [t, te] : talkers)
    for (auto [y, ye] : types) {
      const std::string s = std::string("$") + t + y + ",1,2";
      const auto a = nm::parseAddress(s);
      REQUIRE(a);
      CHECK(a->talker == te);
      CHECK(a->type == ye);
    }
  CHECK_FALSE(nm::parseAddress("$GPGG"));
  CHECK_FALSE(nm::parseAddress("GPGGA,"));
  CHECK_FALSE(nm::parseAddress("$GPGGAX,1"));
  // a GGA from a BeiDou talker parses like any other
  CHECK(nm::parseGga("$BDGGA,053229.438,3114.8789,N,12135.2442,E,1,06,1.2,153.8,M,8.3,M,,"));
}

TEST_CASE("latitude/longitude and time-of-day fields", "[gnss][nmea]") {
  CHECK(*nm::parseLatLon("4134.49795459", "N", true) == Approx(41.0 + 34.49795459 / 60.0).epsilon(1e-15));
  CHECK(*nm::parseLatLon("09345.03431408", "W", false) == Approx(-(93.0 + 45.03431408 / 60.0)).epsilon(1e-15));
  CHECK(*nm::parseLatLon("0000.0000", "S", true) == 0.0);
  CHECK(*nm::parseLatLon("17959.9999", "E", false) == Approx(180.0 - 0.0001 / 60.0));
  CHECK_FALSE(nm::parseLatLon("4160.0000", "N", true));   // 60 minutes
  CHECK_FALSE(nm::parseLatLon("9100.0000", "N", true));   // beyond the pole
  CHECK_FALSE(nm::parseLatLon("4134.4979", "E", true));   // wrong hemisphere letter
  CHECK_FALSE(nm::parseLatLon("41x4.4979", "N", true));
  CHECK_FALSE(nm::parseLatLon("4134.49-9", "N", true));
  CHECK_FALSE(nm::parseLatLon("", "N", true));
  CHECK(*nm::parseTimeOfDay("132819.60") == ((13 * 60 + 28) * 60 + 19) * 1000000000LL + 600000000LL);
  CHECK(*nm::parseTimeOfDay("000000") == 0);
  CHECK(*nm::parseTimeOfDay("235960.123456789") == (86400LL) * 1000000000LL + 123456789LL);  // leap second
  CHECK_FALSE(nm::parseTimeOfDay("246000"));
  CHECK_FALSE(nm::parseTimeOfDay("1328"));
  CHECK_FALSE(nm::parseTimeOfDay("132819,6"));
  CHECK_FALSE(nm::parseTimeOfDay("132819.1234567890"));
}

TEST_CASE("GGA: all fields, RTK qualities, empty fields", "[gnss][nmea]") {
  auto g = nm::parseGga("$GNGGA,133900.00,4134.50180323,N,09345.03586581,W,4,19,0.7,280.827,M,-31.442,M,6.0,0002");
  REQUIRE(g);
  CHECK(g->quality == 4);
  CHECK(*g->satellites == 19);
  CHECK(*g->hdop == Approx(0.7));
  CHECK(*g->alt_msl_m == Approx(280.827));
  CHECK(*g->geoid_sep_m == Approx(-31.442));
  CHECK(*g->dgps_age_s == Approx(6.0));
  CHECK(*g->dgps_station == 2);
  CHECK(*g->lat_deg == Approx(41.575030054).margin(1e-9));
  auto f = nm::parseGga("$GPGGA,120000,4807.038,N,01131.000,E,5,08,0.9,545.4,M,46.9,M,,");
  REQUIRE(f);
  CHECK(f->quality == 5);
  CHECK_FALSE(f->dgps_age_s);
  CHECK_FALSE(f->dgps_station);
  auto e = nm::parseGga("$GPGGA,001901.00,,,,,0,00,99.99,,,,,,");
  REQUIRE(e);
  CHECK(e->quality == 0);
  CHECK_FALSE(e->lat_deg);
  CHECK_FALSE(e->alt_msl_m);
  CHECK(*e->utc_tod_ns == (19 * 60 + 1) * 1000000000LL);
  CHECK_FALSE(nm::parseGga("$GPGGA,120000,4807.038,N,01131.000,E,1,08,abc,545.4,M,46.9,M,,"));
  CHECK_FALSE(nm::parseGga("$GPGGA,120000,4807.038,N"));                 // too few fields
  CHECK_FALSE(nm::parseGga("$GPRMC,120000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"));
}

TEST_CASE("RMC, GST, GSA, GNS, VTG, ZDA", "[gnss][nmea]") {
  auto r = nm::parseRmc("$GNRMC,132819.60,A,4134.49795459,N,09345.03431408,W,0.148,124.888,180320,11.5985,W,D");
  REQUIRE(r);
  CHECK(r->valid);
  CHECK(*r->day == 18);
  CHECK(*r->month == 3);
  CHECK(*r->year == 2020);
  CHECK(*r->magvar_deg == Approx(-11.5985));
  CHECK(r->mode == 'D');
  CHECK(*r->speed_knots == Approx(0.148));
  auto rv = nm::parseRmc("$GPRMC,001902.00,V,,,,,,,020299,,,N");
  REQUIRE(rv);
  CHECK_FALSE(rv->valid);
  CHECK(*rv->year == 1999);
  CHECK_FALSE(nm::parseRmc("$GPRMC,001902.00,V,,,,,,,320211,,,N"));  // day 32

  auto g = nm::parseGst("$GNGST,211921.00,7.2,1.5,1.1,45.0,1.2,0.9,2.3");
  REQUIRE(g);
  CHECK(*g->sd_lat_m == Approx(1.2));
  CHECK(*g->sd_lon_m == Approx(0.9));
  CHECK(*g->sd_alt_m == Approx(2.3));
  CHECK(*g->orient_deg == Approx(45.0));

  auto a = nm::parseGsa("$GNGSA,A,3,11,12,06,21,25,05,19,,,,,,1.1,0.6,0.9,1");
  REQUIRE(a);
  CHECK(a->fix_type == 3);
  CHECK(a->satellites_used == 7);
  CHECK(*a->pdop == Approx(1.1));
  CHECK(*a->vdop == Approx(0.9));
  CHECK(*a->system_id == 1);
  auto a2 = nm::parseGsa("$GPGSA,A,2,21,28,08,,,,,,,,,,3.05,2.88,1.00");
  REQUIRE(a2);
  CHECK(a2->fix_type == 2);
  CHECK_FALSE(a2->system_id);

  auto n = nm::parseGns("$GNGNS,112257.00,3844.24011,N,00908.43828,W,RF,15,0.9,128.2,47.6,1.0,0000,V");
  REQUIRE(n);
  CHECK(n->mode[0] == 'R');
  CHECK(n->mode[1] == 'F');
  CHECK(*n->satellites == 15);
  CHECK(*n->geoid_sep_m == Approx(47.6));
  CHECK(n->nav_status == 'V');

  auto v = nm::parseVtg("$GPVTG,279.46,T,,,1.73,N,3.20,K,A");
  REQUIRE(v);
  CHECK(*v->course_true_deg == Approx(279.46));
  CHECK_FALSE(v->course_mag_deg);
  CHECK(*v->speed_kmh == Approx(3.2));
  CHECK(v->mode == 'A');

  auto z = nm::parseZda("$GPZDA,211921.00,22,04,2019,00,00");
  REQUIRE(z);
  CHECK(*z->day == 22);
  CHECK(*z->month == 4);
  CHECK(*z->year == 2019);
  CHECK_FALSE(nm::parseZda("$GPZDA,211921.00,22,13,2019,00,00"));
}

TEST_CASE("UBX NAV-PVT, HPPOSLLH, COV, STATUS, DOP, RELPOSNED decode field by field", "[gnss][ubx]") {
  using gnsstest::Payload;
  const auto pvt_bytes = gnsstest::navPvt(163178000, 2019, 4, 22, 21, 19, 21, -250000, 3, 0x83, -458775252,
                                          1705001327, 29338, 27548, 14, 21);
  auto p = ub::parseNavPvt(pvt_bytes);
  REQUIRE(p);
  CHECK(p->itow_ms == 163178000u);
  CHECK(p->year == 2019);
  CHECK(p->nano_ns == -250000);
  CHECK(p->lat_1e7deg == -458775252);
  CHECK(p->lon_1e7deg == 1705001327);
  CHECK(p->hmsl_mm == 27548);
  CHECK(p->gnssFixOk());
  CHECK(p->diffSoln());
  CHECK(p->carrSoln() == 2);
  CHECK(p->pdop_1e2 == 150);
  CHECK_FALSE(ub::parseNavPvt(std::vector<std::uint8_t>(91)));

  Payload hp(36);
  hp.u1(0, 1);
  hp.u4(4, 1000);
  hp.i4(8, 152120432);
  hp.i4(12, 471290927);
  hp.i4(16, 869218);
  hp.i4(20, 826560);
  hp.u1(24, static_cast<std::uint8_t>(-37));
  hp.u1(25, 55);
  hp.u1(26, static_cast<std::uint8_t>(-4));
  hp.u1(27, 9);
  hp.u4(28, 2530);
  hp.u4(32, 6030);
  auto h = ub::parseNavHpposllh(hp.b);
  REQUIRE(h);
  CHECK(h->latDeg() == Approx(47.1290927 + 55e-9).epsilon(1e-15));
  CHECK(h->lonDeg() == Approx(15.2120432 - 37e-9).epsilon(1e-15));
  CHECK(h->heightM() == Approx(869.2176).epsilon(1e-12));
  CHECK(h->hmslM() == Approx(826.5609).epsilon(1e-12));
  CHECK(h->h_acc_0p1mm == 2530u);
  CHECK_FALSE(h->invalidLlh());

  Payload cv(64);
  cv.u4(0, 2000);
  cv.u1(5, 1);
  cv.r4(16, 4.0f);
  cv.r4(20, 0.5f);
  cv.r4(24, -0.25f);
  cv.r4(28, 9.0f);
  cv.r4(32, 0.125f);
  cv.r4(36, 16.0f);
  auto c = ub::parseNavCov(cv.b);
  REQUIRE(c);
  CHECK(c->pos_cov_valid);
  CHECK_FALSE(c->vel_cov_valid);
  CHECK(c->pos_nn == 4.0f);
  CHECK(c->pos_nd == -0.25f);
  CHECK(c->pos_dd == 16.0f);

  Payload st(16);
  st.u4(0, 3000);
  st.u1(4, 3);
  st.u1(5, 0x0F);
  st.u1(7, 0x80);
  st.u4(8, 31000);
  auto s = ub::parseNavStatus(st.b);
  REQUIRE(s);
  CHECK(s->gps_fix == 3);
  CHECK(s->flags2 >> 6 == 2);
  CHECK(s->ttff_ms == 31000u);

  Payload dp(18);
  dp.u4(0, 4000);
  dp.u2(12, 77);
  dp.u2(6, 125);
  auto d = ub::parseNavDop(dp.b);
  REQUIRE(d);
  CHECK(d->hdop == 77);
  CHECK(d->pdop == 125);

  Payload r0(40);  // version 0 (M8P)
  r0.u4(4, 5000);
  r0.i4(8, 12345);
  r0.i4(12, -678);
  r0.i4(16, 90);
  r0.u1(20, 12);
  r0.u1(21, static_cast<std::uint8_t>(-3));
  r0.u4(36, 0x04 | (2u << 3));
  auto rp = ub::parseNavRelposned(r0.b);
  REQUIRE(rp);
  CHECK(rp->nM() == Approx(123.4512));
  CHECK(rp->eM() == Approx(-6.7803));
  CHECK(rp->relPosValid());
  CHECK(rp->carrSoln() == 2);
  Payload r1(64);  // version 1 (F9P)
  r1.u1(0, 1);
  r1.i4(20, 5000);
  r1.u4(60, 0x04 | (1u << 3));
  auto rp1 = ub::parseNavRelposned(r1.b);
  REQUIRE(rp1);
  CHECK(rp1->rel_pos_length_cm == 5000);
  CHECK(rp1->carrSoln() == 1);
  r1.u1(0, 0);
  CHECK_FALSE(ub::parseNavRelposned(r1.b));  // version 0 with the version-1 length
}
