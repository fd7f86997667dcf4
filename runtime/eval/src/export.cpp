// GeoJSON and KML export through the ENU anchor.
#include "furrow/eval/export.hpp"

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::eval {

namespace {

std::string escapeJson(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
    } else {
      o += c;
    }
  }
  return o;
}

std::string escapeXml(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

/// "lon,lat,h" with 1e-9 deg (0.1 mm) and 1 mm resolution; `sep` between the three.
std::string lonLatH(const gnss::Geodetic& g, const char* sep) {
  char b[96];
  std::snprintf(b, sizeof b, "%.9f%s%.9f%s%.3f", g.lon_deg, sep, g.lat_deg, sep, g.h_m);
  return b;
}

}  // namespace

gnss::Geodetic parseAnchor(const std::string& s) {
  gnss::Geodetic g;
  double* v[3] = {&g.lat_deg, &g.lon_deg, &g.h_m};
  const char* p = s.c_str();
  for (int i = 0; i < 3; ++i) {
    char* end = nullptr;
    *v[i] = std::strtod(p, &end);
    if (end == p) throw InvalidInput("anchor '" + s + "': expected lat,lon,h [deg,deg,m]");
    p = end;
    if (i < 2) {
      if (*p != ',') throw InvalidInput("anchor '" + s + "': expected lat,lon,h [deg,deg,m]");
      ++p;
    }
  }
  if (*p != '\0') throw InvalidInput("anchor '" + s + "': trailing characters");
  gnss::validateGeodetic(g, "anchor");
  return g;
}

std::string toGeoJson(const std::vector<NamedTrajectory>& trajs, const gnss::LocalEnu& enu) {
  std::ostringstream o;
  o << "{\"type\":\"FeatureCollection\",\"features\":[";
  for (std::size_t k = 0; k < trajs.size(); ++k) {
    const Trajectory& t = *trajs[k].traj;
    if (t.empty()) throw InvalidInput("export: trajectory '" + trajs[k].name + "' is empty");
    o << (k ? "," : "") << "\n{\"type\":\"Feature\",\"properties\":{\"name\":\"" << escapeJson(trajs[k].name)
      << "\",\"poses\":" << t.size();
    char b[160];
    std::snprintf(b, sizeof b, ",\"path_length_m\":%.3f,\"t_first_s\":%.9f,\"t_last_s\":%.9f", t.pathLength(),
                  t.t_s.front(), t.t_s.back());
    o << b << "},\"geometry\":{\"type\":\"LineString\",\"coordinates\":[";
    for (std::size_t i = 0; i < t.size(); ++i)
      o << (i ? "," : "") << '[' << lonLatH(enu.toGeodetic(t.position(i)), ",") << ']';
    o << "]}}";
  }
  o << "\n]}\n";
  return o.str();
}

std::string toKml(const std::vector<NamedTrajectory>& trajs, const gnss::LocalEnu& enu) {
  static const char* colors[] = {"ffb27200", "ff005ed5", "ff739e00", "ffa779cc"};  // aabbggrr
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n"
       "<name>furrow trajectories</name>\n";
  for (std::size_t k = 0; k < trajs.size(); ++k) {
    const Trajectory& t = *trajs[k].traj;
    if (t.empty()) throw InvalidInput("export: trajectory '" + trajs[k].name + "' is empty");
    o << "<Style id=\"s" << k << "\"><LineStyle><color>" << colors[k % 4]
      << "</color><width>3</width></LineStyle></Style>\n";
    o << "<Placemark><name>" << escapeXml(trajs[k].name) << "</name><styleUrl>#s" << k
      << "</styleUrl>\n<LineString><tessellate>1</tessellate><altitudeMode>clampToGround</altitudeMode><coordinates>\n";
    for (std::size_t i = 0; i < t.size(); ++i) o << lonLatH(enu.toGeodetic(t.position(i)), ",") << '\n';
    o << "</coordinates></LineString></Placemark>\n";
  }
  o << "</Document>\n</kml>\n";
  return o.str();
}

}  // namespace furrow::eval
