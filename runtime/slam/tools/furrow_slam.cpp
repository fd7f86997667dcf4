// furrow-slam: runs the SLAM on an EuRoC/ASL folder (real EuRoC or furrow-sim output) and writes
// the trajectory, the keyframes, the run log and, when the folder has ground truth, the ATE and
// the trajectory plot (through furrow-eval, in-process). See usage() below.
#include <algorithm>
#include <atomic>
#include <cinttypes>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/eval/cli.hpp"
#include "furrow/eval/trajectory.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/slam/asl_source.hpp"
#include "furrow/slam/config.hpp"
#include "furrow/slam/player.hpp"
#include "furrow/slam/rectifying_source.hpp"
#include "furrow/slam/run_log.hpp"
#include "furrow/slam/system.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {

constexpr int kExitOk = 0, kExitRuntime = 1, kExitUsage = 2;

const char* usage() {
  return R"(furrow-slam: GNSS-stereo-inertial SLAM on an EuRoC/ASL folder (EuRoC, furrow-sim output)

usage:
  furrow-slam --euroc DIR --out OUT [--config C] [options]
  furrow-slam --help

  --euroc DIR        the folder that contains mav0/ (cam0, cam1, imu0)
  --out OUT          output folder (created): trajectory.tum, keyframes.tum, run.jsonl (loose:
                     also trajectory_smoothed.tum); once GNSS
                     is aligned (tight, loose) trajectory_enu.tum and trajectory_lla.csv; with
                     ground truth, ate.json, trajectory.png, trajectory.svg
  --config C         rig configuration (YAML, ORB-SLAM3-style keys); default DIR/furrow.yaml
  --mode M           vi (stereo-inertial, GNSS ignored; default) | loose | tight
  --gnss FILE        GNSS fixes (furrow-sim gnss.csv format); default DIR/gnss.csv if present
  --deterministic    every frame processed, local mapping awaited: same input, same output
                     (default)
  --realtime         events paced by their stamps; frames dropped when processing falls behind
  --speed X          real-time factor of --realtime (default 1)
  --max-frames N     process only the first N stereo pairs
  --no-eval          do not compute the ATE / plot even when there is ground truth
  --progress         show the progress bar even when stderr is not a terminal
  --help             this text

Unrectified rigs (distortion or Stereo.T_c1_c2 in the config) are rectified on the fly.
A folder with a feed.csv (a furrow-run --record recording) is fed in the order that file
gives, the order the live SLAM thread was fed in, instead of merged by time: with
--deterministic the replay of a recording made with furrow-run --deterministic gives the live
run's trajectory (format: runtime/live/include/furrow/live/recorder.hpp).
Ground truth: DIR/groundtruth.tum (furrow-sim), else DIR/mav0/state_groundtruth_estimate0/
data.csv or groundtruth_at_camera_rate.csv (EuRoC); ATE with SE(3) alignment (first-pose
alignment when the ground truth moves less than 0.2 m, where SE(3) is degenerate).

trajectory.tum: one line per tracked frame, "t x y z qx qy qz qw", t in seconds with 9
decimals (exact nanoseconds), the body (IMU) pose T_W_B; written and flushed frame by frame.
In loose mode it is rewritten at the end with the online fused poses: each frame through the
pose graph's T_E_W as it stood at that frame (as VINS-Fusion's global fusion publishes them;
frames before the first alignment take the first T_E_W), in E; trajectory_smoothed.tum has
the pose graph's final smoothing of every frame (offline, uses later fixes).
keyframes.tum: the keyframes as the map holds them at the end (vi, tight: the offline output,
refined by the local BAs that followed each keyframe).

Geo-referenced outputs (tight and loose, written at the end when GNSS was aligned; the reason
they are not is the "geo_why" key of the run.jsonl summary):
  trajectory_enu.tum  the body pose T_E_B in the ENU frame E of the geo-reference (tight: A0 of
                      the paper, T_E_B = T_E_W T_W_B; loose: the fused poses, already in E), same
                      line format and stamps as trajectory.tum; a comment line gives E's origin.
  trajectory_lla.csv  "t_ns,lat_deg,lon_deg,h_m": the body position in WGS84 (10 decimals of a
                      degree, h above the ellipsoid to 0.1 mm).
Only the frames of the newest map that has a geo-reference are written: frames of a map that
was never aligned (e.g. the map before a reset) are left out of both files.

exit codes: 0 ok, 1 runtime failure, 2 bad command line, missing file or bad configuration.
)";
}

/// A bad command line, a missing file or a bad config: exit code 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Options {
  fs::path euroc, out;
  std::optional<fs::path> config, gnss;
  std::string mode = "vi";
  bool realtime = false, deterministic_flag = false;
  std::optional<double> speed;
  std::int64_t max_frames = 0;
  bool no_eval = false, progress = false;
};

double parseNumber(const std::string& opt, const std::string& v) {
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || v.empty() || !std::isfinite(x)) throw UsageError(opt + ": '" + v + "' is not a number");
  return x;
}

Options parseArgs(const std::vector<std::string>& args, bool& help) {
  Options o;
  std::vector<std::string> seen;
  auto once = [&](const std::string& k) {
    for (const auto& s : seen)
      if (s == k) throw UsageError(k + " given more than once");
    seen.push_back(k);
  };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& k = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size() || args[i + 1].rfind("--", 0) == 0) throw UsageError(k + " needs a value");
      return args[++i];
    };
    if (k == "--help" || k == "-h") {
      help = true;
      return o;
    }
    once(k);
    if (k == "--euroc") {
      o.euroc = value();
    } else if (k == "--out") {
      o.out = value();
    } else if (k == "--config") {
      o.config = value();
    } else if (k == "--gnss") {
      o.gnss = value();
    } else if (k == "--mode") {
      o.mode = value();
      if (o.mode != "vi" && o.mode != "loose" && o.mode != "tight")
        throw UsageError("--mode: '" + o.mode + "' is not one of vi, loose, tight");
    } else if (k == "--deterministic") {
      o.deterministic_flag = true;
    } else if (k == "--realtime") {
      o.realtime = true;
    } else if (k == "--speed") {
      o.speed = parseNumber(k, value());
      if (*o.speed <= 0) throw UsageError("--speed must be positive");
    } else if (k == "--max-frames") {
      const std::string v = value();
      const double n = parseNumber(k, v);
      if (n < 1 || n != std::floor(n) || n > 1e15) throw UsageError("--max-frames: '" + v + "' is not a positive integer");
      o.max_frames = static_cast<std::int64_t>(n);
    } else if (k == "--no-eval") {
      o.no_eval = true;
    } else if (k == "--progress") {
      o.progress = true;
    } else {
      throw UsageError("unknown argument '" + k + "' (see furrow-slam --help)");
    }
  }
  if (o.realtime && o.deterministic_flag) throw UsageError("--deterministic and --realtime exclude each other");
  if (o.speed && !o.realtime) throw UsageError("--speed needs --realtime");
  if (o.euroc.empty()) throw UsageError("missing --euroc DIR");
  if (o.out.empty()) throw UsageError("missing --out OUT");
  if (!fs::is_directory(o.euroc)) throw UsageError("--euroc " + o.euroc.string() + ": no such folder");
  if (!fs::is_directory(o.euroc / "mav0"))
    throw UsageError("--euroc " + o.euroc.string() + ": not an EuRoC/ASL folder (no mav0/ inside)");
  if (!o.config) {
    if (!fs::is_regular_file(o.euroc / "furrow.yaml"))
      throw UsageError("missing --config (and " + (o.euroc / "furrow.yaml").string() + " does not exist)");
    o.config = o.euroc / "furrow.yaml";
  }
  if (!fs::is_regular_file(*o.config)) throw UsageError("--config " + o.config->string() + ": no such file");
  if (o.gnss && !fs::is_regular_file(*o.gnss)) throw UsageError("--gnss " + o.gnss->string() + ": no such file");
  return o;
}

/// "s.nnnnnnnnn" from integer nanoseconds (exact, no rounding through a double).
std::string tumStamp(TimeNs t_ns) {
  const bool neg = t_ns < 0;
  const std::uint64_t a = neg ? std::uint64_t(0) - std::uint64_t(t_ns) : std::uint64_t(t_ns);
  char b[40];
  std::snprintf(b, sizeof b, "%s%" PRIu64 ".%09" PRIu64, neg ? "-" : "", a / 1000000000u, a % 1000000000u);
  return b;
}

/// One TUM line of a body pose.
std::string tumLine(const slam::FramePose& f) {
  const auto& T = f.state.T_W_B;
  const auto q = T.so3().quaternion();
  char b[256];
  std::snprintf(b, sizeof b, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", tumStamp(f.t_ns).c_str(), T.translation().x(),
                T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w());
  return b;
}

bool hasPose(const slam::FramePose& f) {
  return f.tracking != slam::TrackingState::kWaitingForImu && f.state.allFinite();
}

/// Writes a TUM file at once; throws furrow::Error when it cannot be written.
std::size_t writeTumFile(const fs::path& path, const std::vector<slam::FramePose>& poses) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw Error("cannot write " + path.string());
  std::size_t n = 0;
  std::fputs("# t[s] x y z qx qy qz qw  (body = IMU pose T_W_B)\n", f);
  for (const auto& p : poses)
    if (hasPose(p)) {
      std::fputs(tumLine(p).c_str(), f);
      ++n;
    }
  const bool ok = std::fflush(f) == 0 && std::ferror(f) == 0;
  std::fclose(f);
  if (!ok) throw Error("write failed: " + path.string());
  return n;
}

/// What became of the geo-referenced outputs.
struct GeoOutputs {
  bool written = false;
  std::string why;           ///< why not written (empty when written)
  std::size_t poses = 0;     ///< lines written to each file
  std::size_t left_out = 0;  ///< frames of other maps (without this geo-reference)
  std::optional<slam::System::GeoReference> geo;
};

/// Writes a text file at once; throws furrow::Error when it cannot be written.
void writeTextFile(const fs::path& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw Error("cannot write " + path.string());
  const bool ok = std::fputs(text.c_str(), f) >= 0 && std::fflush(f) == 0 && std::ferror(f) == 0;
  std::fclose(f);
  if (!ok) throw Error("write failed: " + path.string());
}

/// trajectory_enu.tum and trajectory_lla.csv from the final trajectory (see usage()). In tight
/// mode the poses are in the map's W and are mapped by T_E_W; in loose mode the fused poses of an
/// aligned map are already in E.
GeoOutputs writeGeoOutputs(const fs::path& out_dir, slam::FusionMode mode, const slam::System& slam) {
  GeoOutputs g;
  if (mode == slam::FusionMode::kVi) {
    g.why = "vi mode: GNSS ignored";
    return g;
  }
  g.geo = slam.geoReference();
  if (!g.geo) {
    g.why = "GNSS never aligned";
    return g;
  }
  const slam::System::GeoReference& ref = *g.geo;
  if (!ref.T_E_W.matrix().allFinite() || !std::isfinite(ref.lat_deg) || !std::isfinite(ref.lon_deg) ||
      !std::isfinite(ref.h_m)) {
    g.why = "geo-reference not finite";
    return g;
  }
  const gnss::LocalEnu enu(gnss::Geodetic{ref.lat_deg, ref.lon_deg, ref.h_m});
  char b[160];
  std::snprintf(b, sizeof b,
                "# t[s] x y z qx qy qz qw  (body pose T_E_B in ENU, map %d; origin lat_deg %.10f lon_deg %.10f h_m %.4f)\n",
                ref.map_id, ref.lat_deg, ref.lon_deg, ref.h_m);
  std::string tum = b, lla = "t_ns,lat_deg,lon_deg,h_m\n";
  for (slam::FramePose p : slam.trajectory()) {
    if (!hasPose(p)) continue;
    if (p.map_id != ref.map_id) {
      ++g.left_out;
      continue;
    }
    if (mode == slam::FusionMode::kTight) p.state.T_W_B = ref.T_E_W * p.state.T_W_B;
    const gnss::Geodetic x = enu.toGeodetic(p.state.T_W_B.translation());
    tum += tumLine(p);
    std::snprintf(b, sizeof b, "%" PRId64 ",%.10f,%.10f,%.4f\n", static_cast<std::int64_t>(p.t_ns), x.lat_deg,
                  x.lon_deg, x.h_m);
    lla += b;
    ++g.poses;
  }
  writeTextFile(out_dir / "trajectory_enu.tum", tum);
  writeTextFile(out_dir / "trajectory_lla.csv", lla);
  g.written = true;
  return g;
}

struct GroundTruth {
  fs::path file;
  std::string format;  ///< furrow-eval --ref-format
};

std::optional<GroundTruth> findGroundTruth(const fs::path& dir) {
  if (fs::is_regular_file(dir / "groundtruth.tum")) return GroundTruth{dir / "groundtruth.tum", "tum"};
  const fs::path gt = dir / "mav0/state_groundtruth_estimate0";
  for (const char* name : {"data.csv", "groundtruth_at_camera_rate.csv"})
    if (fs::is_regular_file(gt / name)) return GroundTruth{gt / name, "euroc"};
  return std::nullopt;
}

/// The value of a numeric field of a flat JSON object, or NaN.
double jsonNumber(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const auto p = json.find(k);
  if (p == std::string::npos) return std::nan("");
  return std::strtod(json.c_str() + p + k.size(), nullptr);
}

/// ATE + plot through furrow-eval; returns the exit code of the evaluation. The alignment is
/// SE(3) (Umeyama); when the ground truth over the estimate's span or the estimate hardly moves
/// (largest distance from the first position under kMinExtentM, e.g. EuRoC's stand-still excerpt) an
/// SE(3) fit is degenerate and the first poses are aligned instead (`origin`), as printed.
int evaluate(const GroundTruth& gt, const fs::path& traj, const fs::path& out_dir, const std::string& label,
             slam::RunLog& log) {
  constexpr double kMinExtentM = 0.2;
  const eval::Trajectory ref = eval::readTrajectory(gt.file.string(), eval::parseFormat(gt.format));
  const eval::Trajectory est = eval::readTrajectory(traj.string(), eval::Format::kTum);
  std::vector<std::size_t> span;
  for (std::size_t i = 0; i < ref.t_s.size(); ++i)
    if (!est.empty() && ref.t_s[i] >= est.t_s.front() && ref.t_s[i] <= est.t_s.back()) span.push_back(i);
  const eval::Trajectory covered = ref.subset(span);
  const double dist_m = covered.pathLength();
  auto extent = [](const eval::Trajectory& t) {
    double e = 0;
    for (const auto& T : t.poses) e = std::max(e, (T.block<3, 1>(0, 3) - t.poses.front().block<3, 1>(0, 3)).norm());
    return e;
  };
  const double extent_m = covered.empty() ? 0.0 : std::min(extent(covered), extent(est));
  const std::string align = extent_m >= kMinExtentM ? "se3" : "origin";
  if (align != "se3")
    std::cout << "the trajectories span " << extent_m << " m only: first-pose (origin) alignment instead of SE(3)\n";

  std::ostringstream out, err;
  const std::vector<std::string> ape = {"ape",        "--ref", gt.file.string(), "--ref-format", gt.format, "--est",
                                        traj.string(), "--est-format", "tum", "--align", align, "--json"};
  if (eval::runCli(ape, out, err) != eval::kExitOk) {
    std::cerr << "furrow-slam: ATE failed: " << err.str();
    return kExitRuntime;
  }
  if (!err.str().empty()) std::cerr << "furrow-slam: furrow-eval: " << err.str();
  const std::string json = out.str();
  {
    std::ofstream f(out_dir / "ate.json");
    f << json;
    if (!f) throw Error("cannot write " + (out_dir / "ate.json").string());
  }
  const double rmse = jsonNumber(json, "rmse");
  const auto pairs = static_cast<std::int64_t>(jsonNumber(json, "pairs"));

  std::ostringstream pout, perr;
  const std::string prefix = (out_dir / "trajectory").string();
  const std::string title = label + " vs ground truth (" + gt.file.filename().string() + ")";
  const std::vector<std::string> plot = {"plot",  "--ref",   gt.file.string(), "--ref-format", gt.format, "--est",
                                         traj.string(), "--est-format", "tum", "--align", align, "--label", label,
                                         "--out", prefix, "--title", title};
  if (eval::runCli(plot, pout, perr) != eval::kExitOk) {
    std::cerr << "furrow-slam: trajectory plot failed: " << perr.str();
    return kExitRuntime;
  }
  char b[256];
  const char* how = align == "se3" ? "SE(3) alignment" : "first-pose alignment";
  if (dist_m >= kMinExtentM)
    std::snprintf(b, sizeof b, "ATE (%s): rmse %.4f m over %" PRId64 " poses, %.2f %% of the %.1f m travelled", how,
                  rmse, pairs, 100.0 * rmse / dist_m, dist_m);
  else
    std::snprintf(b, sizeof b, "ATE (%s): rmse %.4f m over %" PRId64 " poses", how, rmse, pairs);
  std::cout << b << "\n"
            << "ground truth: " << gt.file.string() << "\n"
            << "plot: " << prefix << ".png (" << prefix << ".svg), " << (out_dir / "ate.json").string() << "\n";
  log.write(slam::JsonLine("ate").add("rmse_m", rmse).add("pairs", pairs).add("align", align).add("distance_m", dist_m));
  return kExitOk;
}

std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop.store(true); }

int run(const Options& o) {
  // ---- setup: every failure here is bad input (exit 2) --------------------------------------
  slam::RigConfig rig;
  slam::FusionMode mode{};
  std::unique_ptr<slam::SensorSource> source;
  slam::RigConfig slam_rig;
  std::string feed_file;  // the feed.csv followed, if any
  try {
    rig = slam::loadRigConfig(*o.config);
    mode = slam::parseFusionMode(o.mode);
    slam::AslSourceOptions so;
    so.max_frames = o.max_frames;
    so.gnss_file = o.gnss;
    so.disable_gnss = mode == slam::FusionMode::kVi;
    if (mode == slam::FusionMode::kVi && o.gnss) std::cerr << "furrow-slam: note: --mode vi ignores --gnss\n";
    auto asl = std::make_unique<slam::AslSource>(o.euroc, so);
    if (asl->expectedFrames() == 0) throw InvalidInput(o.euroc.string() + ": no stereo pair");
    if (asl->feedFile()) feed_file = asl->feedFile()->string();
    if (rig.rectified()) {
      slam_rig = rig;
      source = std::move(asl);
    } else {
      auto rect = std::make_unique<slam::RectifyingSource>(std::move(asl), rig);
      slam_rig = rect->rectification().rectifiedRig();
      source = std::move(rect);
    }
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec || !fs::is_directory(o.out)) throw UsageError("--out " + o.out.string() + ": cannot create the folder");

  // ---- the run ------------------------------------------------------------------------------
  const fs::path traj_path = o.out / "trajectory.tum", kf_path = o.out / "keyframes.tum";
  // Geo-referenced outputs of an earlier run in the same folder would pass for this run's.
  for (const char* name : {"trajectory_enu.tum", "trajectory_lla.csv"}) {
    fs::remove(o.out / name, ec);
    if (ec) throw UsageError("--out " + o.out.string() + ": cannot remove the old " + name);
  }
  std::FILE* traj = std::fopen(traj_path.c_str(), "w");
  if (!traj) throw UsageError("cannot write " + traj_path.string());
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> traj_guard(traj, &std::fclose);
  std::fputs("# t[s] x y z qx qy qz qw  (body = IMU pose T_W_B)\n", traj);

  slam::RunLog log(o.out / "run.jsonl");
  log.write(slam::JsonLine("run")
                .add("dataset", o.euroc.string())
                .add("config", o.config->string())
                .add("mode", o.mode)
                .add("pacing", o.realtime ? "realtime" : "deterministic")
                .add("speed", o.speed.value_or(1.0))
                .add("max_frames", o.max_frames)
                .add("feed", feed_file)
                .add("rectified_input", rig.rectified())
                .add("fx_px", slam_rig.left.fx)
                .add("baseline_m", slam_rig.baseline_m));
  if (!feed_file.empty()) std::cerr << "furrow-slam: events fed in the order of " << feed_file << "\n";
  if (!rig.rectified())
    std::cerr << "furrow-slam: rectifying the input (rectified f " << slam_rig.left.fx << " px, baseline "
              << slam_rig.baseline_m << " m)\n";

  slam::SystemOptions sopt;
  sopt.mode = mode;
  sopt.deterministic = !o.realtime;
  std::unique_ptr<slam::System> system;
  try {
    system = std::make_unique<slam::System>(slam_rig, sopt, &log);
  } catch (const InvalidInput& e) {
    throw UsageError(e.what());  // a rig the SLAM cannot use is a configuration error
  }
  slam::System& slam = *system;
  std::int64_t written = 0, skipped_nan = 0;
  slam.on_frame = [&](const slam::FramePose& f) {
    if (f.tracking == slam::TrackingState::kWaitingForImu) return;
    if (!f.state.allFinite()) {
      ++skipped_nan;
      log.write(slam::JsonLine("nan_pose").add("t_ns", f.t_ns));
      return;
    }
    const std::string line = tumLine(f);
    if (std::fputs(line.c_str(), traj) < 0 || std::fflush(traj) != 0) throw Error("write failed: " + traj_path.string());
    ++written;
  };

  slam::PlayerOptions popt;
  popt.realtime = o.realtime;
  popt.speed = o.speed.value_or(1.0);
  popt.frame_period_ns = rig.fps > 0 ? static_cast<TimeNs>(1e9 / rig.fps) : 0;
  popt.progress = o.progress ? slam::PlayerOptions::Progress::kAlways : slam::PlayerOptions::Progress::kAuto;
  popt.stop = &g_stop;
  slam::Player player(*source, slam, popt, &log);
  const slam::PlayerStats ps = player.run();
  slam.finish();

  if (mode == slam::FusionMode::kLoose) {
    traj_guard.reset();
    written = static_cast<std::int64_t>(writeTumFile(traj_path, slam.trajectory()));
  } else {
    if (std::fflush(traj) != 0) throw Error("write failed: " + traj_path.string());
    traj_guard.reset();
  }
  const std::size_t n_kf = writeTumFile(kf_path, slam.keyframes());
  // Loose: the pose graph's final smoothing of every frame (offline; trajectory.tum is online).
  std::int64_t smoothed = -1;
  if (mode == slam::FusionMode::kLoose)
    smoothed = static_cast<std::int64_t>(writeTumFile(o.out / "trajectory_smoothed.tum", slam.smoothedTrajectory()));
  const GeoOutputs geo = writeGeoOutputs(o.out, mode, slam);
  const slam::System::Stats st = slam.stats();
  slam::JsonLine summary("summary");
  summary.add("poses_written", written).add("nan_poses", skipped_nan).add("frames_dropped", ps.frames_dropped);
  slam::addSummary(summary, st).add("geo_written", geo.written);
  if (smoothed >= 0) summary.add("smoothed_poses", smoothed);
  if (geo.written)
    summary.add("geo_poses", geo.poses)
        .add("geo_left_out", geo.left_out)
        .add("geo_map_id", geo.geo->map_id)
        .add("geo_origin_lat_deg", geo.geo->lat_deg)
        .add("geo_origin_lon_deg", geo.geo->lon_deg)
        .add("geo_origin_h_m", geo.geo->h_m);
  else
    summary.add("geo_why", geo.why);
  log.write(summary);
  std::cout << "furrow-slam: " << written << " poses -> " << traj_path.string() << ", " << n_kf << " keyframes -> "
            << kf_path.string() << ", log " << (o.out / "run.jsonl").string() << "\n"
            << slam::summaryText(st, mode) << "\n";
  if (geo.written) {
    char b[200];
    std::snprintf(b, sizeof b, "ENU origin lat %.9f deg, lon %.9f deg, h %.3f m", geo.geo->lat_deg, geo.geo->lon_deg,
                  geo.geo->h_m);
    std::cout << "geo-referenced: " << geo.poses << " poses -> " << (o.out / "trajectory_enu.tum").string() << ", "
              << (o.out / "trajectory_lla.csv").string() << " (" << b << ")";
    if (geo.left_out > 0) std::cout << "; " << geo.left_out << " frames of maps without this geo-reference left out";
    std::cout << "\n";
  } else {
    std::cout << "geo-referenced outputs not written: " << geo.why << "\n";
  }
  std::cout << std::flush;
  if (skipped_nan > 0) std::cerr << "furrow-slam: " << skipped_nan << " non-finite poses were not written\n";
  if (ps.stopped) std::cerr << "furrow-slam: interrupted; outputs hold the frames processed so far\n";

  if (o.no_eval) return kExitOk;
  const auto gt = findGroundTruth(o.euroc);
  if (!gt) {
    std::cout << "no ground truth in " << o.euroc.string() << ": ATE not computed\n";
    return kExitOk;
  }
  if (written == 0) {
    std::cerr << "furrow-slam: no pose was estimated; ATE not computed\n";
    return kExitRuntime;
  }
  return evaluate(*gt, traj_path, o.out, "furrow-slam " + o.mode, log);
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  Options o;
  try {
    bool help = false;
    o = parseArgs(args, help);
    if (help) {
      std::cout << usage();
      return kExitOk;
    }
  } catch (const UsageError& e) {
    std::cerr << "furrow-slam: " << e.what() << "\n";
    return kExitUsage;
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  try {
    return run(o);
  } catch (const UsageError& e) {
    std::cerr << "furrow-slam: " << e.what() << "\n";
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "furrow-slam: error: " << e.what() << "\n";
    return kExitRuntime;
  }
}
