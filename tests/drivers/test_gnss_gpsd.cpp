// furrow's GNSS decoding against gpsd on 20 real receiver captures (gpsd's regression suite).
//
// How gpsd reports: it emits a TPV after (almost) every sentence or UBX message, merging the
// fields of the current cycle, so one epoch yields several TPVs; the last TPV of an epoch has
// every field of that epoch. We compare furrow's single solution per epoch with the last TPV
// that carries that epoch's time:
//   time (to the millisecond gpsd prints), mode, latitude and longitude (1e-7 deg), altHAE and
//   altMSL (1 mm) with the same presence, and gpsd's status against furrow's quality.
// Deliberate differences, each checked by a precise rule below:
//   (a) gpsd needs a cycle or two to identify the receiver and its reporting cycle and reports
//       no timed TPV for it; at the end it may not report the last, unterminated cycle. furrow
//       reports those epochs: positioned solutions before gpsd's first or after its last timed
//       TPV are allowed. Inside that span every positioned furrow solution must match.
//   (b) GSA says "2D" while GGA carries an altitude (mtk-3301, haicom-305N): gpsd says mode 3,
//       furrow keeps the receiver's own 2D (the altitude was not solved for).
//   (c) UBX NAV-PVT with gnssFixOK = 0 (ublox-glo: fixType 2/3 outside the DOP/accuracy masks):
//       gpsd reports the fix as normal (status 1); furrow reports the receiver's mode but
//       quality "none" so that the SLAM does not use it (u-blox: such fixes "should not be used").
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <map>

#include "gpsd_reference.hpp"

namespace fs = std::filesystem;
using furrow::drivers::gnss::Solution;
using furrow::gnss::FixQuality;

namespace {

FixQuality qualityFromStatus(std::optional<int> status) {
  switch (status.value_or(1)) {
    case 2: return FixQuality::kDgps;
    case 3: return FixQuality::kRtkFixed;
    case 4: return FixQuality::kRtkFloat;
    case 5: case 6: return FixQuality::kDeadReckoning;
    default: return FixQuality::kSingle;
  }
}

std::int64_t roundMs(std::int64_t t_ns) { return (t_ns + 500000) / 1000000 * 1000000; }

}  // namespace

TEST_CASE("GNSS solutions agree with gpsd on every capture", "[gnss][gpsd]") {
  const fs::path dir = fs::path(FURROW_SHARED_DATA_DIR) / "gpsd";
  REQUIRE(fs::is_directory(dir));
  int logs = 0;
  std::size_t total_matched = 0;
  double max_dlatlon_deg = 0, max_dhae_m = 0, max_dmsl_m = 0, max_dt_s = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".log") continue;
    ++logs;
    const std::string name = entry.path().filename().string();
    INFO("log " << name);
    furrow::drivers::gnss::LexerStats lex;
    const auto sols = gpsdref::decode(gpsdref::readBytes(entry.path()), &lex);
    const auto tpvs = gpsdref::readTpv(entry.path().string() + ".chk");
    // real captures are clean, except mtk-3301's three proprietary $POLYN lines, which have no
    // checksum (its header says so) and are rejected
    CHECK(lex.nmea_checksum_failures + lex.ubx_checksum_failures == (name == "mtk-3301.log" ? 3u : 0u));

    std::map<std::int64_t, gpsdref::Tpv> last;  // last TPV per epoch time
    for (const auto& v : tpvs) last[v.t_utc_ns] = v;
    std::map<std::int64_t, const Solution*> ours;
    for (const auto& s : sols)
      if (s.fix.t_utc_ns) {
        CHECK(ours.count(roundMs(*s.fix.t_utc_ns)) == 0);  // one solution per epoch
        ours[roundMs(*s.fix.t_utc_ns)] = &s;
      }

    std::size_t matched = 0;
    for (const auto& [t, v] : last) {
      INFO("gpsd TPV at " << name << ".chk line " << v.line);
      const auto it = ours.find(t);
      if (v.mode < 2) {  // gpsd: no fix; furrow must not claim one
        if (it != ours.end()) CHECK(it->second->fix.quality == FixQuality::kNone);
        continue;
      }
      REQUIRE(it != ours.end());
      const Solution& s = *it->second;
      const bool declared_2d_with_altitude = v.mode == 3 && s.mode == 2 && s.fix.h_msl_m.has_value();  // (b)
      if (!declared_2d_with_altitude) CHECK(s.mode == v.mode);
      REQUIRE(v.lat.has_value());
      REQUIRE(s.has_position);
      CHECK(std::abs(s.fix.lat_deg - *v.lat) <= 1e-7);
      CHECK(std::abs(s.fix.lon_deg - *v.lon) <= 1e-7);
      max_dlatlon_deg = std::max({max_dlatlon_deg, std::abs(s.fix.lat_deg - *v.lat), std::abs(s.fix.lon_deg - *v.lon)});
      max_dt_s = std::max(max_dt_s, std::abs(static_cast<double>(*s.fix.t_utc_ns - v.t_utc_ns)) * 1e-9);
      if (s.has_h_ellipsoid && v.alt_hae) max_dhae_m = std::max(max_dhae_m, std::abs(s.fix.h_ellipsoid_m - *v.alt_hae));
      if (s.fix.h_msl_m && v.alt_msl) max_dmsl_m = std::max(max_dmsl_m, std::abs(*s.fix.h_msl_m - *v.alt_msl));
      CHECK(s.has_h_ellipsoid == v.alt_hae.has_value());
      if (s.has_h_ellipsoid && v.alt_hae) CHECK(std::abs(s.fix.h_ellipsoid_m - *v.alt_hae) <= 1e-3);
      CHECK(s.fix.h_msl_m.has_value() == v.alt_msl.has_value());
      if (s.fix.h_msl_m && v.alt_msl) CHECK(std::abs(*s.fix.h_msl_m - *v.alt_msl) <= 1e-3);
      if (s.fix.quality != FixQuality::kNone || !s.itow_ms) {
        CHECK(s.fix.quality == qualityFromStatus(v.status));
      }  // else (c): u-blox gnssFixOK = 0, furrow refuses the fix on purpose
      ++matched;
    }
    // (a) furrow's own positioned epochs inside gpsd's reporting span must all be in gpsd's output
    std::size_t extra_outside = 0;
    if (!last.empty()) {
      const std::int64_t first_t = last.begin()->first, last_t = last.rbegin()->first;
      for (const auto& [t, s] : ours) {
        if (!s->has_position || s->mode < 2) continue;
        if (t < first_t || t > last_t) {
          ++extra_outside;
          continue;
        }
        INFO("furrow solution " << furrow::drivers::gnss::toJson(*s));
        CHECK(last.count(t) == 1);
      }
    } else {
      // gpsd never had a timed fix (ublox-lea-5q: receiver without a fix): nor has furrow
      for (const auto& s : sols) CHECK(s.fix.quality == FixQuality::kNone);
    }
    CHECK(extra_outside <= 2);
    total_matched += matched;
  }
  CHECK(logs == 20);
  CHECK(total_matched > 800);
  // agreement down to gpsd's printed precision (9 decimals in degrees, 4 in metres, ms in time);
  // run with -s to see the values
  CHECK(max_dlatlon_deg <= 1e-9);
  CHECK(max_dhae_m <= 1e-3);
  CHECK(max_dmsl_m <= 1e-3);
  CHECK(max_dt_s <= 0.5e-3);
}
