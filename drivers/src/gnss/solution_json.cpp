#include <cstdio>

#include "furrow/drivers/gnss/epoch_assembler.hpp"

namespace furrow::drivers::gnss {

void civilFromDays(std::int64_t z, int& y, int& m, int& d) {
  z += 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const std::int64_t doe = z - era * 146097;
  const std::int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const std::int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const std::int64_t mp = (5 * doy + 2) / 153;
  d = static_cast<int>(doy - (153 * mp + 2) / 5 + 1);
  m = static_cast<int>(mp < 10 ? mp + 3 : mp - 9);
  y = static_cast<int>(yoe + era * 400 + (m <= 2));
}

namespace {
const char* qualityName(furrow::gnss::FixQuality q) {
  using Q = furrow::gnss::FixQuality;
  switch (q) {
    case Q::kRtkFixed: return "rtk_fixed";
    case Q::kRtkFloat: return "rtk_float";
    case Q::kDgps: return "dgps";
    case Q::kSingle: return "single";
    case Q::kDeadReckoning: return "dr";
    case Q::kNone: break;
  }
  return "none";
}
const char* covSourceName(furrow::gnss::CovarianceSource c) {
  using C = furrow::gnss::CovarianceSource;
  switch (c) {
    case C::kReceiver: return "receiver";
    case C::kHdop: return "hdop";
    case C::kDefault: break;
  }
  return "default";
}
}  // namespace

std::string toJson(const Solution& s) {
  const auto& f = s.fix;
  std::string out;
  out.reserve(400);
  char tmp[96];
  out += "{\"t_utc\":";
  if (f.t_utc_ns) {
    constexpr std::int64_t kDay = 86400LL * 1000000000LL;
    std::int64_t days = *f.t_utc_ns / kDay, rem = *f.t_utc_ns % kDay;
    if (rem < 0) rem += kDay, --days;
    int y, mo, d;
    civilFromDays(days, y, mo, d);
    const std::int64_t ms = (rem + 500000) / 1000000;  // rounded to the millisecond
    std::snprintf(tmp, sizeof tmp, "\"%04d-%02d-%02dT%02d:%02d:%02d.%03dZ\"", y, mo, d,
                  static_cast<int>(ms / 3600000), static_cast<int>(ms / 60000 % 60),
                  static_cast<int>(ms / 1000 % 60), static_cast<int>(ms % 1000));
    out += tmp;
  } else {
    out += "null";
  }
  std::snprintf(tmp, sizeof tmp, ",\"t_mono_ns\":%lld", static_cast<long long>(f.t_ns));
  out += tmp;
  if (s.has_position) {
    std::snprintf(tmp, sizeof tmp, ",\"lat\":%.9f,\"lon\":%.9f", f.lat_deg, f.lon_deg);
    out += tmp;
  } else {
    out += ",\"lat\":null,\"lon\":null";
  }
  if (s.has_h_ellipsoid) std::snprintf(tmp, sizeof tmp, ",\"h_ellipsoid_m\":%.4f", f.h_ellipsoid_m);
  else std::snprintf(tmp, sizeof tmp, ",\"h_ellipsoid_m\":null");
  out += tmp;
  if (f.h_msl_m) std::snprintf(tmp, sizeof tmp, ",\"h_msl_m\":%.4f", *f.h_msl_m);
  else std::snprintf(tmp, sizeof tmp, ",\"h_msl_m\":null");
  out += tmp;
  std::snprintf(tmp, sizeof tmp, ",\"quality\":\"%s\",\"mode\":%d,\"sats\":%d,\"hdop\":%.2f",
                qualityName(f.quality), s.mode, f.satellites, f.hdop);
  out += tmp;
  if (f.cov_source == furrow::gnss::CovarianceSource::kDefault) {
    out += ",\"cov_enu_m2\":null";
  } else {
    out += ",\"cov_enu_m2\":[";
    for (int i = 0; i < 9; ++i) {
      std::snprintf(tmp, sizeof tmp, "%s%.6g", i ? "," : "", f.cov_enu_m2(i / 3, i % 3));
      out += tmp;
    }
    out += "]";
  }
  out += ",\"cov_source\":\"";
  out += covSourceName(f.cov_source);
  out += "\"}";
  return out;
}

}  // namespace furrow::drivers::gnss
