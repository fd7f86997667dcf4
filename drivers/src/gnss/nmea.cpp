#include "furrow/drivers/gnss/nmea.hpp"

#include <array>
#include <charconv>
#include <cmath>

namespace furrow::drivers::gnss::nmea {

namespace {

/// The comma-separated fields of a sentence body, as views (no allocation).
class Fields {
 public:
  static constexpr std::size_t kMax = 48;
  explicit Fields(std::string_view sentence) {
    if (!sentence.empty() && sentence.front() == '$') sentence.remove_prefix(1);
    std::size_t start = 0;
    for (std::size_t i = 0; i <= sentence.size(); ++i) {
      if (i == sentence.size() || sentence[i] == ',') {
        if (n_ < kMax) f_[n_++] = sentence.substr(start, i - start);
        else overflow_ = true;
        start = i + 1;
      }
    }
  }
  std::size_t size() const { return n_; }
  bool overflow() const { return overflow_; }
  /// Field i (0 = address); empty view when absent.
  std::string_view operator[](std::size_t i) const { return i < n_ ? f_[i] : std::string_view{}; }

 private:
  std::array<std::string_view, kMax> f_{};
  std::size_t n_ = 0;
  bool overflow_ = false;
};

bool isDigits(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  return true;
}

/// Parse a decimal number; empty → nullopt, success; malformed → false.
bool num(std::string_view s, std::optional<double>& out) {
  out.reset();
  if (s.empty()) return true;
  double v = 0.0;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, v, std::chars_format::fixed);
  if (ec != std::errc() || p != end || !std::isfinite(v)) return false;
  out = v;
  return true;
}

bool num(std::string_view s, std::optional<int>& out) {
  out.reset();
  if (s.empty()) return true;
  int v = 0;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, v);
  if (ec != std::errc() || p != end) return false;
  out = v;
  return true;
}

bool latlon(const Fields& f, std::size_t i, bool is_lat, std::optional<double>& out) {
  out.reset();
  if (f[i].empty() && f[i + 1].empty()) return true;
  out = parseLatLon(f[i], f[i + 1], is_lat);
  return out.has_value();
}

bool tod(std::string_view s, std::optional<TimeOfDayNs>& out) {
  out.reset();
  if (s.empty()) return true;
  out = parseTimeOfDay(s);
  return out.has_value();
}

char firstChar(std::string_view s) { return s.empty() ? 0 : s.front(); }

/// "ddmmyy" → day, month, year (two-digit years 80..99 → 19xx, else 20xx).
bool date(std::string_view s, std::optional<int>& d, std::optional<int>& m, std::optional<int>& y) {
  d.reset(), m.reset(), y.reset();
  if (s.empty()) return true;
  if (s.size() != 6 || !isDigits(s)) return false;
  const int dd = (s[0] - '0') * 10 + (s[1] - '0');
  const int mm = (s[2] - '0') * 10 + (s[3] - '0');
  const int yy = (s[4] - '0') * 10 + (s[5] - '0');
  if (dd < 1 || dd > 31 || mm < 1 || mm > 12) return false;
  d = dd, m = mm, y = yy + (yy >= 80 ? 1900 : 2000);
  return true;
}

std::optional<Address> addressOf(std::string_view a5);

bool matches(std::string_view sentence, const Fields& f, SentenceType type) {
  if (sentence.empty() || sentence.front() != '$' || f.overflow()) return false;
  auto a = addressOf(f[0]);
  return a && a->type == type;
}

}  // namespace

std::optional<Address> parseAddress(std::string_view s) {
  if (s.size() < 6 || s[0] != '$') return std::nullopt;
  if (s.size() > 6 && s[6] != ',') return std::nullopt;
  return addressOf(s.substr(1, 5));
}

namespace {
std::optional<Address> addressOf(std::string_view a5) {
  if (a5.size() != 5) return std::nullopt;
  const std::string_view t = a5.substr(0, 2), ty = a5.substr(2, 3);
  Address a;
  if (t == "GP") a.talker = Talker::kGP;
  else if (t == "GN") a.talker = Talker::kGN;
  else if (t == "GL") a.talker = Talker::kGL;
  else if (t == "GA") a.talker = Talker::kGA;
  else if (t == "GB") a.talker = Talker::kGB;
  else if (t == "BD") a.talker = Talker::kBD;
  else if (t == "GQ") a.talker = Talker::kGQ;
  else if (t == "GI") a.talker = Talker::kGI;
  if (ty == "GGA") a.type = SentenceType::kGGA;
  else if (ty == "RMC") a.type = SentenceType::kRMC;
  else if (ty == "GST") a.type = SentenceType::kGST;
  else if (ty == "GSA") a.type = SentenceType::kGSA;
  else if (ty == "GNS") a.type = SentenceType::kGNS;
  else if (ty == "VTG") a.type = SentenceType::kVTG;
  else if (ty == "ZDA") a.type = SentenceType::kZDA;
  else if (ty == "GLL") a.type = SentenceType::kGLL;
  return a;
}
}  // namespace

std::optional<double> parseLatLon(std::string_view v, std::string_view hemi, bool is_lat) {
  if (v.empty() || hemi.size() != 1) return std::nullopt;
  const std::size_t dot = v.find('.');
  const std::size_t int_len = dot == std::string_view::npos ? v.size() : dot;
  if (int_len < 3 || int_len > (is_lat ? 4u : 5u)) return std::nullopt;
  const std::string_view deg_s = v.substr(0, int_len - 2);
  const std::string_view min_s = v.substr(int_len - 2);
  if (!isDigits(deg_s) || !isDigits(min_s.substr(0, 2))) return std::nullopt;
  if (dot != std::string_view::npos && !isDigits(v.substr(dot + 1)) && v.size() > dot + 1)
    return std::nullopt;
  int deg = 0;
  std::from_chars(deg_s.data(), deg_s.data() + deg_s.size(), deg);
  std::optional<double> minutes;
  if (!num(min_s, minutes) || !minutes || *minutes >= 60.0) return std::nullopt;
  const double value = deg + *minutes / 60.0;
  if (value > (is_lat ? 90.0 : 180.0)) return std::nullopt;
  const char h = hemi[0];
  if (is_lat ? (h != 'N' && h != 'S') : (h != 'E' && h != 'W')) return std::nullopt;
  return (h == 'S' || h == 'W') ? -value : value;
}

std::optional<TimeOfDayNs> parseTimeOfDay(std::string_view s) {
  if (s.size() < 6 || !isDigits(s.substr(0, 6))) return std::nullopt;
  const int hh = (s[0] - '0') * 10 + (s[1] - '0');
  const int mm = (s[2] - '0') * 10 + (s[3] - '0');
  const int ss = (s[4] - '0') * 10 + (s[5] - '0');
  if (hh > 23 || mm > 59 || ss > 60) return std::nullopt;
  std::int64_t frac_ns = 0;
  if (s.size() > 6) {
    if (s[6] != '.') return std::nullopt;
    const std::string_view frac = s.substr(7);
    if (frac.size() > 9 || (!frac.empty() && !isDigits(frac))) return std::nullopt;
    std::int64_t scale = 100000000;
    for (char c : frac) {
      frac_ns += (c - '0') * scale;
      scale /= 10;
    }
  }
  return ((static_cast<std::int64_t>(hh) * 60 + mm) * 60 + ss) * 1000000000LL + frac_ns;
}

std::optional<Gga> parseGga(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kGGA) || f.size() < 10) return std::nullopt;
  Gga g;
  std::optional<int> q;
  if (!tod(f[1], g.utc_tod_ns) || !latlon(f, 2, true, g.lat_deg) || !latlon(f, 4, false, g.lon_deg) ||
      !num(f[6], q) || !num(f[7], g.satellites) || !num(f[8], g.hdop) || !num(f[9], g.alt_msl_m) ||
      !num(f[11], g.geoid_sep_m) || !num(f[13], g.dgps_age_s) || !num(f[14], g.dgps_station))
    return std::nullopt;
  g.quality = q.value_or(0);
  if (g.quality < 0 || g.quality > 9) return std::nullopt;
  return g;
}

std::optional<Rmc> parseRmc(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kRMC) || f.size() < 10) return std::nullopt;
  Rmc r;
  if (!tod(f[1], r.utc_tod_ns) || !latlon(f, 3, true, r.lat_deg) || !latlon(f, 5, false, r.lon_deg) ||
      !num(f[7], r.speed_knots) || !num(f[8], r.course_deg) || !date(f[9], r.day, r.month, r.year) ||
      !num(f[10], r.magvar_deg))
    return std::nullopt;
  r.valid = f[2] == "A";
  if (r.magvar_deg && f[11] == "W") r.magvar_deg = -*r.magvar_deg;
  r.mode = firstChar(f[12]);
  return r;
}

std::optional<Gst> parseGst(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kGST) || f.size() < 9) return std::nullopt;
  Gst g;
  if (!tod(f[1], g.utc_tod_ns) || !num(f[2], g.rms_m) || !num(f[3], g.sd_major_m) ||
      !num(f[4], g.sd_minor_m) || !num(f[5], g.orient_deg) || !num(f[6], g.sd_lat_m) ||
      !num(f[7], g.sd_lon_m) || !num(f[8], g.sd_alt_m))
    return std::nullopt;
  return g;
}

std::optional<Gsa> parseGsa(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kGSA) || f.size() < 18) return std::nullopt;
  Gsa g;
  g.selection = firstChar(f[1]);
  std::optional<int> ft;
  if (!num(f[2], ft)) return std::nullopt;
  g.fix_type = ft.value_or(0);
  for (std::size_t i = 3; i < 15; ++i) g.satellites_used += f[i].empty() ? 0 : 1;
  if (!num(f[15], g.pdop) || !num(f[16], g.hdop) || !num(f[17], g.vdop) || !num(f[18], g.system_id))
    return std::nullopt;
  return g;
}

std::optional<Gns> parseGns(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kGNS) || f.size() < 13) return std::nullopt;
  Gns g;
  if (!tod(f[1], g.utc_tod_ns) || !latlon(f, 2, true, g.lat_deg) || !latlon(f, 4, false, g.lon_deg) ||
      !num(f[7], g.satellites) || !num(f[8], g.hdop) || !num(f[9], g.alt_msl_m) ||
      !num(f[10], g.geoid_sep_m) || !num(f[11], g.dgps_age_s) || !num(f[12], g.dgps_station))
    return std::nullopt;
  const std::string_view mode = f[6];
  for (std::size_t i = 0; i < mode.size() && i < sizeof(g.mode); ++i) g.mode[i] = mode[i];
  g.nav_status = firstChar(f[13]);
  return g;
}

std::optional<Vtg> parseVtg(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kVTG) || f.size() < 9) return std::nullopt;
  Vtg v;
  if (!num(f[1], v.course_true_deg) || !num(f[3], v.course_mag_deg) || !num(f[5], v.speed_knots) ||
      !num(f[7], v.speed_kmh))
    return std::nullopt;
  v.mode = firstChar(f[9]);
  return v;
}

std::optional<Zda> parseZda(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kZDA) || f.size() < 5) return std::nullopt;
  Zda z;
  if (!tod(f[1], z.utc_tod_ns) || !num(f[2], z.day) || !num(f[3], z.month) || !num(f[4], z.year) ||
      !num(f[5], z.tz_hours) || !num(f[6], z.tz_minutes))
    return std::nullopt;
  if ((z.day && (*z.day < 1 || *z.day > 31)) || (z.month && (*z.month < 1 || *z.month > 12)) ||
      (z.year && (*z.year < 1980 || *z.year > 2200)))
    return std::nullopt;
  return z;
}

std::optional<Gll> parseGll(std::string_view s) {
  const Fields f(s);
  if (!matches(s, f, SentenceType::kGLL) || f.size() < 7) return std::nullopt;
  Gll g;
  if (!latlon(f, 1, true, g.lat_deg) || !latlon(f, 3, false, g.lon_deg) || !tod(f[5], g.utc_tod_ns))
    return std::nullopt;
  g.valid = f[6] == "A";
  g.mode = firstChar(f[7]);
  return g;
}

}  // namespace furrow::drivers::gnss::nmea
