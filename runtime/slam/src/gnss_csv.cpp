#include "furrow/slam/gnss_csv.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <string_view>
#include <type_traits>
#include <vector>

#include "furrow/common/error.hpp"

namespace furrow::slam {
namespace {

constexpr std::size_t kColumns = 16;
constexpr const char* kColumnNames[kColumns] = {
    "t_ns",      "lat_deg",   "lon_deg",   "h_ellipsoid_m", "cov_ee_m2", "cov_en_m2",
    "cov_eu_m2", "cov_ne_m2", "cov_nn_m2", "cov_nu_m2",     "cov_ue_m2", "cov_un_m2",
    "cov_uu_m2", "quality",   "satellites", "hdop"};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw InvalidInput(where + ": " + what);
}

template <typename T>
T parseField(std::string_view field, std::size_t column, const std::string& where) {
  T value{};
  const auto* end = field.data() + field.size();
  const auto [ptr, ec] = std::from_chars(field.data(), end, value);
  if (field.empty() || ec != std::errc() || ptr != end)
    fail(where, std::string("column ") + kColumnNames[column] + ": '" + std::string(field) + "' is not a number");
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) fail(where, std::string("column ") + kColumnNames[column] + " is not finite");
  }
  return value;
}

}  // namespace

gnss::Fix parseGnssCsvLine(const std::string& line, const std::string& where) {
  std::vector<std::string_view> fields;
  std::string_view rest(line);
  while (true) {
    const auto comma = rest.find(',');
    fields.push_back(trim(rest.substr(0, comma)));
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  if (fields.size() != kColumns)
    fail(where, "expected " + std::to_string(kColumns) + " comma-separated columns (t_ns, lat, lon, h, 9 covariance, "
                "quality, satellites, hdop), found " + std::to_string(fields.size()));

  gnss::Fix f;
  f.t_ns = parseField<std::int64_t>(fields[0], 0, where);
  f.lat_deg = parseField<double>(fields[1], 1, where);
  f.lon_deg = parseField<double>(fields[2], 2, where);
  f.h_ellipsoid_m = parseField<double>(fields[3], 3, where);
  if (std::abs(f.lat_deg) > 90.0) fail(where, "lat_deg " + std::string(fields[1]) + " outside [-90, 90]");
  if (std::abs(f.lon_deg) > 180.0) fail(where, "lon_deg " + std::string(fields[2]) + " outside [-180, 180]");
  for (std::size_t k = 0; k < 9; ++k) f.cov_enu_m2(k / 3, k % 3) = parseField<double>(fields[4 + k], 4 + k, where);
  for (int i = 0; i < 3; ++i)
    if (f.cov_enu_m2(i, i) < 0.0)
      fail(where, std::string("negative variance in column ") + kColumnNames[4 + 4 * i]);
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) {
      const double a = f.cov_enu_m2(i, j), b = f.cov_enu_m2(j, i);
      const double scale = std::sqrt(f.cov_enu_m2(i, i) * f.cov_enu_m2(j, j));
      if (std::abs(a - b) > 1e-6 * scale + 1e-12)
        fail(where, std::string("covariance not symmetric: ") + kColumnNames[4 + 3 * i + j] + " != " +
                        kColumnNames[4 + 3 * j + i]);
    }
  f.cov_source = gnss::CovarianceSource::kReceiver;
  const int q = parseField<int>(fields[13], 13, where);
  if (q < 0 || q > static_cast<int>(gnss::FixQuality::kDeadReckoning))
    fail(where, "quality " + std::to_string(q) + " is not a fix quality code 0..5");
  f.quality = static_cast<gnss::FixQuality>(q);
  f.satellites = parseField<int>(fields[14], 14, where);
  if (f.satellites < 0) fail(where, "negative satellite count");
  f.hdop = parseField<double>(fields[15], 15, where);
  if (f.hdop < 0.0) fail(where, "negative hdop");
  return f;
}

std::vector<gnss::Fix> loadGnssCsv(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw InvalidInput("GNSS file " + file.string() + ": cannot open");
  std::vector<gnss::Fix> fixes;
  std::string line;
  std::size_t no = 0;
  while (std::getline(in, line)) {
    ++no;
    const std::string_view t = trim(line);
    if (t.empty() || t.front() == '#') continue;
    const std::string where = file.string() + ":" + std::to_string(no);
    gnss::Fix f = parseGnssCsvLine(line, where);
    if (!fixes.empty() && f.t_ns < fixes.back().t_ns)
      throw TimeOrderError(where + ": t_ns " + std::to_string(f.t_ns) + " is earlier than the previous fix's " +
                           std::to_string(fixes.back().t_ns));
    fixes.push_back(f);
  }
  if (in.bad()) throw InvalidInput("GNSS file " + file.string() + ": read error");
  return fixes;
}

}  // namespace furrow::slam
