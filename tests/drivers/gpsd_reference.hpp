#pragma once
// Helpers for comparing furrow's GNSS solutions with gpsd's regression outputs (*.log.chk).
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "furrow/drivers/gnss/epoch_assembler.hpp"
#include "furrow/drivers/gnss/stream_lexer.hpp"

namespace gpsdref {

struct Tpv {
  std::int64_t t_utc_ns = 0;
  int mode = 0;
  std::optional<int> status;
  std::optional<double> lat, lon, alt_hae, alt_msl;
  int line = 0;
};

inline std::optional<std::string> field(const std::string& line, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const auto p = line.find(k);
  if (p == std::string::npos) return std::nullopt;
  auto b = p + k.size();
  auto e = b;
  if (line[b] == '"') {
    e = line.find('"', b + 1);
    return line.substr(b + 1, e - b - 1);
  }
  while (e < line.size() && line[e] != ',' && line[e] != '}') ++e;
  return line.substr(b, e - b);
}

inline std::optional<double> number(const std::string& line, const std::string& key) {
  auto f = field(line, key);
  if (!f) return std::nullopt;
  return std::strtod(f->c_str(), nullptr);
}

/// "2020-03-18T13:28:19.600Z" → ns since the Unix epoch.
inline std::int64_t parseIsoTime(const std::string& s) {
  int y, mo, d, h, mi;
  double sec;
  if (std::sscanf(s.c_str(), "%d-%d-%dT%d:%d:%lfZ", &y, &mo, &d, &h, &mi, &sec) != 6) return INT64_MIN;
  const std::int64_t days = furrow::drivers::gnss::daysFromCivil(y, mo, d);
  return days * 86400000000000LL + (h * 3600LL + mi * 60LL) * 1000000000LL +
         static_cast<std::int64_t>(std::llround(sec * 1e3)) * 1000000LL;
}

/// All TPV reports that have a time, in file order.
inline std::vector<Tpv> readTpv(const std::string& chk_path) {
  std::ifstream in(chk_path);
  std::vector<Tpv> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.rfind("{\"class\":\"TPV\"", 0) != 0) continue;
    auto t = field(line, "time");
    if (!t) continue;
    Tpv v;
    v.line = n;
    v.t_utc_ns = parseIsoTime(*t);
    v.mode = static_cast<int>(number(line, "mode").value_or(0));
    if (auto s = number(line, "status")) v.status = static_cast<int>(*s);
    v.lat = number(line, "lat");
    v.lon = number(line, "lon");
    v.alt_hae = number(line, "altHAE");
    v.alt_msl = number(line, "altMSL");
    out.push_back(v);
  }
  return out;
}

inline std::vector<std::uint8_t> readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Run the pure pipeline (lexer + assembler) over a capture.
inline std::vector<furrow::drivers::gnss::Solution> decode(const std::vector<std::uint8_t>& bytes,
                                                           furrow::drivers::gnss::LexerStats* stats = nullptr) {
  using namespace furrow::drivers::gnss;
  std::vector<Solution> sols;
  StreamLexer lx;
  EpochAssembler as([&](const Solution& s) { sols.push_back(s); });
  std::int64_t t = 0;
  // gpsd's logs carry '#' comment lines (headers, notes quoting "$GPGRS" ...), which gpsfake
  // skips; skip them the same way: a '#' at the start of a line between frames.
  bool line_start = true, comment = false;
  for (std::uint8_t b : bytes) {
    if (comment) {
      if (b == '\n') comment = false, line_start = true;
      continue;
    }
    if (line_start && b == '#' && lx.idle()) {
      comment = true;
      continue;
    }
    line_start = b == '\n';
    if (auto f = lx.feed(b)) as.add(*f, ++t);
  }
  while (auto f = lx.drain()) as.add(*f, ++t);
  as.flush();
  if (stats) *stats = lx.stats();
  return sols;
}

}  // namespace gpsdref
