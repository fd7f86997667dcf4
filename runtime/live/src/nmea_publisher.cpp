#include "furrow/live/nmea_publisher.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "furrow/drivers/gnss/epoch_assembler.hpp"

namespace furrow::live {

namespace {

constexpr std::int64_t kNsPerDay = 86'400'000'000'000LL;

std::int64_t floorDiv(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

/// UTC split into date and time of day, rounded to 10 ms (the rounding may carry into the date).
struct UtcParts {
  int year = 1970, month = 1, day = 1;
  int hh = 0, mm = 0, ss = 0, cs = 0;
};
UtcParts splitUtc(std::int64_t utc_ns) {
  const std::int64_t cs_total = floorDiv(utc_ns + 5'000'000, 10'000'000);  // centiseconds, rounded
  const std::int64_t cs_per_day = kNsPerDay / 10'000'000;
  const std::int64_t days = floorDiv(cs_total, cs_per_day);
  std::int64_t tod = cs_total - days * cs_per_day;
  UtcParts u;
  drivers::gnss::civilFromDays(days, u.year, u.month, u.day);
  u.cs = static_cast<int>(tod % 100);
  tod /= 100;
  u.ss = static_cast<int>(tod % 60);
  tod /= 60;
  u.mm = static_cast<int>(tod % 60);
  u.hh = static_cast<int>(tod / 60);
  return u;
}

std::string timeField(const UtcParts& u) {
  char b[16];
  std::snprintf(b, sizeof b, "%02d%02d%02d.%02d", u.hh, u.mm, u.ss, u.cs);
  return b;
}

/// "ddmm.mmmmmmm,N" / "dddmm.mmmmmmm,E": integer arithmetic on 1e-7 minutes so that rounding
/// never produces "60.0000000" minutes.
std::string latLonField(double deg, bool is_lat) {
  const double a = std::fabs(deg);
  const auto units = static_cast<std::int64_t>(std::llround(a * 60.0 * 1e7));  // 1e-7 arc minutes
  const std::int64_t per_deg = 60LL * 10'000'000LL;
  const std::int64_t d = units / per_deg;
  const std::int64_t rem = units % per_deg;
  const std::int64_t m_int = rem / 10'000'000LL, m_frac = rem % 10'000'000LL;
  char b[40];
  const char hemi = is_lat ? (deg < 0 ? 'S' : 'N') : (deg < 0 ? 'W' : 'E');
  std::snprintf(b, sizeof b, is_lat ? "%02lld%02lld.%07lld,%c" : "%03lld%02lld.%07lld,%c", static_cast<long long>(d),
                static_cast<long long>(m_int), static_cast<long long>(m_frac), hemi);
  return b;
}

std::string fixed(double v, int decimals) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

/// An angle in [0, 360) with 2 decimals that never prints "360.00".
std::string angleField(double deg) {
  double a = std::fmod(deg, 360.0);
  if (a < 0) a += 360.0;
  long long c = std::llround(a * 100.0);
  if (c >= 36000) c -= 36000;
  char b[48];
  std::snprintf(b, sizeof b, "%lld.%02lld", c / 100, c % 100);
  return b;
}

bool validTalker(const std::string& t) {
  return t.size() == 2 && std::all_of(t.begin(), t.end(), [](char c) { return c >= 'A' && c <= 'Z'; });
}

std::string talkerOf(const NmeaOptions& o) { return validTalker(o.talker) ? o.talker : std::string("GP"); }

char rmcMode(NmeaQuality q) {
  switch (q) {
    case NmeaQuality::kGps: return 'A';
    case NmeaQuality::kDgps: return 'D';
    case NmeaQuality::kRtkFixed: return 'R';
    case NmeaQuality::kRtkFloat: return 'F';
    case NmeaQuality::kDeadReckoning: return 'E';
    case NmeaQuality::kInvalid: break;
  }
  return 'N';
}

}  // namespace

std::uint8_t nmeaChecksum(std::string_view body) {
  std::uint8_t x = 0;
  for (char c : body) x ^= static_cast<std::uint8_t>(c);
  return x;
}

std::string nmeaSentence(std::string_view body) {
  char tail[8];
  std::snprintf(tail, sizeof tail, "*%02X\r\n", nmeaChecksum(body));
  std::string s;
  s.reserve(body.size() + 6);
  s += '$';
  s += body;
  s += tail;
  return s;
}

std::string formatGga(const GeoPose& p, std::int64_t utc_ns, const NmeaOptions& o) {
  const UtcParts u = splitUtc(utc_ns);
  std::string b = talkerOf(o) + "GGA," + timeField(u) + ",";
  const bool pos = p.has_position && p.quality != NmeaQuality::kInvalid && std::isfinite(p.lat_deg) &&
                   std::isfinite(p.lon_deg) && std::isfinite(p.h_ellipsoid_m);
  if (!pos) {
    b += ",,,,0,00,99.9,,M,,M,,";
    return nmeaSentence(b);
  }
  char sats[8];
  std::snprintf(sats, sizeof sats, "%02d", std::clamp(p.satellites, 0, 99));
  b += latLonField(p.lat_deg, true) + "," + latLonField(p.lon_deg, false) + ",";
  b += std::to_string(static_cast<int>(p.quality)) + "," + sats + "," + fixed(std::clamp(p.hdop, 0.0, 99.9), 1) + ",";
  b += fixed(p.h_ellipsoid_m - o.geoid_sep_m, 4) + ",M," + fixed(o.geoid_sep_m, 4) + ",M,,";
  return nmeaSentence(b);
}

std::string formatRmc(const GeoPose& p, std::int64_t utc_ns, const NmeaOptions& o) {
  const UtcParts u = splitUtc(utc_ns);
  char date[8];
  std::snprintf(date, sizeof date, "%02d%02d%02d", u.day, u.month, u.year % 100);
  std::string b = talkerOf(o) + "RMC," + timeField(u) + ",";
  const bool pos = p.has_position && p.quality != NmeaQuality::kInvalid && std::isfinite(p.lat_deg) &&
                   std::isfinite(p.lon_deg);
  if (!pos) {
    b += std::string("V,,,,,,,") + date + ",,,N";
    return nmeaSentence(b);
  }
  b += "A," + latLonField(p.lat_deg, true) + "," + latLonField(p.lon_deg, false) + ",";
  const double knots = std::max(0.0, p.speed_m_s) * 3600.0 / 1852.0;
  b += fixed(knots, 3) + ",";
  b += (p.course_deg && std::isfinite(*p.course_deg) ? angleField(*p.course_deg) : std::string()) + ",";
  b += std::string(date) + ",,," + rmcMode(p.quality);
  return nmeaSentence(b);
}

std::string formatHdt(const GeoPose& p, const NmeaOptions& o) {
  if (!p.has_position || p.quality == NmeaQuality::kInvalid || !p.heading_deg || !std::isfinite(*p.heading_deg))
    return {};
  return nmeaSentence(talkerOf(o) + "HDT," + angleField(*p.heading_deg) + ",T");
}

std::string formatPose(const GeoPose& p, std::int64_t utc_ns, const NmeaOptions& o) {
  std::string s;
  if (o.gga) s += formatGga(p, utc_ns, o);
  if (o.rmc) s += formatRmc(p, utc_ns, o);
  if (o.hdt) s += formatHdt(p, o);
  return s;
}

DerivedQuality deriveQuality(const QualityInputs& in, const QualityPolicy& policy) {
  DerivedQuality d;
  if (!in.pose_valid || !in.geo_referenced) return d;
  const double since = in.since_gnss_s.value_or(1e9);
  const bool recent = in.since_gnss_s && since <= policy.gnss_recent_s;
  if (!in.visual_ok || !recent) {
    d.quality = NmeaQuality::kDeadReckoning;
  } else {
    switch (in.gnss_quality_code) {
      case 4: d.quality = NmeaQuality::kRtkFixed; break;
      case 5: d.quality = NmeaQuality::kRtkFloat; break;
      case 2: d.quality = NmeaQuality::kDgps; break;
      default: d.quality = NmeaQuality::kGps; break;
    }
  }
  d.satellites = recent ? std::clamp(in.gnss_satellites, 0, 99) : 0;
  const double sigma = std::max(0.0, in.gnss_sigma_h_m) + policy.drift_m_per_s * std::min(since, 1e4);
  d.hdop = std::clamp(sigma / std::max(policy.uere_m, 1e-6), 0.1, 99.9);
  return d;
}

UtcClock::UtcClock() {
  timespec rt{}, mono{};
  clock_gettime(CLOCK_REALTIME, &rt);
  clock_gettime(CLOCK_MONOTONIC, &mono);
  utc_minus_mono_ns_ = (static_cast<std::int64_t>(rt.tv_sec) - mono.tv_sec) * 1'000'000'000LL + (rt.tv_nsec - mono.tv_nsec);
}

void UtcClock::observe(std::int64_t t_host_ns, std::int64_t t_utc_ns, std::int64_t latency_ns) {
  const std::int64_t cand = t_utc_ns - t_host_ns + latency_ns;
  // Sliding-window maximum: older, smaller candidates can never be the maximum again.
  while (!window_.empty() && window_.back().second <= cand) window_.pop_back();
  window_.emplace_back(t_host_ns, cand);
  while (window_.front().first < t_host_ns - kWindowNs) window_.pop_front();  // keeps the newest
  utc_minus_mono_ns_ = window_.front().second;
  from_gnss_ = true;
}

}  // namespace furrow::live
