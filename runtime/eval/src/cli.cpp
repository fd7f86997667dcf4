// furrow-eval subcommands: ape, rpe, plot, recovery, table, export.
#include "furrow/eval/cli.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <ostream>
#include <set>
#include <stdexcept>

#include "furrow/common/error.hpp"
#include "furrow/eval/export.hpp"
#include "furrow/eval/metrics.hpp"
#include "furrow/eval/plot.hpp"
#include "furrow/eval/table.hpp"
#include "furrow/eval/trajectory.hpp"

namespace furrow::eval {

std::string usage() {
  return R"(furrow-eval: trajectory evaluation for furrow (results comparable with evo)

usage:
  furrow-eval ape --ref FILE --est FILE [options]
  furrow-eval rpe --ref FILE --est FILE --delta N --delta-unit m|frames [options]
  furrow-eval plot --ref FILE --est FILE [--est FILE ...] [--label NAME ...] --out PREFIX [options]
  furrow-eval recovery --ref FILE --est FILE (--outage AT:FOR ... | --gaps FILE.csv) [options]
  furrow-eval table --results FILE.csv [--baseline METHOD] [--digits N]
  furrow-eval export --traj FILE [--traj FILE ...] [--name NAME ...] --anchor LAT,LON,H
                     [--geojson OUT] [--kml OUT] [--format F]
  furrow-eval --help

trajectory options (ape, rpe, plot):
  --ref-format F, --est-format F   tum | kitti | euroc | xyz | auto (default auto: from columns)
                                   tum: t x y z qx qy qz qw; kitti: 3x4 row-major; euroc: CSV
                                   t_ns,px,py,pz,qw,qx,qy,qz,...; xyz: t x y z (position only)
  --ref-times FILE, --est-times FILE   stamps [s] for a kitti file, one per line
  --max-dt S        max stamp difference to associate poses [s] (default 0.01)
  --offset S        added to the estimate's stamps before association [s] (default 0)
  --align A         se3 | sim3 | posyaw | origin | none: how the estimate is aligned onto the
                    reference (Umeyama rigid, with scale, yaw+translation with z up, first pose,
                    nothing). Default: se3 for ape and plot, none for rpe.
  --n-align N       (ape, plot, recovery) align on the first N associated poses only (default all)
  --relation R      trans (metres, default) | rot (degrees; needs orientation in both files)
  --json            print one JSON object: rmse mean median std min max sse, pairs, alignment
  --plot PREFIX     (ape, rpe) also write PREFIX_traj.{svg,png} (top view; ape only) and
                    PREFIX_error.{svg,png} (error over time)
  --plane P         auto | xy | xz | yz: the plane of top views (default auto: drops the axis
                    of least extent of the reference)
  --title T         plot title
  --save-aligned FILE  (ape) write the aligned estimate in TUM format

rpe options:
  --delta N         pair spacing; with --delta-unit m the path length along the estimate, as evo
  --delta-unit U    m | frames (default frames)
  --all-pairs       (frames) every pose i with i+N, instead of consecutive blocks

recovery: how the APE returns after each outage (e.g. of GNSS fixes), from the per-pose error
  of a whole-run alignment (--align, default se3): level = mean error over the --before S
  (default 10) before the outage; recovered at the first pose after it from which the error
  stays <= (1 + --rel) * level + --abs (defaults 0.25, 0.02 m) for --hold S (default 5);
  prints level, bound, error at the outage's end, peak and recovery time per outage.
  --outage AT:FOR   an outage from AT s after the reference's first stamp, FOR s long (repeatable)
  --gaps FILE       the outages are the gaps longer than --min-gap S (default 5) between the
                    stamps of FILE: CSV, first column t [ns] (furrow's gnss.csv); a gap with no
                    pose before or after it is reported as skipped
  --json            one JSON object with "outages": [{from_s, for_s, level_m, bound_m,
                    end_error_m, peak_m, recovered, recovery_s, skipped}] (from_s relative
                    as AT; null where a figure does not exist)

table: input CSV lines "method,sequence,ate_m" (one run each; lost/fail/nan for a failed run);
  prints mean (std) per method and sequence as Markdown, best in bold, and the relative change
  of each method against --baseline.

export: trajectories given in a local ENU frame (x east, y north, z up [m]) anchored at
  --anchor lat,lon,h [deg,deg,m, WGS84 ellipsoidal]; writes GeoJSON and/or KML.

exit codes: 0 ok, 1 bad data (message names the file and line), 2 bad command line.
)";
}

namespace {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Options of one subcommand: repeated options accumulate, flags have no value.
class Args {
 public:
  Args(const std::vector<std::string>& a, std::size_t first, const std::set<std::string>& valued,
       const std::set<std::string>& flags) {
    for (std::size_t i = first; i < a.size(); ++i) {
      const std::string& k = a[i];
      if (flags.count(k)) {
        flags_.insert(k);
      } else if (valued.count(k)) {
        if (i + 1 >= a.size()) throw UsageError(k + " needs a value");
        values_[k].push_back(a[++i]);
      } else {
        throw UsageError("unknown option '" + k + "' (see furrow-eval --help)");
      }
    }
  }
  bool flag(const std::string& k) const { return flags_.count(k) > 0; }
  std::optional<std::string> get(const std::string& k) const {
    const auto it = values_.find(k);
    if (it == values_.end()) return std::nullopt;
    if (it->second.size() > 1) throw UsageError(k + " given more than once");
    return it->second.front();
  }
  std::string require(const std::string& k) const {
    auto v = get(k);
    if (!v) throw UsageError("missing " + k);
    return *v;
  }
  std::vector<std::string> all(const std::string& k) const {
    const auto it = values_.find(k);
    return it == values_.end() ? std::vector<std::string>{} : it->second;
  }
  double number(const std::string& k, double def) const {
    const auto v = get(k);
    if (!v) return def;
    char* end = nullptr;
    const double x = std::strtod(v->c_str(), &end);
    if (end == v->c_str() || *end != '\0' || !std::isfinite(x)) throw UsageError(k + ": '" + *v + "' is not a number");
    return x;
  }

 private:
  std::map<std::string, std::vector<std::string>> values_;
  std::set<std::string> flags_;
};

const std::set<std::string> kTrajOpts{"--ref", "--est", "--ref-format", "--est-format", "--ref-times", "--est-times",
                                      "--max-dt", "--offset", "--align", "--relation", "--plot", "--plane",
                                      "--title"};

Trajectory loadRef(const Args& a) {
  return readTrajectory(a.require("--ref"), parseFormat(a.get("--ref-format").value_or("auto")), a.get("--ref-times"));
}
Trajectory loadEst(const Args& a, const std::string& path) {
  return readTrajectory(path, parseFormat(a.get("--est-format").value_or("auto")), a.get("--est-times"));
}

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

void printStats(std::ostream& out, const std::string& title, const ErrorStats& s) {
  out << title << '\n';
  char b[96];
  const std::pair<const char*, double> rows[] = {{"max", s.max},   {"mean", s.mean}, {"median", s.median},
                                                 {"min", s.min},   {"rmse", s.rmse}, {"sse", s.sse},
                                                 {"std", s.std}};
  for (const auto& [k, v] : rows) {
    std::snprintf(b, sizeof b, "%10s  %.6f\n", k, v);
    out << b;
  }
  std::snprintf(b, sizeof b, "%10s  %zu\n", "pairs", s.n);
  out << b;
}

std::string statsJson(const char* metric, const ErrorStats& s, const AlignInfo& al, Relation rel,
                      const std::string& extra) {
  std::string j = "{\"metric\":\"" + std::string(metric) + "\",\"relation\":\"" + toString(rel) + "\"";
  j += ",\"rmse\":" + num(s.rmse) + ",\"mean\":" + num(s.mean) + ",\"median\":" + num(s.median) +
       ",\"std\":" + num(s.std) + ",\"min\":" + num(s.min) + ",\"max\":" + num(s.max) + ",\"sse\":" + num(s.sse) +
       ",\"pairs\":" + std::to_string(s.n);
  j += ",\"align\":\"" + std::string(toString(al.mode)) + "\",\"align_scale\":" + num(al.scale) +
       ",\"align_rms_m\":" + num(al.rms_m) + ",\"align_pairs\":" + std::to_string(al.n_used);
  return j + extra + "}";
}

std::string alignTitle(const AlignInfo& a) {
  switch (a.mode) {
    case AlignMode::kSe3: return "SE(3) Umeyama alignment";
    case AlignMode::kSim3: return "Sim(3) Umeyama alignment, scale " + num(a.scale);
    case AlignMode::kPosYaw: return "position+yaw (4-DoF) alignment";
    case AlignMode::kOrigin: return "first-pose alignment";
    case AlignMode::kNone: return "no alignment";
  }
  return "";
}

/// The APE options of ape and recovery (--align default se3).
ApeOptions apeOptions(const Args& a) {
  ApeOptions opt;
  opt.align = parseAlignMode(a.get("--align").value_or("se3"));
  opt.relation = parseRelation(a.get("--relation").value_or("trans"));
  opt.max_dt_s = a.number("--max-dt", 0.01);
  opt.offset_s = a.number("--offset", 0.0);
  const double n_align = a.number("--n-align", 0);
  if (n_align < 0 || n_align != std::floor(n_align)) throw UsageError("--n-align must be a non-negative integer");
  opt.n_align = std::size_t(n_align);
  return opt;
}

int cmdApe(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  auto valued = kTrajOpts;
  valued.insert({"--n-align", "--save-aligned"});
  const Args a(args, 1, valued, {"--json"});
  const ApeOptions opt = apeOptions(a);
  const std::string est_path = a.require("--est");
  const Trajectory ref = loadRef(a);
  const Trajectory est = loadEst(a, est_path);
  const ApeResult r = computeApe(ref, est, opt);
  if (r.ref.size() < std::min(ref.size(), est.size()) / 2)
    err << "warning: only " << r.ref.size() << " of " << std::min(ref.size(), est.size())
        << " poses associated (check --max-dt / --offset)\n";
  const std::string unit = opt.relation == Relation::kTranslation ? "m" : "deg";
  if (const auto p = a.get("--plot")) {
    PlotStyle st;
    st.title = a.get("--title").value_or("APE, " + alignTitle(r.align));
    plotTopView(toSeries(r.ref, "reference"), {toSeries(r.est, "estimate (aligned)")},
                parsePlane(a.get("--plane").value_or("auto")), st, *p + "_traj");
    plotErrorOverTime(r.t_s, r.error, r.stats, unit, st, *p + "_error", r.ref.has_stamps ? "t [s]" : "frame");
  }
  if (const auto s = a.get("--save-aligned")) writeTum(*s, r.est);
  if (a.flag("--json")) {
    out << statsJson("ape", r.stats, r.align, opt.relation, "") << '\n';
  } else {
    printStats(out, std::string("APE w.r.t. ") + (opt.relation == Relation::kTranslation ? "translation part (m)" : "rotation angle (deg)") +
                        ", " + alignTitle(r.align),
               r.stats);
  }
  return kExitOk;
}

int cmdRpe(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
  auto valued = kTrajOpts;
  valued.insert({"--delta", "--delta-unit"});
  const Args a(args, 1, valued, {"--json", "--all-pairs"});
  RpeOptions opt;
  if (!a.get("--delta")) throw UsageError("missing --delta");
  opt.delta = a.number("--delta", 1.0);
  opt.unit = parseDeltaUnit(a.get("--delta-unit").value_or("frames"));
  opt.relation = parseRelation(a.get("--relation").value_or("trans"));
  opt.align = parseAlignMode(a.get("--align").value_or("none"));
  opt.max_dt_s = a.number("--max-dt", 0.01);
  opt.offset_s = a.number("--offset", 0.0);
  opt.all_pairs = a.flag("--all-pairs");
  const std::string est_path = a.require("--est");
  const Trajectory ref = loadRef(a);
  const Trajectory est = loadEst(a, est_path);
  const RpeResult r = computeRpe(ref, est, opt);
  const std::string unit = opt.relation == Relation::kTranslation ? "m" : "deg";
  const std::string du = opt.unit == DeltaUnit::kMeters ? "m" : "frames";
  if (const auto p = a.get("--plot")) {
    PlotStyle st;
    char b[96];
    std::snprintf(b, sizeof b, "RPE, delta %g %s", opt.delta, du.c_str());
    st.title = a.get("--title").value_or(b);
    plotErrorOverTime(r.t_s, r.error, r.stats, unit, st, *p + "_error", ref.has_stamps ? "t [s]" : "frame");
  }
  if (a.flag("--json")) {
    out << statsJson("rpe", r.stats, r.align, opt.relation,
                     ",\"delta\":" + num(opt.delta) + ",\"delta_unit\":\"" + du + "\"")
        << '\n';
  } else {
    char b[64];
    std::snprintf(b, sizeof b, "%g", opt.delta);
    printStats(out, std::string("RPE w.r.t. ") + (opt.relation == Relation::kTranslation ? "translation part (m)" : "rotation angle (deg)") +
                        " for delta = " + b + " (" + du + "), " + alignTitle(r.align),
               r.stats);
  }
  return kExitOk;
}

int cmdPlot(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
  auto valued = kTrajOpts;
  valued.insert({"--label", "--out", "--n-align"});
  const Args a(args, 1, valued, {});
  const std::string prefix = a.require("--out");
  const auto ests = a.all("--est");
  if (ests.empty()) throw UsageError("missing --est");
  const auto labels = a.all("--label");
  if (!labels.empty() && labels.size() != ests.size()) throw UsageError("give one --label per --est");
  ApeOptions opt;
  opt.align = parseAlignMode(a.get("--align").value_or("se3"));
  opt.max_dt_s = a.number("--max-dt", 0.01);
  opt.offset_s = a.number("--offset", 0.0);
  opt.n_align = std::size_t(std::max(0.0, a.number("--n-align", 0)));
  const Trajectory ref = loadRef(a);
  std::vector<Series> series;
  for (std::size_t i = 0; i < ests.size(); ++i) {
    const ApeResult r = computeApe(ref, loadEst(a, ests[i]), opt);
    char b[64];
    std::snprintf(b, sizeof b, " (ATE %.3g m)", r.stats.rmse);
    series.push_back(toSeries(r.est, (labels.empty() ? ests[i] : labels[i]) + b));
  }
  PlotStyle st;
  st.title = a.get("--title").value_or("");
  for (const auto& f : plotTopView(toSeries(ref, "ground truth"), series, parsePlane(a.get("--plane").value_or("auto")),
                                   st, prefix))
    out << f << '\n';
  return kExitOk;
}

/// First column of a CSV file as stamps [ns] → [s] (lines starting with '#' and blank ones skipped).
std::vector<double> readStampsNs(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InvalidInput(path + ": cannot open file");
  std::vector<double> t;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    char* end = nullptr;
    errno = 0;
    const long long ns = std::strtoll(line.c_str(), &end, 10);
    if (end == line.c_str() || errno != 0 || (*end != ',' && *end != '\0' && *end != '\r'))
      throw InvalidInput(path + ":" + std::to_string(n) + ": first column is not a time stamp [ns]");
    t.push_back(double(ns) * 1e-9);
  }
  if (t.empty()) throw InvalidInput(path + ": no time stamps");
  return t;
}

std::pair<double, double> parseOutage(const std::string& v) {
  const auto c = v.find(':');
  const std::string at_s = c == std::string::npos ? v : v.substr(0, c);
  const std::string len_s = c == std::string::npos ? "" : v.substr(c + 1);
  char* e1 = nullptr;
  char* e2 = nullptr;
  const double at = std::strtod(at_s.c_str(), &e1);
  const double len = std::strtod(len_s.c_str(), &e2);
  if (at_s.empty() || len_s.empty() || *e1 != '\0' || *e2 != '\0' || !std::isfinite(at) || !std::isfinite(len) ||
      !(len > 0))
    throw UsageError("--outage wants AT:FOR [s] with FOR > 0, got '" + v + "'");
  return {at, len};
}

int cmdRecovery(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
  // The trajectory options less the plots'.
  const Args a(args, 1,
               {"--ref", "--est", "--ref-format", "--est-format", "--ref-times", "--est-times", "--max-dt", "--offset",
                "--align", "--relation", "--n-align", "--outage", "--gaps", "--min-gap", "--before", "--hold", "--rel",
                "--abs"},
               {"--json"});
  const ApeOptions opt = apeOptions(a);
  RecoveryOptions ro;
  ro.before_s = a.number("--before", ro.before_s);
  ro.hold_s = a.number("--hold", ro.hold_s);
  ro.rel = a.number("--rel", ro.rel);
  ro.abs_m = a.number("--abs", ro.abs_m);
  if (!(ro.before_s > 0) || !(ro.hold_s > 0)) throw UsageError("--before and --hold must be positive");
  if (ro.rel < 0 || ro.abs_m < 0) throw UsageError("--rel and --abs must not be negative");
  const auto given = a.all("--outage");
  const auto gaps_file = a.get("--gaps");
  if (given.empty() == !gaps_file) throw UsageError("give --outage AT:FOR (repeatable) or --gaps FILE, not both");
  if (!gaps_file && a.get("--min-gap")) throw UsageError("--min-gap goes with --gaps");
  const double min_gap_s = a.number("--min-gap", 5.0);
  if (!(min_gap_s > 0)) throw UsageError("--min-gap must be positive");
  // Found gaps that cannot be measured (at the very start or end) are reported, not fatal.
  ro.skip_unmeasurable = gaps_file.has_value();
  const std::string est_path = a.require("--est");
  const Trajectory ref = loadRef(a);
  const Trajectory est = loadEst(a, est_path);
  if (!ref.has_stamps) throw InvalidInput(ref.source + ": recovery needs time stamps");
  const ApeResult r = computeApe(ref, est, opt);
  const double t0 = ref.t_s.front();
  std::vector<std::pair<double, double>> outages;
  if (gaps_file) {
    outages = findGaps(readStampsNs(*gaps_file), min_gap_s);
  } else {
    for (const auto& v : given) {
      const auto [at, len] = parseOutage(v);
      outages.emplace_back(t0 + at, t0 + at + len);
    }
  }
  const auto rec = computeRecovery(r.t_s, r.error, outages, ro);
  const std::string unit = opt.relation == Relation::kTranslation ? "m" : "deg";
  if (a.flag("--json")) {
    std::string j = "{\"metric\":\"recovery\",\"relation\":\"" + std::string(toString(opt.relation)) +
                    "\",\"align\":\"" + toString(opt.align) + "\",\"ape_rmse\":" + num(r.stats.rmse) +
                    ",\"before_s\":" + num(ro.before_s) + ",\"hold_s\":" + num(ro.hold_s) + ",\"rel\":" + num(ro.rel) +
                    ",\"abs\":" + num(ro.abs_m) + ",\"outages\":[";
    for (std::size_t i = 0; i < rec.size(); ++i) {
      const auto& o = rec[i];
      const auto jn = [](double v) { return std::isfinite(v) ? num(v) : std::string("null"); };
      j += std::string(i ? "," : "") + "{\"from_s\":" + num(o.start_s - t0) + ",\"for_s\":" + num(o.end_s - o.start_s) +
           ",\"level_m\":" + jn(o.level_m) + ",\"bound_m\":" + jn(o.bound_m) + ",\"end_error_m\":" +
           jn(o.end_error_m) + ",\"peak_m\":" + jn(o.peak_m) + ",\"recovered\":" +
           (o.recovery_s ? "true" : "false") + ",\"recovery_s\":" + (o.recovery_s ? num(*o.recovery_s) : "null") +
           ",\"skipped\":" + (o.skipped.empty() ? std::string("null") : "\"" + o.skipped + "\"") + "}";
    }
    out << j << "]}\n";
  } else {
    char b[160];
    std::snprintf(b, sizeof b,
                  "recovery after %zu outage(s), APE %s, %s; bound = %.3g x level + %.3g %s, held %.3g s\n", rec.size(),
                  unit.c_str(), alignTitle(r.align).c_str(), 1.0 + ro.rel, ro.abs_m, unit.c_str(), ro.hold_s);
    out << b;
    std::snprintf(b, sizeof b, "%9s %8s %9s %9s %9s %9s %11s\n", "from_s", "for_s", "level", "bound", "at_end", "peak",
                  "recovery_s");
    out << b;
    for (const auto& o : rec) {
      if (!o.skipped.empty()) {
        std::snprintf(b, sizeof b, "%9.2f %8.2f   skipped: %s\n", o.start_s - t0, o.end_s - o.start_s, o.skipped.c_str());
        out << b;
        continue;
      }
      char rs[32];
      if (o.recovery_s)
        std::snprintf(rs, sizeof rs, "%.2f", *o.recovery_s);
      else
        std::snprintf(rs, sizeof rs, "none");
      std::snprintf(b, sizeof b, "%9.2f %8.2f %9.4f %9.4f %9.4f %9.4f %11s\n", o.start_s - t0, o.end_s - o.start_s,
                    o.level_m, o.bound_m, o.end_error_m, o.peak_m, rs);
      out << b;
    }
  }
  return kExitOk;
}

int cmdTable(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
  const Args a(args, 1, {"--results", "--baseline", "--digits"}, {});
  TableOptions opt;
  opt.baseline = a.get("--baseline");
  const double d = a.number("--digits", 3);
  if (d < 0 || d > 9 || d != std::floor(d)) throw UsageError("--digits must be an integer in [0, 9]");
  opt.digits = int(d);
  out << markdownTable(readRunRecords(a.require("--results")), opt);
  return kExitOk;
}

int cmdExport(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
  const Args a(args, 1, {"--traj", "--name", "--anchor", "--geojson", "--kml", "--format"}, {});
  const auto files = a.all("--traj");
  if (files.empty()) throw UsageError("missing --traj");
  const auto names = a.all("--name");
  if (!names.empty() && names.size() != files.size()) throw UsageError("give one --name per --traj");
  const auto gj = a.get("--geojson"), kml = a.get("--kml");
  if (!gj && !kml) throw UsageError("give --geojson and/or --kml");
  const gnss::LocalEnu enu(parseAnchor(a.require("--anchor")));
  const Format f = parseFormat(a.get("--format").value_or("auto"));
  std::vector<Trajectory> trajs;
  for (const auto& p : files) trajs.push_back(readTrajectory(p, f));
  std::vector<NamedTrajectory> named;
  for (std::size_t i = 0; i < trajs.size(); ++i) named.push_back({names.empty() ? files[i] : names[i], &trajs[i]});
  auto write = [&](const std::string& path, const std::string& text) {
    std::ofstream o(path);
    o << text;
    if (!o) throw Error(path + ": cannot write file");
    out << path << '\n';
  };
  if (gj) write(*gj, toGeoJson(named, enu));
  if (kml) write(*kml, toKml(named, enu));
  return kExitOk;
}

}  // namespace

int runCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  if (args.empty()) {
    err << usage();
    return kExitUsage;
  }
  const std::string& cmd = args[0];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    out << usage();
    return kExitOk;
  }
  try {
    for (const auto& s : args)
      if (s == "--help" || s == "-h") {
        out << usage();
        return kExitOk;
      }
    if (cmd == "ape") return cmdApe(args, out, err);
    if (cmd == "rpe") return cmdRpe(args, out, err);
    if (cmd == "plot") return cmdPlot(args, out, err);
    if (cmd == "recovery") return cmdRecovery(args, out, err);
    if (cmd == "table") return cmdTable(args, out, err);
    if (cmd == "export") return cmdExport(args, out, err);
    throw UsageError("unknown command '" + cmd + "' (ape, rpe, plot, recovery, table, export)");
  } catch (const UsageError& e) {
    err << "furrow-eval: " << e.what() << "\n(see furrow-eval --help)\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    err << "furrow-eval: error: " << e.what() << '\n';
    return kExitDataError;
  }
}

}  // namespace furrow::eval
