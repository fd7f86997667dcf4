// furrow-sim: generates an arable-field stereo-inertial-GNSS sequence from a scenario.
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/sim/generator.hpp"
#include "furrow/sim/scenario.hpp"

namespace {

void usage(std::ostream& os) {
  os << "usage: furrow-sim --scenario configs/sim/NAME.yaml [--seed N] [--duration S]\n"
        "                  [--set key=value]... --out DIR\n"
        "Generates a GNSS-stereo-inertial sequence of a soybean field (EuRoC/ASL layout, GNSS CSV\n"
        "and NMEA, ground truth, ROS1 bag, SLAM config, preview images) into DIR.\n\n"
        "options:\n"
        "  --scenario FILE   scenario YAML (nested keys as below); omitted: all defaults\n"
        "  --seed N          random seed (overrides the scenario's `seed`)\n"
        "  --duration S      duration in seconds (overrides `duration_s`)\n"
        "  --set key=value   overrides one scenario key (repeatable), e.g. --set gnss.sigma_m=1.0\n"
        "  --out DIR         output folder (created)\n"
        "  --quiet           no progress output\n"
        "  --help            this text\n\n"
        "scenario keys [unit] (default):\n"
     << furrow::sim::scenarioHelp();
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_path, out_dir;
  std::vector<std::string> sets;
  bool quiet = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw furrow::InvalidInput("option " + a + " needs a value");
        return argv[++i];
      };
      if (a == "--help" || a == "-h") {
        usage(std::cout);
        return 0;
      } else if (a == "--scenario") {
        scenario_path = value();
      } else if (a == "--out") {
        out_dir = value();
      } else if (a == "--seed") {
        sets.push_back("seed=" + value());
      } else if (a == "--duration") {
        sets.push_back("duration_s=" + value());
      } else if (a == "--set") {
        sets.push_back(value());
      } else if (a == "--quiet") {
        quiet = true;
      } else {
        throw furrow::InvalidInput("unknown option '" + a + "' (see --help)");
      }
    }
    if (out_dir.empty()) throw furrow::InvalidInput("--out DIR is required (see --help)");
    furrow::sim::Scenario sc = scenario_path.empty() ? furrow::sim::Scenario{} : furrow::sim::loadScenario(scenario_path);
    for (const auto& s : sets) furrow::sim::applyOverride(sc, s);
    sc.validate();
    const auto rep = furrow::sim::generateSequence(sc, out_dir, quiet ? nullptr : &std::cerr);
    if (!quiet)
      std::cerr << "furrow-sim: wrote " << rep.frames << " stereo pairs, " << rep.imu_samples << " IMU samples, "
                << rep.gnss_fixes << " GNSS fixes to " << out_dir << " in " << rep.wall_s << " s (images "
                << rep.render_s << " s, " << rep.frames / std::max(rep.render_s, 1e-9) << " pairs/s)\n";
    return 0;
  } catch (const furrow::Error& e) {
    std::cerr << "furrow-sim: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "furrow-sim: error: " << e.what() << "\n";
    return 1;
  }
}
