#include "furrow/sim/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::sim {

namespace {

template <typename P>
ScenarioKey key(std::string name, P* target, std::string unit, std::string help) {
  return ScenarioKey{std::move(name), std::move(unit), std::move(help), target};
}

std::string valueString(const ScenarioKey& k) {
  std::ostringstream os;
  os.precision(10);
  std::visit(
      [&](auto* p) {
        using P = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<P, bool>) {
          os << (*p ? "true" : "false");
        } else if constexpr (std::is_same_v<P, std::string>) {
          os << *p;
        } else if constexpr (std::is_same_v<P, std::vector<double>>) {
          os << "[";
          for (std::size_t i = 0; i < p->size(); ++i) os << (i ? ", " : "") << (*p)[i];
          os << "]";
        } else {
          os << *p;
        }
      },
      k.target);
  return os.str();
}

std::string where(const YAML::Node& n) {
  const auto m = n.Mark();
  if (m.line < 0) return "";
  return " (line " + std::to_string(m.line + 1) + ")";
}

void assign(const ScenarioKey& k, const YAML::Node& v, const std::string& context) {
  auto fail = [&](const char* type) {
    throw InvalidInput("scenario key '" + k.name + "'" + context + ": expected " + type +
                       ", got '" + (v.IsScalar() ? v.Scalar() : std::string("<non-scalar>")) +
                       "'");
  };
  std::visit(
      [&](auto* p) {
        using P = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<P, std::vector<double>>) {
          if (!v.IsSequence()) fail("a list of numbers");
          std::vector<double> out;
          for (const auto& e : v) {
            double d;
            if (!e.IsScalar() || !YAML::convert<double>::decode(e, d) || !std::isfinite(d))
              fail("a list of finite numbers");
            out.push_back(d);
          }
          if (out.size() != p->size())
            throw InvalidInput("scenario key '" + k.name + "'" + context + ": expected " +
                               std::to_string(p->size()) + " numbers");
          *p = out;
        } else {
          if (!v.IsScalar()) fail("a scalar");
          if constexpr (std::is_same_v<P, std::string>) {
            *p = v.Scalar();
          } else if constexpr (std::is_same_v<P, bool>) {
            bool b;
            if (!YAML::convert<bool>::decode(v, b)) fail("true or false");
            *p = b;
          } else if constexpr (std::is_same_v<P, double>) {
            double d;
            if (!YAML::convert<double>::decode(v, d) || !std::isfinite(d)) fail("a finite number");
            *p = d;
          } else {
            // integers: accept only an exact integer literal
            P i;
            if (!YAML::convert<P>::decode(v, i)) fail("an integer");
            *p = i;
          }
        }
      },
      k.target);
}

void flatten(const YAML::Node& node, const std::string& prefix,
             std::vector<std::pair<std::string, YAML::Node>>& out) {
  for (const auto& kv : node) {
    const std::string name = prefix.empty() ? kv.first.Scalar() : prefix + "." + kv.first.Scalar();
    if (kv.second.IsMap()) {
      flatten(kv.second, name, out);
    } else {
      out.emplace_back(name, kv.second);
      // remember the key's own mark for error messages
      out.back().second = kv.second;
    }
  }
}

}  // namespace

std::vector<ScenarioKey> scenarioKeys(Scenario& s) {
  auto& f = s.field;
  auto& l = s.light;
  auto& c = s.camera;
  auto& m = s.motion;
  auto& i = s.imu;
  auto& g = s.gnss;
  auto& k = s.clock;
  auto& o = s.output;
  return {
      key("name", &s.name, "-", "scenario name"),
      key("duration_s", &s.duration_s, "s", "sequence duration"),
      key("seed", &s.seed, "-", "random seed (same scenario and seed: identical output)"),
      key("field.row_spacing_m", &f.row_spacing_m, "m", "distance between soybean rows"),
      key("field.row_length_m", &f.row_length_m, "m", "row length"),
      key("field.rows_margin", &f.rows_margin, "-", "rows planted beyond the driven area, each side"),
      key("field.plant_spacing_m", &f.plant_spacing_m, "m", "distance between plants in a row"),
      key("field.plant_height_min_m", &f.plant_height_min_m, "m", "smallest plant height"),
      key("field.plant_height_max_m", &f.plant_height_max_m, "m", "tallest plant height"),
      key("field.canopy_width_m", &f.canopy_width_m, "m", "width of a plant's leaf cluster"),
      key("field.leaves_per_plant", &f.leaves_per_plant, "-", "leaves of a full-size plant"),
      key("field.leaf_length_m", &f.leaf_length_m, "m", "typical leaf length"),
      key("field.gap_probability", &f.gap_probability, "-", "probability of a missing plant"),
      key("field.weed_density_per_m2", &f.weed_density_per_m2, "1/m^2", "weeds between rows"),
      key("field.stone_density_per_m2", &f.stone_density_per_m2, "1/m^2", "stones on the soil"),
      key("field.residue_density_per_m2", &f.residue_density_per_m2, "1/m^2", "straw residue"),
      key("field.clod_density_per_m2", &f.clod_density_per_m2, "1/m^2", "soil clods"),
      key("field.soil_albedo", &f.soil_albedo, "-", "mean soil reflectance"),
      key("field.leaf_albedo", &f.leaf_albedo, "-", "mean leaf reflectance"),
      key("field.tyre_track_every_rows", &f.tyre_track_every_rows, "-", "tyre tracks every N furrows (0: none)"),
      key("field.headland_m", &f.headland_m, "m", "unplanted strip at the row ends"),
      key("field.edge", &f.edge, "-", "field edge: trees, fence or none"),
      key("field.edge_margin_m", &f.edge_margin_m, "m", "distance from the planted area to the edge"),
      key("field.tree_spacing_m", &f.tree_spacing_m, "m", "distance between edge trees"),
      key("field.tree_height_m", &f.tree_height_m, "m", "typical tree height"),
      key("light.sun_azimuth_deg", &l.sun_azimuth_deg, "deg", "sun azimuth, clockwise from north"),
      key("light.sun_elevation_deg", &l.sun_elevation_deg, "deg", "sun elevation"),
      key("light.sun_intensity", &l.sun_intensity, "-", "direct sunlight relative to sky light"),
      key("light.ambient", &l.ambient, "-", "diffuse sky light"),
      key("light.cloud_cover", &l.cloud_cover, "-", "cloud cover 0..1"),
      key("light.cloud_speed_mps", &l.cloud_speed_mps, "m/s", "cloud drift speed"),
      key("light.exposure", &l.exposure, "-", "camera exposure gain"),
      key("light.exposure_variation", &l.exposure_variation, "-", "relative slow exposure changes"),
      key("camera.width", &c.width, "px", "image width"),
      key("camera.height", &c.height, "px", "image height"),
      key("camera.fx", &c.fx, "px", "focal length x"),
      key("camera.fy", &c.fy, "px", "focal length y"),
      key("camera.cx", &c.cx, "px", "principal point x"),
      key("camera.cy", &c.cy, "px", "principal point y"),
      key("camera.baseline_m", &c.baseline_m, "m", "stereo baseline"),
      key("camera.rate_hz", &c.rate_hz, "Hz", "frame rate"),
      key("camera.height_m", &c.height_m, "m", "left camera height above level ground"),
      key("camera.pitch_deg", &c.pitch_deg, "deg", "downward pitch of the optical axis"),
      key("camera.forward_m", &c.forward_m, "m", "camera ahead of the IMU"),
      key("camera.noise_sigma", &c.noise_sigma, "grey levels", "sensor noise sigma"),
      key("camera.vignetting", &c.vignetting, "-", "relative darkening in the corners"),
      key("camera.motion_blur", &c.motion_blur, "-", "render motion blur"),
      key("camera.exposure_time_s", &c.exposure_time_s, "s", "exposure time (motion blur)"),
      key("camera.blur_samples", &c.blur_samples, "-", "poses averaged for motion blur"),
      key("camera.max_plant_distance_m", &c.max_plant_distance_m, "m", "plants beyond: texture"),
      key("motion.speed_mps", &m.speed_mps, "m/s", "cruise speed in the rows"),
      key("motion.speed_variation_mps", &m.speed_variation_mps, "m/s", "speed change amplitude"),
      key("motion.speed_change_every_m", &m.speed_change_every_m, "m", "distance between speed changes"),
      key("motion.turn_speed_mps", &m.turn_speed_mps, "m/s", "speed in headland U-turns"),
      key("motion.turn_row_skip", &m.turn_row_skip, "rows", "next pass this many rows over"),
      key("motion.standstill_every_m", &m.standstill_every_m, "m", "distance between standstills (0: none)"),
      key("motion.standstill_s", &m.standstill_s, "s", "standstill duration"),
      key("motion.start_standstill_s", &m.start_standstill_s, "s", "standstill at the start"),
      key("motion.accel_time_s", &m.accel_time_s, "s", "duration of a speed change"),
      key("motion.imu_height_m", &m.imu_height_m, "m", "IMU height above the ground"),
      key("motion.roll_amplitude_deg", &m.roll_amplitude_deg, "deg", "ground-roughness roll"),
      key("motion.pitch_amplitude_deg", &m.pitch_amplitude_deg, "deg", "ground-roughness pitch"),
      key("motion.heave_amplitude_m", &m.heave_amplitude_m, "m", "ground-roughness heave"),
      key("motion.roughness_wavelength_m", &m.roughness_wavelength_m, "m", "roughness wavelength"),
      key("motion.start_row_offset", &m.start_row_offset, "rows", "lateral start (0.5: mid-furrow)"),
      key("motion.first_pass_row", &m.first_pass_row, "-", "index of the first driven furrow"),
      key("imu.rate_hz", &i.rate_hz, "Hz", "IMU rate"),
      key("imu.gyro_noise", &i.gyro_noise, "rad/s/sqrt(Hz)", "gyro white noise density"),
      key("imu.accel_noise", &i.accel_noise, "m/s^2/sqrt(Hz)", "accel white noise density"),
      key("imu.gyro_walk", &i.gyro_walk, "rad/s^2/sqrt(Hz)", "gyro bias random walk"),
      key("imu.accel_walk", &i.accel_walk, "m/s^3/sqrt(Hz)", "accel bias random walk"),
      key("imu.gyro_bias_init", &i.gyro_bias_init, "rad/s", "sigma of the initial gyro bias"),
      key("imu.accel_bias_init", &i.accel_bias_init, "m/s^2", "sigma of the initial accel bias"),
      key("imu.vibration_accel_mps2", &i.vibration_accel_mps2, "m/s^2", "vehicle vibration (accel)"),
      key("imu.vibration_gyro_radps", &i.vibration_gyro_radps, "rad/s", "vehicle vibration (gyro)"),
      key("imu.vibration_freq_hz", &i.vibration_freq_hz, "Hz", "main vibration frequency"),
      key("imu.gyro_full_scale_dps", &i.gyro_full_scale_dps, "deg/s", "gyro saturation"),
      key("imu.accel_full_scale_g", &i.accel_full_scale_g, "g", "accel saturation"),
      key("imu.jitter_ns", &i.jitter_ns, "ns", "sigma of the time-stamp jitter"),
      key("imu.gap_every_s", &i.gap_every_s, "s", "period of data gaps (0: none)"),
      key("imu.gap_length_s", &i.gap_length_s, "s", "length of a gap"),
      key("imu.noise", &i.noise, "-", "false: exact measurements"),
      key("gnss.rate_hz", &g.rate_hz, "Hz", "fix rate"),
      key("gnss.lever_arm_m", &g.lever_arm_m, "m", "antenna position in the body frame t_BA"),
      key("gnss.origin_lat_deg", &g.origin_lat_deg, "deg", "ENU origin latitude"),
      key("gnss.origin_lon_deg", &g.origin_lon_deg, "deg", "ENU origin longitude"),
      key("gnss.origin_h_m", &g.origin_h_m, "m", "ENU origin ellipsoidal height"),
      key("gnss.geoid_separation_m", &g.geoid_separation_m, "m", "geoid above ellipsoid (NMEA)"),
      key("gnss.field_heading_deg", &g.field_heading_deg, "deg", "row azimuth, clockwise from north"),
      key("gnss.sigma_m", &g.sigma_m, "m", "white error sigma per axis"),
      key("gnss.sigma_up_scale", &g.sigma_up_scale, "-", "height white-error sigma / sigma_m"),
      key("gnss.bias_sigma_h_m", &g.bias_sigma_h_m, "m", "slow bias, horizontal sigma"),
      key("gnss.bias_sigma_v_m", &g.bias_sigma_v_m, "m", "slow bias, vertical sigma"),
      key("gnss.bias_tau_s", &g.bias_tau_s, "s", "bias correlation time"),
      key("gnss.outlier_probability", &g.outlier_probability, "-", "multipath outlier probability"),
      key("gnss.outlier_sigma_m", &g.outlier_sigma_m, "m", "outlier size"),
      key("gnss.dropout_every_s", &g.dropout_every_s, "s", "period of dropouts (0: none)"),
      key("gnss.dropout_length_s", &g.dropout_length_s, "s", "dropout length"),
      key("gnss.degraded_every_s", &g.degraded_every_s, "s", "period of degraded phases (0: none)"),
      key("gnss.degraded_length_s", &g.degraded_length_s, "s", "degraded phase length"),
      key("gnss.degraded_sigma_scale", &g.degraded_sigma_scale, "-", "sigma multiplier when degraded"),
      key("gnss.reported_sigma_scale", &g.reported_sigma_scale, "-", "reported / true sigma"),
      key("gnss.rtk_sigma_m", &g.rtk_sigma_m, "m", "RTK track sigma per axis"),
      key("gnss.satellites", &g.satellites, "-", "typical satellites in view"),
      key("clock.start_ns", &k.start_ns, "ns", "first time stamp (Unix time)"),
      key("clock.cam_offset_ns", &k.cam_offset_ns, "ns", "camera stamp minus true time"),
      key("clock.gnss_offset_ns", &k.gnss_offset_ns, "ns", "GNSS stamp minus true time"),
      key("output.images", &o.images, "-", "write PNG images"),
      key("output.bag", &o.bag, "-", "write sequence.bag"),
      key("output.bag_compression", &o.bag_compression, "-", "none, lz4 or bz2"),
      key("output.previews", &o.previews, "-", "write preview.png and trajectory.png"),
      key("output.png_compression", &o.png_compression, "-", "PNG compression level 0-9 (0-1: fast Huffman-only)"),
      key("output.threads", &o.threads, "-", "render threads (1 or 2)"),
  };
}

void Scenario::validate() const {
  auto need = [](bool ok, const char* name, const char* what) {
    if (!ok) throw InvalidInput(std::string("scenario key '") + name + "': " + what);
  };
  need(duration_s > 0 && duration_s < 1e6, "duration_s", "must be in (0, 1e6)");
  need(field.row_spacing_m > 0.1, "field.row_spacing_m", "must be > 0.1");
  need(field.row_length_m >= 5, "field.row_length_m", "must be >= 5");
  need(field.rows_margin >= 0, "field.rows_margin", "must be >= 0");
  need(field.plant_spacing_m >= 0.03, "field.plant_spacing_m", "must be >= 0.03");
  need(field.plant_height_min_m > 0 && field.plant_height_max_m >= field.plant_height_min_m,
       "field.plant_height_max_m", "need 0 < min <= max");
  need(field.leaves_per_plant >= 1 && field.leaves_per_plant <= 64, "field.leaves_per_plant",
       "must be in 1..64");
  need(field.edge == "trees" || field.edge == "fence" || field.edge == "none", "field.edge",
       "must be trees, fence or none");
  need(field.headland_m >= 3, "field.headland_m", "must be >= 3 (room for the U-turn)");
  need(light.sun_elevation_deg > 0 && light.sun_elevation_deg <= 90, "light.sun_elevation_deg",
       "must be in (0, 90]");
  need(light.cloud_cover >= 0 && light.cloud_cover <= 1, "light.cloud_cover", "must be in [0, 1]");
  need(camera.width >= 16 && camera.width <= 8192, "camera.width", "must be in 16..8192");
  need(camera.height >= 16 && camera.height <= 8192, "camera.height", "must be in 16..8192");
  need(camera.fx > 0 && camera.fy > 0, "camera.fx", "focal lengths must be > 0");
  need(camera.baseline_m > 0, "camera.baseline_m", "must be > 0");
  need(camera.rate_hz > 0 && camera.rate_hz <= 200, "camera.rate_hz", "must be in (0, 200]");
  need(camera.height_m > 0.1, "camera.height_m", "must be > 0.1");
  need(camera.blur_samples >= 1 && camera.blur_samples <= 16, "camera.blur_samples", "1..16");
  need(camera.noise_sigma >= 0, "camera.noise_sigma", "must be >= 0");
  need(motion.speed_mps > 0.05 && motion.speed_mps < 5, "motion.speed_mps", "must be in (0.05, 5)");
  need(std::abs(motion.speed_variation_mps) < motion.speed_mps, "motion.speed_variation_mps",
       "must be below motion.speed_mps");
  need(motion.turn_speed_mps > 0.05, "motion.turn_speed_mps", "must be > 0.05");
  need(motion.turn_row_skip >= 1, "motion.turn_row_skip", "must be >= 1");
  need(motion.accel_time_s >= 0.5, "motion.accel_time_s", "must be >= 0.5");
  need(motion.standstill_s >= 0 && motion.start_standstill_s >= 0, "motion.standstill_s",
       "must be >= 0");
  need(motion.imu_height_m > 0 && motion.imu_height_m < camera.height_m + 1, "motion.imu_height_m",
       "must be > 0");
  need(motion.roughness_wavelength_m > 0.01, "motion.roughness_wavelength_m", "must be > 0.01");
  need(imu.rate_hz >= 10 && imu.rate_hz <= 2000, "imu.rate_hz", "must be in [10, 2000]");
  need(imu.gyro_noise >= 0 && imu.accel_noise >= 0 && imu.gyro_walk >= 0 && imu.accel_walk >= 0,
       "imu.gyro_noise", "noise densities must be >= 0");
  need(imu.gyro_full_scale_dps > 0 && imu.accel_full_scale_g > 0, "imu.accel_full_scale_g",
       "full scales must be > 0");
  need(imu.jitter_ns >= 0 && imu.jitter_ns < 0.25e9 / imu.rate_hz, "imu.jitter_ns",
       "must be >= 0 and below a quarter sample period");
  need(gnss.rate_hz > 0 && gnss.rate_hz <= 50, "gnss.rate_hz", "must be in (0, 50]");
  need(std::abs(gnss.origin_lat_deg) < 89, "gnss.origin_lat_deg", "must be in (-89, 89)");
  need(std::abs(gnss.origin_lon_deg) <= 180, "gnss.origin_lon_deg", "must be in [-180, 180]");
  need(gnss.sigma_m >= 0 && gnss.rtk_sigma_m >= 0, "gnss.sigma_m", "must be >= 0");
  need(gnss.bias_tau_s > 0, "gnss.bias_tau_s", "must be > 0");
  need(gnss.outlier_probability >= 0 && gnss.outlier_probability <= 1, "gnss.outlier_probability",
       "must be in [0, 1]");
  need(gnss.reported_sigma_scale > 0, "gnss.reported_sigma_scale", "must be > 0");
  need(gnss.satellites >= 4 && gnss.satellites <= 40, "gnss.satellites", "must be in 4..40");
  need(clock.start_ns >= 0, "clock.start_ns", "must be >= 0");
  need(output.bag_compression == "none" || output.bag_compression == "lz4" ||
           output.bag_compression == "bz2",
       "output.bag_compression", "must be none, lz4 or bz2");
  need(output.png_compression >= 0 && output.png_compression <= 9, "output.png_compression", "0..9");
  need(output.threads >= 1 && output.threads <= 2, "output.threads", "must be 1 or 2");
}

Scenario loadScenario(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw InvalidInput("cannot open scenario file '" + path + "'");
  } catch (const YAML::Exception& e) {
    throw InvalidInput("scenario file '" + path + "': " + e.what());
  }
  Scenario s;
  if (root.IsNull()) return s;
  if (!root.IsMap()) throw InvalidInput("scenario file '" + path + "': top level must be a map");
  std::vector<std::pair<std::string, YAML::Node>> entries;
  flatten(root, "", entries);
  auto keys = scenarioKeys(s);
  std::map<std::string, const ScenarioKey*> by_name;
  for (const auto& k : keys) by_name[k.name] = &k;
  for (const auto& [name, node] : entries) {
    const auto it = by_name.find(name);
    if (it == by_name.end())
      throw InvalidInput("scenario file '" + path + "': unknown key '" + name + "'" + where(node) +
                         " (furrow-sim --help lists the keys)");
    assign(*it->second, node, " in '" + path + "'" + where(node));
  }
  s.validate();
  return s;
}

void applyOverride(Scenario& s, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InvalidInput("override '" + assignment + "': expected key=value");
  const std::string name = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  auto keys = scenarioKeys(s);
  for (const auto& k : keys) {
    if (k.name != name) continue;
    YAML::Node v;
    try {
      v = YAML::Load(value);
    } catch (const YAML::Exception& e) {
      throw InvalidInput("scenario key '" + name + "': cannot parse '" + value + "'");
    }
    if (std::holds_alternative<std::string*>(k.target)) v = YAML::Node(value);
    assign(k, v, " (--set)");
    return;
  }
  throw InvalidInput("unknown scenario key '" + name + "' (furrow-sim --help lists the keys)");
}

std::string scenarioHelp() {
  Scenario s;
  std::ostringstream os;
  for (const auto& k : scenarioKeys(s)) {
    std::string line = "  " + k.name;
    line.resize(std::max<std::size_t>(line.size() + 1, 36), ' ');
    std::string unit = "[" + k.unit + "]";
    unit.resize(std::max<std::size_t>(unit.size() + 1, 18), ' ');
    os << line << unit << k.help << " (default: " << valueString(k) << ")\n";
  }
  return os.str();
}

std::string scenarioToYaml(const Scenario& s_in) {
  Scenario s = s_in;
  std::ostringstream os;
  std::string section;
  for (const auto& k : scenarioKeys(s)) {
    const auto dot = k.name.find('.');
    std::string sec = dot == std::string::npos ? "" : k.name.substr(0, dot);
    std::string leaf = dot == std::string::npos ? k.name : k.name.substr(dot + 1);
    if (sec != section) {
      if (!sec.empty()) os << sec << ":\n";
      section = sec;
    }
    std::string v = valueString(k);
    if (std::holds_alternative<std::string*>(k.target)) v = "\"" + v + "\"";
    os << (sec.empty() ? "" : "  ") << leaf << ": " << v << "  # [" << k.unit << "] " << k.help
       << "\n";
  }
  return os.str();
}

}  // namespace furrow::sim
