// BagSource (ROS1 bags): furrow-sim's sequence.bag against the ASL folder and gnss.csv of the
// same run; messages of every kind written here with rosbag's writer (encodings, stamps,
// NavSatFix status and covariance types, malformed messages, reordering); bad files.
#include <catch2/catch.hpp>

#include <rosbag/bag.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>

#include "furrow/common/error.hpp"
#include "furrow/sim/generator.hpp"
#include "furrow/sim/scenario.hpp"
#include "furrow/slam/asl_source.hpp"
#include "furrow/slam/bag_source.hpp"
#include "ros1_messages.hpp"  // runtime/slam/src: the C++20 ROS1 message types

using namespace furrow;
using namespace furrow::slam;
namespace fs = std::filesystem;

namespace {

using ros1::RosFix;
using ros1::RosImage;
using ros1::RosImu;
using ros1::RosStatus;

constexpr TimeNs kT0 = 1'600'000'000'000'000'000;
constexpr TimeNs kMs = 1'000'000;

ros::Time rosTime(TimeNs t_ns) {
  ros::Time t;
  t.fromNSec(static_cast<std::uint64_t>(t_ns));
  return t;
}

/// A 4x3 image message: pixel (r, c) channel k = 10·r + 3·c + 50·k (+ padding bytes of 7).
RosImage image(TimeNs t_ns, const std::string& encoding, int channels, std::uint32_t pad = 0) {
  RosImage m;
  m.header.stamp = rosTime(t_ns);
  m.encoding = encoding.c_str();
  m.width = 4;
  m.height = 3;
  m.step = 4 * channels + pad;
  m.data.assign(std::size_t(m.step) * m.height, 7);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c)
      for (int k = 0; k < channels; ++k)
        m.data[std::size_t(r) * m.step + std::size_t(c * channels + k)] = std::uint8_t(10 * r + 3 * c + 50 * k);
  return m;
}

RosImu imuMsg(TimeNs t_ns, double gz, double az) {
  RosImu m;
  m.header.stamp = rosTime(t_ns);
  m.angular_velocity.z = gz;
  m.linear_acceleration.z = az;
  return m;
}

RosFix fixMsg(TimeNs t_ns, std::int8_t status, std::uint8_t cov_type, const std::array<double, 9>& cov) {
  RosFix m;
  m.header.stamp = rosTime(t_ns);
  m.status.status = status;
  m.latitude = -33.0;
  m.longitude = -60.9;
  m.altitude = 25.0;
  for (std::size_t i = 0; i < 9; ++i) m.position_covariance[i] = cov[i];
  m.position_covariance_type = cov_type;
  return m;
}

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("furrow_bag_source_test_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// A 5 s smoke sequence generated once for the whole test program.
const fs::path& smokeSequence() {
  static const fs::path dir = [] {
    sim::Scenario sc = sim::loadScenario(std::string(FURROW_SOURCE_DIR "/configs/sim/smoke.yaml"));
    sc.duration_s = 5.0;
    const fs::path d = tempDir("smoke");
    sim::generateSequence(sc, d.string());
    return d;
  }();
  return dir;
}

struct Collected {
  std::vector<imu::ImuSampled> imu;
  std::vector<StereoImages> frames;
  std::vector<gnss::Fix> fixes;
  std::vector<SourceProblem> problems;
  bool ordered = true;
};

Collected collect(SensorSource& src) {
  Collected c;
  TimeNs last = std::numeric_limits<TimeNs>::min();
  while (auto e = src.next()) {
    if (eventTime(*e) < last) c.ordered = false;
    last = eventTime(*e);
    if (auto* s = std::get_if<imu::ImuSampled>(&*e)) c.imu.push_back(*s);
    if (auto* s = std::get_if<StereoImages>(&*e)) c.frames.push_back(*s);
    if (auto* s = std::get_if<gnss::Fix>(&*e)) c.fixes.push_back(*s);
    if (auto* s = std::get_if<SourceProblem>(&*e)) c.problems.push_back(*s);
  }
  return c;
}

bool sameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

/// The message of the furrow::InvalidInput that `f` throws ("no InvalidInput" otherwise).
template <class F>
std::string invalidInputMessage(F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("another exception: ") + e.what();
  }
  return "no InvalidInput";
}

}  // namespace

TEST_CASE("BagSource delivers furrow-sim's bag exactly as the ASL folder and gnss.csv of the run", "[bag]") {
  const fs::path& dir = smokeSequence();
  BagSource bag(dir / "sequence.bag");
  AslSourceOptions ao;
  ao.stop_after_last_frame = false;
  AslSource asl(dir, ao);
  const Collected b = collect(bag);
  const Collected a = collect(asl);
  INFO(b.problems.size() << " problems, first: " << (b.problems.empty() ? "" : b.problems[0].message));
  CHECK(b.problems.empty());
  CHECK(b.ordered);
  CHECK(a.ordered);

  // 5 s at 15 Hz, 142 Hz, 5 Hz
  CHECK(bag.expectedFrames() == 76);
  REQUIRE(b.frames.size() == 76);
  REQUIRE(b.frames.size() == a.frames.size());
  for (std::size_t i = 0; i < a.frames.size(); ++i) {
    INFO("frame " << i);
    REQUIRE(b.frames[i].t_ns == a.frames[i].t_ns);
    REQUIRE(b.frames[i].left.type() == CV_8UC1);
    REQUIRE(b.frames[i].left.size() == cv::Size(672, 376));
    CHECK(sameImage(b.frames[i].left, a.frames[i].left));
    CHECK(sameImage(b.frames[i].right, a.frames[i].right));
  }
  // left and right differ (the pair is not one image twice)
  CHECK_FALSE(sameImage(b.frames[10].left, b.frames[10].right));

  REQUIRE(b.imu.size() == 5 * 142 + 1);
  REQUIRE(b.imu.size() == a.imu.size());
  for (std::size_t i = 0; i < a.imu.size(); ++i) {
    INFO("IMU sample " << i);
    CHECK(b.imu[i].t_ns == a.imu[i].t_ns);
    CHECK(b.imu[i].gyro == a.imu[i].gyro);  // gnss.csv and data.csv print %.17g: exact
    CHECK(b.imu[i].accel == a.imu[i].accel);
  }

  REQUIRE(b.fixes.size() == 26);
  REQUIRE(b.fixes.size() == a.fixes.size());
  for (std::size_t i = 0; i < a.fixes.size(); ++i) {
    const gnss::Fix& f = b.fixes[i];
    const gnss::Fix& g = a.fixes[i];
    INFO("fix " << i);
    CHECK(f.t_ns == g.t_ns);
    CHECK(std::abs(f.lat_deg - g.lat_deg) < 1e-7);
    CHECK(std::abs(f.lon_deg - g.lon_deg) < 1e-7);
    CHECK(std::abs(f.h_ellipsoid_m - g.h_ellipsoid_m) < 1e-4);  // gnss.csv: 4 decimals
    CHECK(f.quality == g.quality);                              // DGPS ↔ STATUS_SBAS_FIX
    // the bag carries the Rosario covariance diag(HDOP², HDOP², (2·HDOP)²)
    CHECK(f.cov_source == gnss::CovarianceSource::kHdop);
    CHECK(std::abs(f.hdop - g.hdop) <= 0.005 + 1e-12);  // gnss.csv: 2 decimals
    CHECK(f.cov_enu_m2(0, 0) == Approx(f.hdop * f.hdop).epsilon(1e-12));
    CHECK(f.cov_enu_m2(1, 1) == Approx(f.hdop * f.hdop).epsilon(1e-12));
    CHECK(f.cov_enu_m2(2, 2) == Approx(4 * f.hdop * f.hdop).epsilon(1e-12));
    CHECK(f.cov_enu_m2(0, 1) == 0.0);
    CHECK(f.cov_enu_m2(1, 2) == 0.0);
    CHECK(f.satellites == 0);
  }

  // the index lists the four topics with their types and counts
  std::map<std::string, std::pair<std::string, std::int64_t>> topics;
  for (const auto& t : bag.topics()) topics[t.name] = {t.datatype, t.messages};
  CHECK(topics["/imu"] == std::make_pair(std::string("sensor_msgs/Imu"), std::int64_t(711)));
  CHECK(topics["/gps/fix"] == std::make_pair(std::string("sensor_msgs/NavSatFix"), std::int64_t(26)));
  CHECK(topics["/stereo/left/image_raw"].second == 76);
  CHECK(topics["/stereo/right/image_raw"].first == "sensor_msgs/Image");
}

TEST_CASE("BagSource: sensors can be turned off by an empty topic", "[bag]") {
  BagSourceOptions o;
  o.gnss_topic = "";
  o.imu_topic = "";
  BagSource bag(smokeSequence() / "sequence.bag", o);
  const Collected b = collect(bag);
  CHECK(b.imu.empty());
  CHECK(b.fixes.empty());
  CHECK(b.frames.size() == 76);
  CHECK(b.problems.empty());
}

TEST_CASE("BagSource: a missing, truncated or foreign file is InvalidInput naming it", "[bag][errors]") {
  const fs::path d = tempDir("bad_files");
  CHECK_THAT(invalidInputMessage([&] { BagSource(d / "nope.bag"); }), Catch::Matchers::Contains("nope.bag"));

  // a bag cut in half: the index at its end is gone
  const fs::path full = smokeSequence() / "sequence.bag";
  const fs::path cut = d / "cut.bag";
  {
    std::ifstream in(full, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    REQUIRE(bytes.size() > 100000);
    std::ofstream(cut, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size() / 2));
  }
  CHECK_THAT(invalidInputMessage([&] { BagSource src(cut); collect(src); }), Catch::Matchers::Contains("cut.bag"));

  // a text file
  std::ofstream(d / "notes.bag") << "this is not a bag\n";
  CHECK_THAT(invalidInputMessage([&] { BagSource(d / "notes.bag"); }), Catch::Matchers::Contains("notes.bag"));
  // an empty file
  std::ofstream(d / "empty.bag").close();
  CHECK_THAT(invalidInputMessage([&] { BagSource(d / "empty.bag"); }), Catch::Matchers::Contains("empty.bag"));
  // a folder
  CHECK_THROWS_AS(BagSource(d), InvalidInput);
  fs::remove_all(d);  // a 19 MB half copy
}

TEST_CASE("BagSource: wrong topics, wrong types and bad options are InvalidInput", "[bag][errors]") {
  const fs::path d = tempDir("topics");
  {
    rosbag::Bag w;
    w.open((d / "wrong_type.bag").string(), rosbag::bagmode::Write);
    w.write("/stereo/left/image_raw", rosTime(kT0), image(kT0, "mono8", 1));
    w.write("/stereo/right/image_raw", rosTime(kT0), image(kT0, "mono8", 1));
    w.write("/imu", rosTime(kT0), image(kT0, "mono8", 1));  // an Image on the IMU topic
    w.close();
  }
  CHECK_THAT(invalidInputMessage([&] { BagSource(d / "wrong_type.bag"); }),
             Catch::Matchers::Contains("/imu") && Catch::Matchers::Contains("sensor_msgs/Imu") &&
                 Catch::Matchers::Contains("wrong_type.bag"));
  BagSourceOptions o;
  o.imu_topic = "/imu0";
  CHECK_NOTHROW(BagSource(d / "wrong_type.bag", o));  // /imu is then not read

  o.left_topic = "/cam0/image_raw";
  o.right_topic = "/cam1/image_raw";
  o.gnss_topic = "/fix";
  CHECK_THAT(invalidInputMessage([&] { BagSource(d / "wrong_type.bag", o); }),
             Catch::Matchers::Contains("none of the topics") &&
                 Catch::Matchers::Contains("/stereo/left/image_raw (sensor_msgs/Image)"));
  o = BagSourceOptions{};
  o.right_topic = "/cam1/image_raw";
  o.imu_topic = "";
  CHECK_THAT(invalidInputMessage([&] { BagSource(d / "wrong_type.bag", o); }),
             Catch::Matchers::Contains("only one of"));

  o = BagSourceOptions{};
  o.imu_topic = "";
  o.max_pair_dt_ns = -1;
  CHECK_THROWS_AS(BagSource(d / "wrong_type.bag", o), InvalidInput);
  o.max_pair_dt_ns = 0;
  o.unknown_covariance_sigma_m = std::nan("");
  CHECK_THROWS_AS(BagSource(d / "wrong_type.bag", o), InvalidInput);
  o.unknown_covariance_sigma_m = 1.0;
  o.right_topic = o.left_topic;
  CHECK_THROWS_AS(BagSource(d / "wrong_type.bag", o), InvalidInput);
}

TEST_CASE("BagSource: encodings, stamps, NavSatFix mapping and malformed messages", "[bag]") {
  const fs::path d = tempDir("messages");
  const fs::path path = d / "messages.bag";
  const std::array<double, 9> hdop_cov = {0.64, 0, 0, 0, 0.64, 0, 0, 0, 2.56};  // HDOP 0.8
  const std::array<double, 9> full_cov = {0.5, 0.1, 0.02, 0.1, 0.6, 0.03, 0.02, 0.03, 1.5};
  {
    rosbag::Bag w;
    w.open(path.string(), rosbag::bagmode::Write);
    const std::string L = "/stereo/left/image_raw", R = "/stereo/right/image_raw";
    // t0: bgr8 left (row padding) + rgb8 right -> a grey pair
    w.write(L, rosTime(kT0), image(kT0, "bgr8", 3, 5));
    w.write(R, rosTime(kT0 + 1 * kMs), image(kT0 + 1 * kMs, "rgb8", 3));
    // IMU with a header stamp lagging its record time by 50 ms (within the reorder window)
    w.write("/imu", rosTime(kT0 + 60 * kMs), imuMsg(kT0 + 10 * kMs, 0.1, 9.8));
    // IMU with a zero header stamp: the record time is used
    w.write("/imu", rosTime(kT0 + 70 * kMs), imuMsg(0, 0.2, 9.7));
    w.write("/imu", rosTime(kT0 + 75 * kMs), imuMsg(kT0 + 75 * kMs, std::nan(""), 9.7));  // NaN
    // t0+100 ms: unknown encoding on the left, a good right image -> one problem for the pair
    w.write(L, rosTime(kT0 + 100 * kMs), image(kT0 + 100 * kMs, "yuv422", 2));
    w.write(R, rosTime(kT0 + 100 * kMs), image(kT0 + 100 * kMs, "mono8", 1));
    // fixes: Rosario HDOP covariance, a full known covariance, no fix, bad ones
    w.write("/gps/fix", rosTime(kT0 + 110 * kMs),
            fixMsg(kT0 + 110 * kMs, RosStatus::STATUS_SBAS_FIX, RosFix::COVARIANCE_TYPE_APPROXIMATED, hdop_cov));
    w.write("/gps/fix", rosTime(kT0 + 120 * kMs),
            fixMsg(kT0 + 120 * kMs, RosStatus::STATUS_GBAS_FIX, RosFix::COVARIANCE_TYPE_KNOWN, full_cov));
    w.write("/gps/fix", rosTime(kT0 + 130 * kMs),
            fixMsg(kT0 + 130 * kMs, RosStatus::STATUS_FIX, RosFix::COVARIANCE_TYPE_DIAGONAL_KNOWN, full_cov));
    w.write("/gps/fix", rosTime(kT0 + 140 * kMs),
            fixMsg(kT0 + 140 * kMs, RosStatus::STATUS_NO_FIX, RosFix::COVARIANCE_TYPE_UNKNOWN, {}));
    RosFix nan_fix = fixMsg(kT0 + 150 * kMs, RosStatus::STATUS_FIX, RosFix::COVARIANCE_TYPE_UNKNOWN, {});
    nan_fix.latitude = std::nan("");
    w.write("/gps/fix", rosTime(kT0 + 150 * kMs), nan_fix);
    w.write("/gps/fix", rosTime(kT0 + 160 * kMs),
            fixMsg(kT0 + 160 * kMs, RosStatus::STATUS_FIX, RosFix::COVARIANCE_TYPE_KNOWN,
                   {1, 0, 0, 0, -1, 0, 0, 0, 1}));  // not positive definite
    w.write("/gps/fix", rosTime(kT0 + 170 * kMs),
            fixMsg(kT0 + 170 * kMs, 7, RosFix::COVARIANCE_TYPE_UNKNOWN, {}));
    // t0+200 ms: a left image whose data is short, a good right one
    RosImage short_img = image(kT0 + 200 * kMs, "mono8", 1);
    short_img.data.resize(5);
    w.write(L, rosTime(kT0 + 200 * kMs), short_img);
    w.write(R, rosTime(kT0 + 200 * kMs), image(kT0 + 200 * kMs, "mono8", 1));
    // t0+300 ms: a left image without a right partner (the right one is 20 ms off)
    w.write(L, rosTime(kT0 + 300 * kMs), image(kT0 + 300 * kMs, "mono8", 1));
    w.write(R, rosTime(kT0 + 320 * kMs), image(kT0 + 320 * kMs, "mono8", 1));
    // t0+400 ms: bgra8 + rgba8 pair, the right one written first
    w.write(R, rosTime(kT0 + 400 * kMs), image(kT0 + 400 * kMs, "rgba8", 4));
    w.write(L, rosTime(kT0 + 400 * kMs), image(kT0 + 400 * kMs, "bgra8", 4));
    w.write("/imu", rosTime(kT0 + 900 * kMs), imuMsg(kT0 + 900 * kMs, 0.3, 9.6));
    // an IMU stamp 600 ms behind its record time: beyond the 200 ms window
    w.write("/imu", rosTime(kT0 + 910 * kMs), imuMsg(kT0 + 310 * kMs, 0.4, 9.5));
    w.write("/imu", rosTime(kT0 + 920 * kMs), imuMsg(kT0 + 920 * kMs, 0.5, 9.4));
    w.close();
  }
  BagSource src(path);
  CHECK(src.expectedFrames() == 5);
  const Collected c = collect(src);
  CHECK(c.ordered);

  // two grey pairs: bgr8/rgb8 at t0 and bgra8/rgba8 at t0+400 ms
  REQUIRE(c.frames.size() == 2);
  CHECK(c.frames[0].t_ns == kT0);  // the left image's stamp
  CHECK(c.frames[1].t_ns == kT0 + 400 * kMs);
  const RosImage bgr = image(kT0, "bgr8", 3);
  const cv::Mat colour(3, 4, CV_8UC3, const_cast<std::uint8_t*>(bgr.data.data()));
  cv::Mat grey_bgr, grey_rgb;
  cv::cvtColor(colour, grey_bgr, cv::COLOR_BGR2GRAY);
  cv::cvtColor(colour, grey_rgb, cv::COLOR_RGB2GRAY);
  CHECK(sameImage(c.frames[0].left, grey_bgr));  // padding bytes skipped
  CHECK(sameImage(c.frames[0].right, grey_rgb));
  CHECK_FALSE(sameImage(grey_bgr, grey_rgb));    // the channel order matters
  REQUIRE(c.frames[1].left.type() == CV_8UC1);
  CHECK(c.frames[1].left.size() == cv::Size(4, 3));
  // pixel (2, 3) of bgra8: B = 29, G = 79, R = 129 -> 0.114·29 + 0.587·79 + 0.299·129 = 88.25
  CHECK(int(c.frames[1].left.at<std::uint8_t>(2, 3)) == 88);
  // rgba8 of the same bytes: R = 29, G = 79, B = 129 -> 69.75
  CHECK(int(c.frames[1].right.at<std::uint8_t>(2, 3)) == 70);

  // IMU: the lagging stamp in order, the zero stamp replaced by the record time, NaN and the
  // too-late sample dropped
  REQUIRE(c.imu.size() == 4);
  CHECK(c.imu[0].t_ns == kT0 + 10 * kMs);
  CHECK(c.imu[0].gyro.z() == 0.1);
  CHECK(c.imu[0].accel.z() == 9.8);
  CHECK(c.imu[1].t_ns == kT0 + 70 * kMs);
  CHECK(c.imu[2].t_ns == kT0 + 900 * kMs);
  CHECK(c.imu[3].t_ns == kT0 + 920 * kMs);

  REQUIRE(c.fixes.size() == 4);
  const gnss::Fix& h = c.fixes[0];
  CHECK(h.quality == gnss::FixQuality::kDgps);
  CHECK(h.cov_source == gnss::CovarianceSource::kHdop);
  CHECK(h.hdop == Approx(0.8));
  CHECK(h.cov_enu_m2(2, 2) == 2.56);
  CHECK(h.lat_deg == -33.0);
  CHECK(h.lon_deg == -60.9);
  CHECK(h.h_ellipsoid_m == 25.0);
  const gnss::Fix& k = c.fixes[1];
  CHECK(k.quality == gnss::FixQuality::kRtkFloat);
  CHECK(k.cov_source == gnss::CovarianceSource::kReceiver);
  CHECK(k.cov_enu_m2(0, 1) == 0.1);  // E-N
  CHECK(k.cov_enu_m2(2, 0) == 0.02); // U-E
  CHECK(k.cov_enu_m2(1, 2) == 0.03); // N-U
  CHECK(k.cov_enu_m2(1, 1) == 0.6);  // N
  const gnss::Fix& dg = c.fixes[2];
  CHECK(dg.quality == gnss::FixQuality::kSingle);
  CHECK(dg.cov_enu_m2(0, 1) == 0.0);  // DIAGONAL_KNOWN: off-diagonals not used
  CHECK(dg.cov_enu_m2(2, 2) == 1.5);
  const gnss::Fix& none = c.fixes[3];
  CHECK(none.quality == gnss::FixQuality::kNone);
  CHECK(none.cov_source == gnss::CovarianceSource::kDefault);
  CHECK(none.cov_enu_m2.isIdentity(0.0));  // σ = 1 m

  // each malformed record is one problem naming the bag and what was wrong
  std::vector<std::string> expected = {"not finite",        "yuv422", "not a valid latitude",
                                       "not symmetric positive definite", "unknown status 7",
                                       "bytes",             "no right image", "no left image", "goes back in time"};
  REQUIRE(c.problems.size() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    INFO(c.problems[i].message);
    CHECK(c.problems[i].message.find(expected[i]) != std::string::npos);
    CHECK(c.problems[i].message.find("messages.bag") != std::string::npos);
  }
  CHECK(c.problems[1].t_ns == kT0 + 100 * kMs);
  CHECK(c.problems[6].t_ns == kT0 + 300 * kMs);
  CHECK(c.problems[7].t_ns == kT0 + 320 * kMs);
}

TEST_CASE("BagSource: a bag with an unknown image encoding throughout reports every pair", "[bag][errors]") {
  const fs::path d = tempDir("yuv");
  const fs::path path = d / "yuv.bag";
  {
    rosbag::Bag w;
    w.open(path.string(), rosbag::bagmode::Write);
    for (int i = 0; i < 3; ++i) {
      const TimeNs t = kT0 + i * 66 * kMs;
      w.write("/stereo/left/image_raw", rosTime(t), image(t, "yuv422", 2));
      w.write("/stereo/right/image_raw", rosTime(t), image(t, "yuv422", 2));
      w.write("/imu", rosTime(t), imuMsg(t, 0.0, 9.81));
    }
    w.close();
  }
  BagSource src(path);
  const Collected c = collect(src);
  CHECK(c.frames.empty());
  CHECK(c.imu.size() == 3);  // the stream goes on
  REQUIRE(c.problems.size() == 3);
  for (const auto& p : c.problems) {
    CHECK(p.message.find("unknown image encoding 'yuv422'") != std::string::npos);
    CHECK(p.message.find("yuv.bag") != std::string::npos);
  }
}

TEST_CASE("BagSource: a bag damaged inside a chunk loses that chunk's messages, and goes on", "[bag][errors]") {
  const fs::path d = tempDir("damaged");
  const fs::path path = d / "damaged.bag";
  std::string bytes;
  {
    std::ifstream in(smokeSequence() / "sequence.bag", std::ios::binary);
    bytes.assign((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
  // 4 KiB of garbage in the middle of the (LZ4-compressed) chunks; the index is intact
  for (std::size_t i = bytes.size() / 2; i < bytes.size() / 2 + 4096; ++i) bytes[i] = char(0x5a);
  std::ofstream(path, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
  BagSource src(path);
  const Collected c = collect(src);
  CHECK(c.ordered);
  REQUIRE_FALSE(c.problems.empty());
  for (const auto& p : c.problems) {
    INFO(p.message);
    CHECK(p.message.find("damaged.bag") != std::string::npos);
    CHECK(p.message.find("cannot be read") != std::string::npos);
    CHECK(p.t_ns > kT0);
  }
  // some pairs are lost, the ones after the damage are delivered up to the last one (t0 + 5 s)
  CHECK(c.frames.size() < 76);
  CHECK(c.frames.size() > 60);
  REQUIRE_FALSE(c.frames.empty());
  CHECK(c.frames.back().t_ns == kT0 + 5'000'000'000);
  CHECK(c.imu.size() < 711);
  CHECK(c.imu.back().t_ns >= kT0 + 5'000'000'000);
  fs::remove_all(d);  // a 38 MB copy
}
