// libFuzzer target: each NMEA sentence parser on an arbitrary sentence text.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "furrow/drivers/gnss/nmea.hpp"

namespace nm = furrow::drivers::gnss::nmea;

namespace {
void checkLatLon(const std::optional<double>& lat, const std::optional<double>& lon) {
  if (lat && !(std::abs(*lat) <= 90.0)) std::abort();
  if (lon && !(std::abs(*lon) <= 180.0)) std::abort();
}
void checkTod(const std::optional<nm::TimeOfDayNs>& t) {
  if (t && (*t < 0 || *t >= 86401LL * 1000000000LL)) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view s(reinterpret_cast<const char*>(data), size);
  (void)nm::parseAddress(s);
  if (auto g = nm::parseGga(s)) checkLatLon(g->lat_deg, g->lon_deg), checkTod(g->utc_tod_ns);
  if (auto r = nm::parseRmc(s)) {
    checkLatLon(r->lat_deg, r->lon_deg), checkTod(r->utc_tod_ns);
    if (r->month && (*r->month < 1 || *r->month > 12)) std::abort();
  }
  if (auto g = nm::parseGst(s)) checkTod(g->utc_tod_ns);
  if (auto g = nm::parseGsa(s)) {
    if (g->satellites_used > 12) std::abort();
  }
  if (auto g = nm::parseGns(s)) checkLatLon(g->lat_deg, g->lon_deg), checkTod(g->utc_tod_ns);
  (void)nm::parseVtg(s);
  if (auto z = nm::parseZda(s)) checkTod(z->utc_tod_ns);
  if (auto g = nm::parseGll(s)) checkLatLon(g->lat_deg, g->lon_deg);
  return 0;
}
