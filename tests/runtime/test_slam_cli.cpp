// The dataset player (deterministic and real-time pacing, bad streams, progress) and the
// furrow-slam command (argument errors and exit codes; a short run on a generated sequence).
#include <catch2/catch.hpp>

#include <chrono>
#include <deque>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "furrow/common/error.hpp"
#include "furrow/slam/player.hpp"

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
