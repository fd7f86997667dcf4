// Recording (furrow-run --record, live/recorder.hpp) and replay (furrow-slam on a recording,
// slam::AslSource in feed order): the HIL run of the 20 s smoke sequence in tight,
// deterministic mode, recorded and replayed by furrow-slam --deterministic to the live
// trajectory; the recorder's failures (an unwritable folder, a full queue) and the strict
// feed.csv parser.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/eval/metrics.hpp"
#include "furrow/eval/trajectory.hpp"
#include "furrow/live/live_runtime.hpp"
#include "furrow/live/recorder.hpp"
#include "furrow/live/robot_config.hpp"
#include "furrow/slam/asl_source.hpp"
#include "furrow/slam/gnss_csv.hpp"
#include "slam_sequence.hpp"
#include "read_file.hpp"

namespace fs = std::filesystem;
using namespace furrow;
using Catch::Matchers::Contains;

namespace {

using furrow::test::readFile;

/// The lines of a text file that are not comments ('#') and not empty.
std::vector<std::string> dataLines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') out.push_back(line);
  return out;
}

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("furrow_live_record_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// A grey image of the rig's size with a pattern that depends on `seed`.
cv::Mat pattern(const slam::RigConfig& rig, int seed) {
  cv::Mat m(rig.height, rig.width, CV_8UC1);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) m.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>((r * 7 + c * 13 + seed * 31) & 0xff);
  return m;
}

}  // namespace

TEST_CASE("furrow-run --record --deterministic: furrow-slam replays the recording to the live trajectory",
          "[live][record][hil]") {
  const fs::path base = freshDir("replay");
  // The smoke sequence with the smoke field's GNSS alignment thresholds (the SLAM tests' rig
  // tweak) in its rig file, so that the recording's furrow.yaml, a copy of it, has them too.
  const fs::path seq = base / "seq";
  fs::create_directories(seq);
  for (const char* name : {"mav0", "gnss.nmea", "gnss.csv", "groundtruth.tum"})
    fs::create_symlink(slamtest::sequence() / name, seq / name);
  {
    std::ofstream f(seq / "furrow.yaml");
    f << readFile(slamtest::sequence() / "furrow.yaml")
      << "\n# the smoke field is a few metres wide\nGNSS.align_min_spread_m: 1.5\nGNSS.align_max_yaw_std_deg: 5.0\n";
    REQUIRE(f.good());
  }
  live::RunOptions o;
  o.robot = live::loadRobotConfig(fs::path(FURROW_SOURCE_DIR) / "configs/robot/rosario_like.yaml");
  o.robot.mode = "tight";
  o.robot.publish.nmea = "";
  o.robot.publish.udp_port = 0;
  o.hil_dir = seq;
  o.out = base / "live";
  o.record_dir = base / "rec";
  o.deterministic = true;
  const auto t0 = std::chrono::steady_clock::now();
  const live::RunReport r = live::runLive(o);
  const double live_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "record: HIL report " << live::reportJson(r) << "\n";

  // ---- the run and its recording: everything fed is recorded
  CHECK(r.clean_shutdown);
  REQUIRE(r.recording);
  CHECK(r.record.complete());
  CHECK(r.record.first_error.empty());
  CHECK(r.stereo_frames >= 140);  // of 301: the pairs the live run kept up with (see test_live_hil.cpp)
  CHECK(r.gnss_fixes >= 90);
  CHECK(r.record.imu == r.imu_samples);
  CHECK(r.record.gnss == r.gnss_fixes);
  CHECK(r.record.stereo == r.stereo_frames);
  const fs::path rec = base / "rec";
  CHECK(dataLines(rec / "mav0/imu0/data.csv").size() == r.imu_samples);
  CHECK(dataLines(rec / "gnss.csv").size() == r.gnss_fixes);
  CHECK(dataLines(rec / "mav0/cam0/data.csv").size() == r.stereo_frames);
  CHECK(dataLines(rec / "mav0/cam1/data.csv").size() == r.stereo_frames);
  std::size_t pngs = 0;
  for (const auto& e : fs::directory_iterator(rec / "mav0/cam0/data")) pngs += e.path().extension() == ".png";
  CHECK(pngs == r.stereo_frames);
  const std::vector<std::string> feed = dataLines(rec / "feed.csv");
  CHECK(feed.size() == r.imu_samples + r.gnss_fixes + r.stereo_frames);
  CHECK(readFile(rec / "furrow.yaml") == readFile(seq / "furrow.yaml"));
  CHECK(readFile(rec / "recording.json").find("\"complete\":true") != std::string::npos);
  CHECK(readFile(o.out / "health.jsonl").find("\"record\":{\"imu\":") != std::string::npos);
  // the live loop interleaves by arrival: the feed is not in time order (GNSS arrives late)
  std::size_t out_of_time_order = 0;
  {
    std::int64_t last = 0;
    for (const std::string& l : feed) {
      const std::int64_t t = std::stoll(l.substr(l.find(',') + 1));
      out_of_time_order += t < last;
      last = std::max(last, t);
    }
  }
  CHECK(out_of_time_order > 0);
  std::uint64_t rec_bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(rec))
    if (e.is_regular_file()) rec_bytes += e.file_size();
  std::cout << "record: " << r.record.bytes << " bytes recorded (" << rec_bytes << " on disk) in "
            << static_cast<double>(r.stereo_frames) / 15.0 << " s of frames, " << out_of_time_order
            << " feed lines earlier than one before them; live run " << live_s << " s\n";

  // ---- the replay: furrow-slam itself on the recording, deterministic
  const char* env_exe = std::getenv("FURROW_SLAM_EXE");
  const fs::path exe = env_exe ? fs::path(env_exe)
                               : fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "runtime/slam/furrow-slam";
  REQUIRE(fs::exists(exe));
  const fs::path replay = base / "replay";
  const std::string cmd = "'" + exe.string() + "' --euroc '" + rec.string() + "' --out '" + replay.string() +
                          "' --mode tight --deterministic --no-eval > '" + (base / "replay.log").string() + "' 2>&1";
  const auto t1 = std::chrono::steady_clock::now();
  const int rc = std::system(cmd.c_str());
  const double replay_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  INFO(readFile(base / "replay.log"));
  REQUIRE(rc == 0);
  CHECK(readFile(base / "replay.log").find("feed.csv") != std::string::npos);  // fed in the recorded order
  CHECK(readFile(replay / "run.jsonl").find("\"source_problem\"") == std::string::npos);

  // ---- the same trajectory: every pose identical to the printed precision (1 ns, 1 nm, 1e-9)
  const std::vector<std::string> live_tum = dataLines(o.out / "trajectory.tum");
  const std::vector<std::string> replay_tum = dataLines(replay / "trajectory.tum");
  CHECK(live_tum.size() == r.poses_published);
  REQUIRE(live_tum.size() == replay_tum.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < live_tum.size(); ++i)
    if (live_tum[i] != replay_tum[i] && differ++ < 3) std::cout << "differs:\n  live   " << live_tum[i] << "\n  replay " << replay_tum[i] << "\n";
  CHECK(differ == 0);

  // ---- accuracy of both against the sequence's ground truth (the recording's stamps are the
  // sequence's)
  const eval::Trajectory lt = eval::readTrajectory((o.out / "trajectory.tum").string(), eval::Format::kTum);
  const eval::Trajectory rt = eval::readTrajectory((replay / "trajectory.tum").string(), eval::Format::kTum);
  const double live_ate = eval::computeApe(slamtest::groundTruth(), lt, eval::ApeOptions{}).stats.rmse;
  const double replay_ate = eval::computeApe(slamtest::groundTruth(), rt, eval::ApeOptions{}).stats.rmse;
  std::cout << "record: live ATE " << live_ate << " m, replay ATE " << replay_ate << " m over " << lt.size()
            << " poses; replay " << replay_s << " s\n";
  CHECK(std::isfinite(live_ate));
  CHECK(live_ate == replay_ate);
  fs::remove_all(base);
}

TEST_CASE("Recorder: a folder that cannot be created is a furrow::Error naming it", "[live][record]") {
  const fs::path base = freshDir("unwritable");
  { std::ofstream(base / "a_file") << "x"; }
  const fs::path bad = base / "a_file" / "rec";
  CHECK_THROWS_AS(live::Recorder(bad, slamtest::rig()), Error);
  CHECK_THROWS_WITH(live::Recorder(bad, slamtest::rig()), Contains(bad.string()));
  // through the runtime: the run does not start
  live::RunOptions o;
  o.robot = live::loadRobotConfig(fs::path(FURROW_SOURCE_DIR) / "configs/robot/rosario_like.yaml");
  o.robot.publish.nmea = "";
  o.robot.publish.udp_port = 0;
  o.hil_dir = slamtest::sequence();
  o.out = base / "out";
  o.duration_s = 2.0;
  o.record_dir = bad;
  CHECK_THROWS_WITH(live::runLive(o), Contains(bad.string()));
  // a folder that holds a recording already is refused, not mixed into
  {
    live::Recorder first(base / "rec", slamtest::rig());
    first.finish();
  }
  CHECK_THROWS_WITH(live::Recorder(base / "rec", slamtest::rig()), Contains("holds a recording already"));
  // a rig without a file to copy
  slam::RigConfig no_file = slamtest::rig();
  no_file.source = base / "no_such_rig.yaml";
  CHECK_THROWS_WITH(live::Recorder(base / "rec2", no_file), Contains("no_such_rig.yaml"));
  fs::remove_all(base);
}

TEST_CASE("Recorder: full queues drop and count; what it wrote replays in the feed order, exactly",
          "[live][record]") {
  const fs::path base = freshDir("drops");
  const slam::RigConfig rig = slamtest::rig();
  live::RecorderOptions ro;
  ro.queue_samples = 5;
  ro.queue_frames = 2;
  live::Recorder rec(base / "rec", rig, ro);
  // not started yet: nothing is taken from the queues
  const TimeNs t0 = 1'600'000'000'000'000'000LL;
  std::vector<slam::StereoImages> pairs;
  for (int k = 0; k < 3; ++k) {
    slam::StereoImages st;
    st.t_ns = t0 + (k + 1) * 66'666'667LL;
    st.left = pattern(rig, 2 * k);
    st.right = pattern(rig, 2 * k + 1);
    pairs.push_back(st);
    rec.stereo(st);  // the third: the frame queue (2) is full
  }
  gnss::Fix fix;
  fix.t_ns = t0 + 50'000'000;
  fix.lat_deg = -33.034993036712345;
  fix.lon_deg = -60.885995834898765;
  fix.h_ellipsoid_m = 25.646812345678;
  fix.cov_enu_m2 << 0.25, 0.01, 0, 0.01, 0.3, 0, 0, 0, 0.9;
  fix.quality = gnss::FixQuality::kDgps;
  fix.satellites = 10;
  fix.hdop = 0.7;
  rec.gnss(fix);
  std::vector<imu::ImuSampled> samples;
  for (int k = 0; k < 10; ++k) {  // two fit (2 markers, 1 fix, 2 samples = 5), eight are dropped
    imu::ImuSampled s;
    s.t_ns = t0 + k * 7'042'254LL;
    s.gyro = Vec3<double>(1.0 / 3.0 + k, -0.1 * k, std::sqrt(2.0));
    s.accel = Vec3<double>(0.0063043960987910555, -1e-300, 9.7778017770291790 + k);
    samples.push_back(s);
    rec.imu(s);
  }
  const live::RecorderStats before = rec.stats();
  CHECK(before.stereo_dropped == 1);
  CHECK(before.imu_dropped == 8);
  rec.start();
  const live::RecorderStats st = rec.finish();
  CHECK(st.stereo == 2);
  CHECK(st.stereo_dropped == 1);
  CHECK(st.gnss == 1);
  CHECK(st.imu == 2);
  CHECK(st.imu_dropped == 8);
  CHECK(st.write_errors == 0);
  CHECK(st.samples_high_water == 5);
  CHECK(st.frames_high_water == 2);
  CHECK_FALSE(st.complete());
  CHECK(readFile(base / "rec/recording.json").find("\"complete\":false") != std::string::npos);
  CHECK(rec.finish().imu == 2);  // idempotent

  // the replay: in the feed's order (pairs, the fix, then the samples: not time order), every
  // value as recorded (doubles round-trip, PNGs are lossless)
  slam::AslSource src(base / "rec");
  REQUIRE(src.feedFile());
  std::vector<slam::SensorEvent> ev;
  while (auto e = src.next()) ev.push_back(*e);
  REQUIRE(ev.size() == 5);
  for (int k = 0; k < 2; ++k) {
    const auto* p = std::get_if<slam::StereoImages>(&ev[static_cast<std::size_t>(k)]);
    REQUIRE(p);
    CHECK(p->t_ns == pairs[static_cast<std::size_t>(k)].t_ns);
    CHECK(cv::countNonZero(p->left != pairs[static_cast<std::size_t>(k)].left) == 0);
    CHECK(cv::countNonZero(p->right != pairs[static_cast<std::size_t>(k)].right) == 0);
  }
  const auto* g = std::get_if<gnss::Fix>(&ev[2]);
  REQUIRE(g);
  CHECK(g->t_ns == fix.t_ns);
  CHECK(g->lat_deg == fix.lat_deg);
  CHECK(g->lon_deg == fix.lon_deg);
  CHECK(g->h_ellipsoid_m == fix.h_ellipsoid_m);
  CHECK(g->cov_enu_m2 == fix.cov_enu_m2);
  CHECK(g->quality == fix.quality);
  CHECK(g->satellites == fix.satellites);
  CHECK(g->hdop == fix.hdop);
  for (int k = 0; k < 2; ++k) {
    const auto* s = std::get_if<imu::ImuSampled>(&ev[static_cast<std::size_t>(3 + k)]);
    REQUIRE(s);
    CHECK(s->t_ns == samples[static_cast<std::size_t>(k)].t_ns);
    CHECK(s->gyro == samples[static_cast<std::size_t>(k)].gyro);
    CHECK(s->accel == samples[static_cast<std::size_t>(k)].accel);
  }
  // without the feed: merged by time (the samples and the fix before the pairs)
  slam::AslSourceOptions merged;
  merged.ignore_feed = true;
  merged.stop_after_last_frame = false;
  slam::AslSource by_time(base / "rec", merged);
  auto first = by_time.next();
  REQUIRE(first);
  CHECK(std::holds_alternative<imu::ImuSampled>(*first));
  fs::remove_all(base);
}

TEST_CASE("Recorder: write errors during the run are counted and logged, never fatal", "[live][record]") {
  const fs::path base = freshDir("write_error");
  const slam::RigConfig rig = slamtest::rig();
  slam::RunLog log(base / "run.jsonl");
  live::Recorder rec(base / "rec", rig, {}, &log);
  // the images' folder replaced by a file: every PNG write fails (as on a full disk)
  fs::remove_all(base / "rec/mav0/cam0/data");
  { std::ofstream(base / "rec/mav0/cam0/data") << "x"; }
  rec.start();
  for (int k = 0; k < 5; ++k) {
    slam::StereoImages st;
    st.t_ns = 1000 + k;
    st.left = pattern(rig, k);
    st.right = pattern(rig, k + 1);
    rec.stereo(st);
    rec.imu(imu::ImuSampled{1000 + k, Vec3<double>::Zero(), Vec3<double>(0, 0, 9.81)});
  }
  const live::RecorderStats st = rec.finish();
  CHECK(st.write_errors == 5);
  CHECK(st.stereo == 0);   // a pair is recorded whole or not at all
  CHECK(st.imu == 5);      // the rest of the recording goes on
  CHECK_THAT(st.first_error, Contains("cam0/data/1000.png"));
  CHECK_FALSE(st.complete());
  const std::string l = readFile(base / "run.jsonl");
  std::size_t events = 0;
  for (std::size_t at = l.find("\"record_error\""); at != std::string::npos; at = l.find("\"record_error\"", at + 1)) ++events;
  CHECK(events == 3);  // the 1st, 2nd and 4th error
  CHECK(dataLines(base / "rec/mav0/cam1/data.csv").empty());
  CHECK(fs::is_empty(base / "rec/mav0/cam1/data"));
  // the lost pairs are out of feed.csv: it names the samples only
  const std::vector<std::string> feed = dataLines(base / "rec/feed.csv");
  CHECK(feed.size() == 5);
  for (const std::string& line : feed) CHECK(line.rfind("imu,", 0) == 0);
  fs::remove_all(base);
}

TEST_CASE("Recorder: a fix earlier than the previous one is not recorded (gnss.csv is time-ordered), counted",
          "[live][record]") {
  const fs::path base = freshDir("gnss_order");
  live::Recorder rec(base / "rec", slamtest::rig());
  rec.start();
  gnss::Fix f;
  f.quality = gnss::FixQuality::kSingle;
  for (TimeNs t : {TimeNs(1000), TimeNs(3000), TimeNs(2000), TimeNs(3000)}) {
    f.t_ns = t;
    rec.gnss(f);
  }
  const live::RecorderStats st = rec.finish();
  CHECK(st.gnss == 3);  // 1000, 3000, 3000 (equal stamps are kept: the SLAM rejects the second itself)
  CHECK(st.gnss_out_of_order == 1);
  CHECK(dataLines(base / "rec/gnss.csv").size() == 3);
  CHECK(slam::loadGnssCsv(base / "rec/gnss.csv").size() == 3);
  fs::remove_all(base);
}

TEST_CASE("feed.csv: malformed lines, events not in the data and stamps going back are clear errors",
          "[live][record]") {
  using slam::FeedKind;
  SECTION("lines") {
    const slam::FeedEntry a = slam::parseFeedLine("imu,1600000000000000000", "f:1");
    CHECK(a.kind == FeedKind::kImu);
    CHECK(a.t_ns == 1'600'000'000'000'000'000LL);
    CHECK(slam::parseFeedLine(" stereo , 5 \r", "f:2").kind == FeedKind::kStereo);
    CHECK(slam::parseFeedLine("gnss,-7", "f:3").t_ns == -7);
    for (const char* bad : {"imu", "imu,", ",5", "imu,12,3", "lidar,5", "IMU,5", "imu,12.5", "imu,1e9", "imu,12x",
                            "imu,99999999999999999999", "imu;12", ""}) {
      INFO(bad);
      CHECK_THROWS_AS(slam::parseFeedLine(bad, "rec/feed.csv:9"), InvalidInput);
      CHECK_THROWS_WITH(slam::parseFeedLine(bad, "rec/feed.csv:9"), Contains("rec/feed.csv:9: "));
    }
  }
  const fs::path base = freshDir("feed");
  auto write = [&](const std::string& text) {
    std::ofstream(base / "feed.csv") << text;
    return base / "feed.csv";
  };
  SECTION("files") {
    const auto ok = slam::loadFeedCsv(write("#kind,t_ns\n\nimu,10\ngnss,5\ngnss,5\nstereo,7\nimu,11\n"));
    REQUIRE(ok.size() == 5);
    CHECK(ok[1].kind == FeedKind::kGnss);
    CHECK(ok[4].line == 7);
    CHECK_THROWS_WITH(slam::loadFeedCsv(write("imu,10\nstereo,1\nimu,10\n")), Contains("feed.csv:3: imu t_ns 10"));
    CHECK_THROWS_WITH(slam::loadFeedCsv(write("gnss,10\ngnss,9\n")), Contains("feed.csv:2:"));
    CHECK_THROWS_WITH(slam::loadFeedCsv(write("imu,10\nimu,x\n")), Contains("feed.csv:2:"));
    CHECK_THROWS_WITH(slam::loadFeedCsv(base / "none.csv"), Contains("none.csv"));
  }
  SECTION("a recording whose feed names an event it does not have") {
    const slam::RigConfig rig = slamtest::rig();
    {
      live::Recorder rec(base / "rec", rig);
      rec.start();
      slam::StereoImages st;
      st.t_ns = 2000;
      st.left = pattern(rig, 1);
      st.right = pattern(rig, 2);
      rec.imu(imu::ImuSampled{1000, Vec3<double>::Zero(), Vec3<double>(0, 0, 9.81)});
      rec.stereo(st);
      rec.imu(imu::ImuSampled{3000, Vec3<double>::Zero(), Vec3<double>(0, 0, 9.81)});
      REQUIRE(rec.finish().complete());
    }
    CHECK_NOTHROW(slam::AslSource(base / "rec"));
    const std::string feed = readFile(base / "rec/feed.csv");
    const std::size_t header = dataLines(base / "rec/feed.csv").size();
    REQUIRE(header == 3);
    std::size_t lines = 0;
    for (char c : feed) lines += c == '\n';
    std::ofstream(base / "rec/feed.csv", std::ios::app) << "imu,4000\n";
    CHECK_THROWS_WITH(slam::AslSource(base / "rec"),
                      Contains("feed.csv:" + std::to_string(lines + 1) + ": imu at t_ns 4000 is not in mav0/imu0/data.csv"));
    std::ofstream(base / "rec/feed.csv") << feed << "stereo,2500\n";
    CHECK_THROWS_WITH(slam::AslSource(base / "rec"), Contains("stereo at t_ns 2500 is not in"));
    // a feed that leaves a sample out: that sample is not delivered, and reported once
    std::ofstream(base / "rec/feed.csv") << "imu,1000\nstereo,2000\n";
    slam::AslSource src(base / "rec");
    CHECK(src.eventsNotInFeed() == 1);
    auto e = src.next();
    REQUIRE(e);
    REQUIRE(std::holds_alternative<slam::SourceProblem>(*e));
    CHECK_THAT(std::get<slam::SourceProblem>(*e).message, Contains("1 event(s)"));
    int n = 0;
    while (src.next()) ++n;
    CHECK(n == 2);
  }
  fs::remove_all(base);
}
