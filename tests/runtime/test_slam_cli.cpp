// The dataset player (deterministic and real-time pacing, bad streams, progress) and the
// furrow-slam command (argument errors and exit codes; a short run on a generated sequence).
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "furrow/common/error.hpp"
#include "furrow/gnss/enu.hpp"
#include "furrow/sim/generator.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/slam/player.hpp"
#include "slam_sequence.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {

/// A source replaying a list of events.
class ListSource : public slam::SensorSource {
 public:
  explicit ListSource(std::deque<slam::SensorEvent> e, std::int64_t frames = 0) : e_(std::move(e)), frames_(frames) {}
  std::optional<slam::SensorEvent> next() override {
    if (e_.empty()) return std::nullopt;
    slam::SensorEvent x = std::move(e_.front());
    e_.pop_front();
    return x;
  }
  std::int64_t expectedFrames() const override { return frames_; }

 private:
  std::deque<slam::SensorEvent> e_;
  std::int64_t frames_;
};

slam::SensorEvent imuAt(TimeNs t) { return imu::ImuSampled{t, Vec3<double>::Zero(), Vec3<double>(0, 0, 9.81)}; }
slam::SensorEvent pairAt(TimeNs t) {
  return slam::StereoImages{t, cv::Mat(4, 4, CV_8UC1, cv::Scalar(1)), cv::Mat(4, 4, CV_8UC1, cv::Scalar(2))};
}
slam::SensorEvent fixAt(TimeNs t) {
  gnss::Fix f;
  f.t_ns = t;
  return f;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::deque<slam::SensorEvent> pairs(int n, TimeNs period_ns) {
  std::deque<slam::SensorEvent> e;
  for (int i = 0; i < n; ++i) e.push_back(pairAt(1'000'000'000 + i * period_ns));
  return e;
}

}  // namespace

TEST_CASE("player, deterministic: every event in order; bad events logged, counted, skipped", "[player]") {
  std::deque<slam::SensorEvent> ev;
  ev.push_back(slam::SourceProblem{0, "3 images without a partner"});
  ev.push_back(imuAt(100));
  ev.push_back(pairAt(100));
  ev.push_back(imuAt(150));
  ev.push_back(imuAt(140));  // IMU going backwards
  ev.push_back(fixAt(160));
  ev.push_back(pairAt(100));  // the same pair again
  ev.push_back(slam::SourceProblem{200, "cannot read image x.png"});
  ev.push_back(imuAt(210));   // rejected by the sink
  ev.push_back(pairAt(300));
  const fs::path log_path = fs::temp_directory_path() / "furrow_player_test.jsonl";
  std::vector<TimeNs> delivered;
  {
    slam::RunLog log(log_path);
    ListSource src(std::move(ev), 2);
    std::ostringstream out;
    slam::PlayerOptions opt;
    opt.progress = slam::PlayerOptions::Progress::kNever;
    opt.progress_out = &out;
    slam::Player player(
        src,
        [&](const slam::SensorEvent& e) {
          if (slam::eventTime(e) == 210) throw InvalidInput("IMU sample 210: implausible");
          delivered.push_back(slam::eventTime(e));
        },
        opt, &log);
    const slam::PlayerStats s = player.run();
    CHECK(s.events == 10);
    CHECK(s.frames == 2);
    CHECK(s.imu == 2);
    CHECK(s.gnss == 1);
    CHECK(s.out_of_order == 2);
    CHECK(s.source_problems == 2);
    CHECK(s.rejected == 1);
    CHECK(s.frames_dropped == 0);
    CHECK(s.data_s == Approx(200e-9));
    CHECK_FALSE(s.stopped);
    // no bar, one summary line
    const std::string printed = out.str();
    CHECK(printed.find('\r') == std::string::npos);
    CHECK(std::count(printed.begin(), printed.end(), '\n') == 1);
    CHECK_THAT(out.str(), Catch::StartsWith("deterministic: 2 frames") && Catch::Contains("2 out of order") &&
                              Catch::Contains("2 source problems") && Catch::Contains("1 rejected"));
  }
  CHECK(delivered == std::vector<TimeNs>{100, 100, 150, 160, 300});
  const std::string log = readAll(log_path);
  CHECK_THAT(log, Catch::Contains(R"({"event":"source_problem","kind":"unreadable","t_ns":0,"message":"3 images without a partner"})"));
  CHECK_THAT(log, Catch::Contains(R"("kind":"out_of_order","t_ns":140,"message":"IMU sample at t_ns 140 is not after the previous one (150), skipped")"));
  CHECK_THAT(log, Catch::Contains(R"("kind":"out_of_order","t_ns":100,"message":"stereo pair)"));
  CHECK_THAT(log, Catch::Contains(R"("kind":"rejected","t_ns":210)") && Catch::Contains("implausible"));
  CHECK_THAT(log, Catch::Contains(R"({"event":"player","mode":"deterministic","frames":2,"frames_dropped":0,"imu":2,"gnss":1,"out_of_order":2,"source_problems":2,"rejected":1,"stopped":false})"));
}

TEST_CASE("player: the progress bar when forced", "[player]") {
  ListSource src(pairs(5, 1'000'000), 5);
  std::ostringstream out;
  slam::PlayerOptions opt;
  opt.progress = slam::PlayerOptions::Progress::kAlways;
  opt.progress_out = &out;
  slam::Player(src, [](const slam::SensorEvent&) {}, opt).run();
  const std::string s = out.str();
  CHECK_THAT(s, Catch::Contains("\r[##############################] 5/5 frames") && Catch::Contains("frames/s") &&
                    Catch::Contains("left"));
  CHECK_THAT(s, Catch::EndsWith("0 rejected\n"));
  // auto mode on another stream than stderr: no bar
  ListSource src2(pairs(5, 1'000'000), 5);
  std::ostringstream out2;
  opt.progress = slam::PlayerOptions::Progress::kAuto;
  opt.progress_out = &out2;
  slam::Player(src2, [](const slam::SensorEvent&) {}, opt).run();
  CHECK(out2.str().find('\r') == std::string::npos);
}

TEST_CASE("player, real time: paced by the stamps, frames dropped when behind", "[player]") {
  using namespace std::chrono;
  std::ostringstream out;
  slam::PlayerOptions opt;
  opt.realtime = true;
  opt.frame_period_ns = 10'000'000;  // 100 Hz
  opt.progress = slam::PlayerOptions::Progress::kNever;
  opt.progress_out = &out;
  SECTION("a fast sink: nothing dropped, the playback takes the data's duration") {
    ListSource src(pairs(21, 10'000'000));
    const auto w0 = steady_clock::now();
    const slam::PlayerStats s = slam::Player(src, [](const slam::SensorEvent&) {}, opt).run();
    const double wall = duration<double>(steady_clock::now() - w0).count();
    CHECK(wall >= 0.2);
    CHECK(s.frames_dropped == 0);
    CHECK(s.frames == 21);
    CHECK(s.data_s == Approx(0.2));
  }
  SECTION("speed 4: a quarter of the time") {
    opt.speed = 4.0;
    ListSource src(pairs(21, 10'000'000));
    const slam::PlayerStats s = slam::Player(src, [](const slam::SensorEvent&) {}, opt).run();
    CHECK(s.wall_s >= 0.05);
    CHECK(s.frames == 21);
  }
  SECTION("a slow sink (40 ms a frame at 100 Hz): most frames are dropped and logged") {
    const fs::path log_path = fs::temp_directory_path() / "furrow_player_rt.jsonl";
    int calls = 0;
    slam::PlayerStats s;
    {
      slam::RunLog log(log_path);
      ListSource src(pairs(40, 10'000'000));
      s = slam::Player(
              src,
              [&](const slam::SensorEvent&) {
                ++calls;
                std::this_thread::sleep_for(milliseconds(40));
              },
              opt, &log)
              .run();
    }
    CHECK(s.frames + s.frames_dropped == 40);
    CHECK(s.frames == calls);
    CHECK(s.frames_dropped >= 20);
    CHECK(s.frames >= 2);
    CHECK_THAT(readAll(log_path), Catch::Contains(R"({"event":"frame_dropped","t_ns":)"));
    CHECK_THAT(out.str(), Catch::StartsWith("real-time: ") && Catch::Contains(std::to_string(s.frames_dropped) + " dropped"));
  }
}

TEST_CASE("player: bad options and the stop flag", "[player]") {
  ListSource src(pairs(3, 1'000'000));
  auto sink = [](const slam::SensorEvent&) {};
  slam::PlayerOptions opt;
  opt.speed = 0;
  CHECK_THROWS_AS(slam::Player(src, sink, opt), InvalidInput);
  opt.speed = 1;
  opt.realtime = true;
  CHECK_THROWS_WITH(slam::Player(src, sink, opt), Catch::Contains("frame period"));
  CHECK_THROWS_AS(slam::Player(src, slam::Player::Sink{}, slam::PlayerOptions{}), InvalidInput);
  std::atomic<bool> stop{true};
  std::ostringstream out;
  slam::PlayerOptions o2;
  o2.stop = &stop;
  o2.progress_out = &out;
  const auto s = slam::Player(src, sink, o2).run();
  CHECK(s.stopped);
  CHECK(s.events == 0);
  CHECK_THAT(out.str(), Catch::Contains("stopped"));
}

// ---- the furrow-slam command ------------------------------------------------------------------

namespace {

/// furrow-slam next to this test in the build tree (FURROW_SLAM_EXE overrides).
fs::path slamExe() {
  if (const char* e = std::getenv("FURROW_SLAM_EXE")) return e;
  return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "runtime/slam/furrow-slam";
}

struct Result {
  int code = -1;
  std::string out, err;
};

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

Result runSlam(const std::vector<std::string>& args) {
  const fs::path exe = slamExe();
  REQUIRE(fs::exists(exe));  // build the furrow-slam target first
  const fs::path tmp = fs::temp_directory_path() / ("furrow_slam_cli_run_" + std::to_string(::getpid()));
  std::string cmd = quote(exe.string());
  for (const auto& a : args) {
    cmd += ' ';
    cmd += quote(a);
  }
  cmd += " > " + quote(tmp.string() + ".out") + " 2> " + quote(tmp.string() + ".err");
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = readAll(tmp.string() + ".out");
  r.err = readAll(tmp.string() + ".err");
  return r;
}

const fs::path kEuroc = fs::path(FURROW_SHARED_DATA_DIR) / "euroc_v101_micro";
const fs::path kEurocRig = fs::path(FURROW_SOURCE_DIR) / "configs/euroc.yaml";

/// Checks that `r` is a usage error: exit code 2 and one line on stderr containing `what`.
void checkUsage(const Result& r, const std::string& what) {
  INFO("stderr: " << r.err);
  CHECK(r.code == 2);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_THAT(r.err, Catch::StartsWith("furrow-slam: ") && Catch::Contains(what));
}

}  // namespace

TEST_CASE("furrow-slam: help and argument errors", "[slam_cli]") {
  const Result help = runSlam({"--help"});
  CHECK(help.code == 0);
  CHECK_THAT(help.out, Catch::Contains("--euroc DIR") && Catch::Contains("--realtime") && Catch::Contains("exit codes"));
  CHECK_THAT(help.out, Catch::Contains("trajectory_enu.tum") && Catch::Contains("trajectory_lla.csv") &&
                           Catch::Contains("the map before a reset) are left out"));

  const std::string out = (fs::temp_directory_path() / "furrow_slam_cli_out").string();
  const std::string ok_rig = kEurocRig.string(), dir = kEuroc.string();
  checkUsage(runSlam({}), "missing --euroc");
  checkUsage(runSlam({"--euroc", dir}), "missing --out");
  checkUsage(runSlam({"--bogus"}), "unknown argument '--bogus'");
  checkUsage(runSlam({"--euroc"}), "--euroc needs a value");
  checkUsage(runSlam({"--euroc", "/nonexistent/furrow", "--out", out}), "no such folder");
  checkUsage(runSlam({"--euroc", FURROW_SOURCE_DIR, "--out", out}), "no mav0/");
  checkUsage(runSlam({"--euroc", dir, "--out", out}), "missing --config");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", "/nonexistent/rig.yaml"}), "no such file");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--mode", "fast"}), "'fast' is not one of");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--speed", "2"}), "--speed needs --realtime");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--realtime", "--speed", "-1"}), "positive");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--realtime", "--speed", "x2"}), "not a number");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--max-frames", "0"}), "positive integer");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--max-frames", "2.5"}), "positive integer");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--realtime", "--deterministic"}),
             "exclude each other");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--out", out}), "more than once");
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", ok_rig, "--mode", "tight", "--gnss", "/nonexistent/g.csv"}),
             "--gnss /nonexistent/g.csv: no such file");

  // a config with wrong units: the message names the file and the key
  const fs::path bad_rig = fs::temp_directory_path() / "furrow_slam_cli_bad_rig.yaml";
  {
    std::ifstream in(kEurocRig);
    std::ofstream o(bad_rig);
    std::string line;
    while (std::getline(in, line)) o << (line.rfind("Camera.fps:", 0) == 0 ? "Camera.fps: 20000" : line) << "\n";
  }
  checkUsage(runSlam({"--euroc", dir, "--out", out, "--config", bad_rig.string()}), "Camera.fps");

  // --out is a file
  const fs::path file = fs::temp_directory_path() / "furrow_slam_cli_file";
  std::ofstream(file) << "x";
  checkUsage(runSlam({"--euroc", dir, "--out", file.string(), "--config", ok_rig}), "cannot create");
}

namespace {

/// A 6 s sequence of the smoke scenario, generated once per test run.
fs::path smokeSequence() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / "furrow_slam_cli_smoke";
    fs::remove_all(d);
    sim::Scenario sc = sim::loadScenario(std::string(FURROW_SOURCE_DIR "/configs/sim/smoke.yaml"));
    sc.duration_s = 6.0;
    sc.output.bag = false;
    sc.output.previews = false;
    sim::generateSequence(sc, d.string());
    return d;
  }();
  return dir;
}

struct TumRow {
  std::string stamp;
  double v[7];
};

/// Parses a TUM file strictly: comments, then lines of 8 finite numbers with increasing stamps.
std::vector<TumRow> readTum(const fs::path& p) {
  std::ifstream in(p);
  REQUIRE(in);
  std::vector<TumRow> rows;
  std::string line;
  double last_t = -1;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    TumRow r;
    ss >> r.stamp;
    for (double& x : r.v) ss >> x;
    INFO(p.string() << ": " << line);
    REQUIRE_FALSE(ss.fail());
    std::string rest;
    REQUIRE_FALSE(ss >> rest);
    // full-precision stamps: seconds with exactly 9 decimals
    REQUIRE(r.stamp.size() > 10);
    REQUIRE(r.stamp[r.stamp.size() - 10] == '.');
    const double t = std::stod(r.stamp);
    REQUIRE(t > last_t);
    last_t = t;
    for (double x : r.v) REQUIRE(std::isfinite(x));
    REQUIRE(Vec3<double>(r.v[3], r.v[4], r.v[5]).squaredNorm() + r.v[6] * r.v[6] == Approx(1.0).margin(1e-6));
    rows.push_back(r);
  }
  return rows;
}

/// Camera stamps of an ASL folder, as TUM stamp strings.
std::set<std::string> cameraStamps(const fs::path& dir) {
  std::ifstream in(dir / "mav0/cam0/data.csv");
  std::set<std::string> s;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const std::string ns = line.substr(0, line.find(','));
    s.insert(ns.substr(0, ns.size() - 9) + "." + ns.substr(ns.size() - 9));
  }
  return s;
}

}  // namespace

TEST_CASE("furrow-slam on a generated sequence: complete outputs, ATE, deterministic", "[slam_cli]") {
  const fs::path seq = smokeSequence();
  const fs::path o1 = fs::temp_directory_path() / "furrow_slam_cli_o1", o2 = fs::temp_directory_path() / "furrow_slam_cli_o2";
  fs::remove_all(o1);
  fs::remove_all(o2);
  const Result r = runSlam({"--euroc", seq.string(), "--out", o1.string(), "--deterministic"});
  INFO("stdout: " << r.out << "\nstderr: " << r.err);
  REQUIRE(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("ATE (SE(3) alignment): rmse") && Catch::Contains("trajectory.png"));
  CHECK_THAT(r.err, Catch::Contains("deterministic: 91 frames"));

  const auto traj = readTum(o1 / "trajectory.tum");
  const auto stamps = cameraStamps(seq);
  REQUIRE(stamps.size() == 91);
  CHECK(traj.size() >= 45);  // every tracked frame (the first ones may wait for the IMU)
  CHECK(traj.size() <= 91);
  for (const auto& row : traj) CHECK(stamps.count(row.stamp) == 1);
  const auto kfs = readTum(o1 / "keyframes.tum");
  CHECK(kfs.size() >= 2);
  CHECK(kfs.size() <= traj.size());

  // the run log: one flat JSON object per line, the player's and the run's summaries
  std::ifstream log(o1 / "run.jsonl");
  std::string line;
  int lines = 0;
  bool player = false, summary = false;
  while (std::getline(log, line)) {
    ++lines;
    INFO(line);
    REQUIRE(line.size() > 2);
    CHECK(line.front() == '{');
    CHECK(line.back() == '}');
    CHECK(line.find("\"event\":\"") == 1);
    CHECK(line.find(":nan") == std::string::npos);  // a non-finite number written as nan
    CHECK(line.find(":-nan") == std::string::npos);
    player = player || line.rfind("{\"event\":\"player\"", 0) == 0;
    summary = summary || line.rfind("{\"event\":\"summary\"", 0) == 0;
  }
  CHECK(lines >= 3);
  CHECK(player);
  CHECK(summary);

  const std::string ate = readAll(o1 / "ate.json");
  CHECK_THAT(ate, Catch::Contains("\"align\":\"se3\"") && Catch::Contains("\"rmse\":"));
  const double rmse = std::strtod(ate.c_str() + ate.find("\"rmse\":") + 7, nullptr);
  CHECK(std::isfinite(rmse));
  CHECK(rmse >= 0);
  CHECK(fs::file_size(o1 / "trajectory.png") > 1000);
  CHECK(fs::file_size(o1 / "trajectory.svg") > 1000);

  // the same input gives the same trajectory and keyframes, byte for byte
  const Result r2 = runSlam({"--euroc", seq.string(), "--out", o2.string(), "--no-eval"});
  REQUIRE(r2.code == 0);
  CHECK(readAll(o1 / "trajectory.tum") == readAll(o2 / "trajectory.tum"));
  CHECK(readAll(o1 / "keyframes.tum") == readAll(o2 / "keyframes.tum"));
  CHECK_FALSE(fs::exists(o2 / "ate.json"));
  CHECK_THAT(r2.out, !Catch::Contains("ATE"));
}

TEST_CASE("furrow-slam on real EuRoC: rectified on the fly, no NaN, stand-still ATE", "[slam_cli]") {
  const fs::path o = fs::temp_directory_path() / "furrow_slam_cli_euroc";
  fs::remove_all(o);
  const Result r = runSlam({"--euroc", kEuroc.string(), "--config", kEurocRig.string(), "--out", o.string(),
                            "--max-frames", "40"});
  INFO("stdout: " << r.out << "\nstderr: " << r.err);
  REQUIRE(r.code == 0);
  CHECK_THAT(r.err, Catch::Contains("rectifying the input") && Catch::Contains("deterministic: 40 frames") &&
                        Catch::Contains("1 source problems"));  // the 4 unpaired cam1 images
  CHECK_THAT(r.out, Catch::Contains("first-pose alignment"));  // the MAV stands still
  const auto traj = readTum(o / "trajectory.tum");
  CHECK(traj.size() >= 20);
  CHECK(traj.size() <= 40);
  CHECK_THAT(readAll(o / "run.jsonl"), Catch::Contains("\"rectified_input\":false") &&
                                           Catch::Contains("4 image(s) without a partner"));
  CHECK(fs::exists(o / "ate.json"));
}

// ---- geo-referenced outputs ---------------------------------------------------------------------

namespace {

/// "s.nnnnnnnnn" → nanoseconds.
TimeNs stampNs(const std::string& s) {
  const auto dot = s.find('.');
  REQUIRE(dot != std::string::npos);
  return std::stoll(s.substr(0, dot)) * 1'000'000'000LL + std::stoll(s.substr(dot + 1));
}

/// The one {"event":"summary",...} line of a run log.
std::string summaryLine(const fs::path& log) {
  std::ifstream in(log);
  std::string line, found;
  while (std::getline(in, line))
    if (line.rfind("{\"event\":\"summary\"", 0) == 0) found = line;
  REQUIRE_FALSE(found.empty());
  return found;
}

double jsonNumber(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const auto p = json.find(k);
  REQUIRE(p != std::string::npos);
  return std::strtod(json.c_str() + p + k.size(), nullptr);
}

struct LlaRow {
  TimeNs t_ns;
  gnss::Geodetic g;
};

/// Parses trajectory_lla.csv strictly: the header, then "t_ns,lat,lon,h" with ≥ 9 decimals of a degree.
std::vector<LlaRow> readLla(const fs::path& p) {
  std::ifstream in(p);
  REQUIRE(in);
  std::string line;
  REQUIRE(std::getline(in, line));
  CHECK(line == "t_ns,lat_deg,lon_deg,h_m");
  std::vector<LlaRow> rows;
  while (std::getline(in, line)) {
    INFO(p.string() << ": " << line);
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    REQUIRE(f.size() == 4);
    for (int i : {1, 2}) REQUIRE(f[i].size() - f[i].find('.') - 1 >= 9);
    std::size_t used = 0;
    LlaRow r{std::stoll(f[0], &used), {std::stod(f[1]), std::stod(f[2]), std::stod(f[3])}};
    REQUIRE(used == f[0].size());
    REQUIRE(std::isfinite(r.g.lat_deg));
    REQUIRE(std::isfinite(r.g.lon_deg));
    REQUIRE(std::isfinite(r.g.h_m));
    rows.push_back(r);
  }
  return rows;
}

/// The 20 s smoke sequence's rig with the relaxed alignment of the SLAM tests (the field is a few
/// metres wide), as a config file for furrow-slam.
fs::path relaxedRig() {
  const fs::path p = fs::temp_directory_path() / ("furrow_slam_cli_geo_rig_" + std::to_string(::getpid()) + ".yaml");
  std::ifstream in(slamtest::sequence() / "furrow.yaml");
  std::ofstream o(p);
  o << in.rdbuf() << "\nGNSS.align_min_spread_m: 1.5\nGNSS.align_max_yaw_std_deg: 5.0\n";
  REQUIRE(o);
  return p;
}

}  // namespace

TEST_CASE("furrow-slam tight: the geo-referenced trajectory (ENU and WGS84) matches the truth", "[slam_cli][gnss]") {
  const fs::path seq = slamtest::sequence();
  const fs::path o = fs::temp_directory_path() / ("furrow_slam_cli_geo_" + std::to_string(::getpid()));
  fs::remove_all(o);
  const fs::path rig_path = relaxedRig();
  const Result r = runSlam({"--euroc", seq.string(), "--out", o.string(), "--config", rig_path.string(), "--mode",
                            "tight", "--no-eval"});
  fs::remove(rig_path);
  INFO("stdout: " << r.out << "\nstderr: " << r.err);
  REQUIRE(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("geo-referenced: ") && Catch::Contains("trajectory_lla.csv"));

  const std::string summary = summaryLine(o / "run.jsonl");
  INFO(summary);
  CHECK_THAT(summary, Catch::Contains("\"geo_written\":true"));
  CHECK(jsonNumber(summary, "resets") == 0);
  CHECK(jsonNumber(summary, "geo_left_out") == 0);  // one map: every pose is geo-referenced
  CHECK(std::isfinite(jsonNumber(summary, "geo_origin_lat_deg")));

  const auto traj = readTum(o / "trajectory.tum");
  const auto enu = readTum(o / "trajectory_enu.tum");
  const auto lla = readLla(o / "trajectory_lla.csv");
  CHECK(traj.size() >= 290);
  REQUIRE(enu.size() == traj.size());
  REQUIRE(lla.size() == traj.size());
  CHECK(jsonNumber(summary, "geo_poses") == static_cast<double>(traj.size()));
  // the ENU origin, in full precision in the header line
  const std::string text = readAll(o / "trajectory_enu.tum");
  REQUIRE_THAT(text, Catch::StartsWith("# t[s] x y z qx qy qz qw  (body pose T_E_B in ENU, map 0; origin lat_deg "));
  gnss::Geodetic origin;
  REQUIRE(std::sscanf(text.c_str() + text.find("origin lat_deg"), "origin lat_deg %lf lon_deg %lf h_m %lf",
                      &origin.lat_deg, &origin.lon_deg, &origin.h_m) == 3);
  CHECK(origin.lat_deg == Approx(jsonNumber(summary, "geo_origin_lat_deg")).margin(1e-6));

  // the truth: body poses in the generator's ENU frame at its own geodetic origin
  const slam::RigConfig rig = slam::loadRigConfig(seq / "furrow.yaml");
  REQUIRE(rig.gnss_origin_lla.has_value());
  const gnss::LocalEnu truth_enu(gnss::Geodetic{(*rig.gnss_origin_lla)[0], (*rig.gnss_origin_lla)[1], (*rig.gnss_origin_lla)[2]});
  const gnss::LocalEnu slam_enu(origin);
  std::map<TimeNs, Vec3<double>> truth;
  for (const auto& row : readTum(seq / "groundtruth.tum")) truth[stampNs(row.stamp)] = Vec3<double>(row.v[0], row.v[1], row.v[2]);

  double sq_h = 0, max_h = 0, max_v = 0, max_lla_enu = 0;
  for (std::size_t i = 0; i < enu.size(); ++i) {
    INFO("pose " << i << " at " << enu[i].stamp);
    REQUIRE(enu[i].stamp == traj[i].stamp);
    REQUIRE(lla[i].t_ns == stampNs(enu[i].stamp));
    const Vec3<double> p_enu(enu[i].v[0], enu[i].v[1], enu[i].v[2]);
    // the two files are the same positions (ENU through the written origin = WGS84)
    max_lla_enu = std::max(max_lla_enu, (slam_enu.toEnu(lla[i].g) - p_enu).norm());
    const auto t = truth.find(lla[i].t_ns);
    REQUIRE(t != truth.end());
    const Vec3<double> e = truth_enu.toEnu(lla[i].g) - t->second;
    sq_h += e.head<2>().squaredNorm();
    max_h = std::max(max_h, e.head<2>().norm());
    max_v = std::max(max_v, std::abs(e.z()));
  }
  const double rms_h = std::sqrt(sq_h / static_cast<double>(enu.size()));
  INFO("against the truth: horizontal RMS " << rms_h << " m, max " << max_h << " m; vertical max " << max_v
                                            << " m; ENU vs WGS84 files " << max_lla_enu << " m");
  CHECK(max_lla_enu < 1e-3);
  CHECK(rms_h < 0.5);
  CHECK(max_h < 1.0);
  CHECK(max_v < 1.0);
  fs::remove_all(o);
}

TEST_CASE("furrow-slam: no geo-referenced outputs in vi mode or when GNSS never aligns", "[slam_cli][gnss]") {
  const fs::path o = fs::temp_directory_path() / ("furrow_slam_cli_nogeo_" + std::to_string(::getpid()));
  fs::remove_all(o);
  fs::create_directories(o);
  std::ofstream(o / "trajectory_enu.tum") << "# an old run's file\n";  // must not pass for this run's
  const Result vi = runSlam({"--euroc", smokeSequence().string(), "--out", o.string(), "--mode", "vi", "--no-eval"});
  INFO("stdout: " << vi.out << "\nstderr: " << vi.err);
  REQUIRE(vi.code == 0);
  CHECK_FALSE(fs::exists(o / "trajectory_enu.tum"));
  CHECK_FALSE(fs::exists(o / "trajectory_lla.csv"));
  CHECK_THAT(summaryLine(o / "run.jsonl"),
             Catch::Contains("\"geo_written\":false") && Catch::Contains("\"geo_why\":\"vi mode: GNSS ignored\""));
  CHECK_THAT(vi.out, Catch::Contains("geo-referenced outputs not written: vi mode"));

  // the 6 s sequence is too short for the alignment (20 fixes attached, yaw observable)
  const Result t = runSlam({"--euroc", smokeSequence().string(), "--out", o.string(), "--mode", "tight", "--no-eval"});
  INFO("stdout: " << t.out << "\nstderr: " << t.err);
  REQUIRE(t.code == 0);
  CHECK_FALSE(fs::exists(o / "trajectory_enu.tum"));
  CHECK_FALSE(fs::exists(o / "trajectory_lla.csv"));
  CHECK_THAT(summaryLine(o / "run.jsonl"),
             Catch::Contains("\"geo_written\":false") && Catch::Contains("\"geo_why\":\"GNSS never aligned\""));
  CHECK(readTum(o / "trajectory.tum").size() >= 45);
  fs::remove_all(o);
}
