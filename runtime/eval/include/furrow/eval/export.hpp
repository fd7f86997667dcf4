#pragma once
/// @file
/// Export of trajectories given in a local ENU frame (x east, y north, z up [m]) to GeoJSON
/// (RFC 7946: [lon, lat, h] positions, WGS84) and KML 2.2 (lon,lat,h), through the ENU anchor,
/// so they can be looked at on a map.

#include <string>
#include <vector>

#include "furrow/eval/trajectory.hpp"
#include "furrow/gnss/enu.hpp"

namespace furrow::eval {

struct NamedTrajectory {
  std::string name;
  const Trajectory* traj = nullptr;
};

/// GeoJSON FeatureCollection, one LineString feature per trajectory (properties: name, poses,
/// path length [m], first/last stamp [s]).
std::string toGeoJson(const std::vector<NamedTrajectory>& trajs, const gnss::LocalEnu& enu);

/// KML document, one Placemark/LineString per trajectory, clamped to the ground (the heights
/// written are ellipsoidal, which KML's "absolute" mode would misread as above sea level).
std::string toKml(const std::vector<NamedTrajectory>& trajs, const gnss::LocalEnu& enu);

/// Parse "lat,lon,h" [deg, deg, m]; throws InvalidInput.
gnss::Geodetic parseAnchor(const std::string& s);

}  // namespace furrow::eval
