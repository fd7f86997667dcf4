// AslSource: the EuRoC V1_01 excerpt as one time-ordered event stream (IMU, stereo, GNSS),
// lazily read grey images, missing/corrupt images as SourceProblems, frame limits, GNSS files.
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>

#include "furrow/common/error.hpp"
#include "furrow/slam/asl_source.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {
const fs::path kEuroc = fs::path(FURROW_SHARED_DATA_DIR) / "euroc_v101_micro";

// A writable copy of the excerpt: text files copied, images as symbolic links to the originals.
fs::path linkCopy(const std::string& tag) {
  const fs::path dst = fs::temp_directory_path() / ("furrow_asl_source_" + tag);
  fs::remove_all(dst);
  for (const char* sub : {"cam0", "cam1", "imu0", "state_groundtruth_estimate0"}) {
    fs::create_directories(dst / "mav0" / sub);
    for (const auto& e : fs::directory_iterator(kEuroc / "mav0" / sub))
      if (e.is_regular_file()) fs::copy_file(e.path(), dst / "mav0" / sub / e.path().filename());
    if (fs::is_directory(kEuroc / "mav0" / sub / "data")) {
      fs::create_directories(dst / "mav0" / sub / "data");
      for (const auto& e : fs::directory_iterator(kEuroc / "mav0" / sub / "data"))
        fs::create_symlink(e.path(), dst / "mav0" / sub / "data" / e.path().filename());
    }
  }
  return dst;
}

struct Drained {
  std::vector<slam::SensorEvent> events;
  int imu = 0, stereo = 0, gnss = 0, problems = 0;
};
Drained drain(slam::SensorSource& src) {
  Drained d;
  while (auto e = src.next()) {
    if (std::holds_alternative<imu::ImuSampled>(*e)) ++d.imu;
    if (std::holds_alternative<slam::StereoImages>(*e)) ++d.stereo;
    if (std::holds_alternative<gnss::Fix>(*e)) ++d.gnss;
    if (std::holds_alternative<slam::SourceProblem>(*e)) ++d.problems;
    // keep stamps and types only (images are dropped so that the test holds one pair at a time)
    if (auto* s = std::get_if<slam::StereoImages>(&*e)) {
      REQUIRE(s->left.type() == CV_8UC1);
      REQUIRE(s->right.type() == CV_8UC1);
      REQUIRE(s->left.size() == cv::Size(752, 480));
      REQUIRE(s->right.size() == cv::Size(752, 480));
      s->left.release();
      s->right.release();
    }
    d.events.push_back(std::move(*e));
  }
  return d;
}
}  // namespace

TEST_CASE("AslSource streams the EuRoC excerpt in time order", "[asl_source]") {
  slam::AslSource src(kEuroc);
  CHECK(src.expectedFrames() == 95);
  CHECK_FALSE(src.gnssFile().has_value());  // EuRoC has no gnss.csv
  const auto& ds = src.dataset();
  const Drained d = drain(src);
  CHECK(d.stereo == 95);
  CHECK(d.gnss == 0);
  // the 4 unpaired cam1 images are reported once, first, with an unknown stamp
  REQUIRE(d.problems == 1);
  const auto& first = std::get<slam::SourceProblem>(d.events.front());
  CHECK(first.t_ns == 0);
  CHECK_THAT(first.message, Catch::Contains("4 image(s) without a partner"));
  // non-decreasing stamps; the stream ends with the last pair (the whole flight's IMU is not played)
  for (std::size_t i = 2; i < d.events.size(); ++i) REQUIRE(slam::eventTime(d.events[i]) >= slam::eventTime(d.events[i - 1]));
  CHECK(std::holds_alternative<slam::StereoImages>(d.events.back()));
  CHECK(slam::eventTime(d.events.back()) == ds.frames.back().t_ns);
  // every IMU sample up to the last frame, at 200 Hz over 4.7 s
  std::size_t imu_upto = 0;
  for (const auto& s : ds.imu) imu_upto += s.t_ns <= ds.frames.back().t_ns;
  CHECK(std::size_t(d.imu) == imu_upto);
  CHECK(d.imu > 900);
  // an IMU sample at a frame's stamp comes before the frame
  for (std::size_t i = 1; i + 1 < d.events.size(); ++i)
    if (std::holds_alternative<slam::StereoImages>(d.events[i]))
      CHECK_FALSE((std::holds_alternative<imu::ImuSampled>(d.events[i + 1]) &&
                   slam::eventTime(d.events[i + 1]) == slam::eventTime(d.events[i])));
}

TEST_CASE("AslSource images are the files' grey pixels", "[asl_source]") {
  slam::AslSource src(kEuroc);
  const auto& ds = src.dataset();
  while (auto e = src.next()) {
    if (const auto* s = std::get_if<slam::StereoImages>(&*e)) {
      CHECK(s->t_ns == ds.frames[0].t_ns);
      const cv::Mat want = cv::imread(ds.frames[0].right.string(), cv::IMREAD_GRAYSCALE);
      CHECK(cv::norm(s->right, want, cv::NORM_INF) == 0);
      CHECK(cv::norm(s->left, s->right, cv::NORM_L1) > 0);
      break;
    }
  }
}

TEST_CASE("AslSource: max_frames and the full IMU", "[asl_source]") {
  slam::AslSourceOptions opt;
  opt.max_frames = 10;
  slam::AslSource src(kEuroc, opt);
  CHECK(src.expectedFrames() == 10);
  Drained d = drain(src);
  CHECK(d.stereo == 10);
  CHECK(slam::eventTime(d.events.back()) == src.dataset().frames[9].t_ns);

  opt.max_frames = 0;
  opt.stop_after_last_frame = false;
  slam::AslSource all(kEuroc, opt);
  d = drain(all);
  CHECK(std::size_t(d.imu) == all.dataset().imu.size());  // 145.6 s of IMU
  CHECK(d.stereo == 95);

  opt.max_frames = -1;
  CHECK_THROWS_AS(slam::AslSource(kEuroc, opt), InvalidInput);
}

TEST_CASE("AslSource: a missing and a corrupt image become SourceProblems, the stream goes on", "[asl_source]") {
  const fs::path d = linkCopy("broken");
  const auto ds = slam::loadAslDataset(d, {.max_pair_dt_ns = 1'000'000, .load_ground_truth = false});
  const fs::path missing = ds.frames[10].left, corrupt = ds.frames[20].right;
  fs::remove(missing);
  fs::remove(corrupt);
  std::ofstream(corrupt) << "this is not a PNG file";
  slam::AslSource src(d);
  const Drained got = drain(src);
  CHECK(got.stereo == 93);
  REQUIRE(got.problems == 3);  // the unpaired-images note and the two pairs
  std::vector<slam::SourceProblem> probs;
  for (const auto& e : got.events)
    if (const auto* p = std::get_if<slam::SourceProblem>(&e)) probs.push_back(*p);
  CHECK(probs[1].t_ns == ds.frames[10].t_ns);
  CHECK_THAT(probs[1].message, Catch::Contains(missing.string()) && Catch::Contains("missing"));
  CHECK(probs[2].t_ns == ds.frames[20].t_ns);
  CHECK_THAT(probs[2].message, Catch::Contains(corrupt.string()) && Catch::Contains("corrupt"));
  CHECK(std::holds_alternative<slam::StereoImages>(got.events.back()));
}

TEST_CASE("AslSource: an image of the wrong size is a SourceProblem", "[asl_source]") {
  const fs::path d = linkCopy("size");
  const auto ds = slam::loadAslDataset(d, {.max_pair_dt_ns = 1'000'000, .load_ground_truth = false});
  fs::remove(ds.frames[5].left);
  cv::imwrite(ds.frames[5].left.string(), cv::Mat(240, 376, CV_8UC1, cv::Scalar(128)));
  slam::AslSource src(d);
  const Drained got = drain(src);
  CHECK(got.stereo == 94);
  bool found = false;
  for (const auto& e : got.events)
    if (const auto* p = std::get_if<slam::SourceProblem>(&e))
      found = found || (p->t_ns == ds.frames[5].t_ns && p->message.find("376x240") != std::string::npos);
  CHECK(found);
}

TEST_CASE("AslSource merges GNSS fixes: gnss.csv in the folder or a given file", "[asl_source]") {
  const fs::path d = linkCopy("gnss");
  const auto ds = slam::loadAslDataset(d, {.max_pair_dt_ns = 1'000'000, .load_ground_truth = false});
  const std::string cov = ",-33.03,-60.88,25.0,0.25,0,0,0,0.25,0,0,0,0.25,2,10,0.5";
  {
    std::ofstream o(d / "gnss.csv");
    o << "#t_ns,lat_deg,lon_deg,h_ellipsoid_m,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_ne_m2,cov_nn_m2,cov_nu_m2,cov_ue_m2,"
         "cov_un_m2,cov_uu_m2,quality,satellites,hdop\n";
    o << ds.frames[3].t_ns << cov << "\n";          // at a frame's stamp (and an IMU stamp)
    o << ds.frames[3].t_ns + 7'000'000 << cov << "\n";  // between events
    o << ds.frames.back().t_ns + 1'000'000 << cov << "\n";  // after the last frame: not played
  }
  slam::AslSource src(d);
  REQUIRE(src.gnssFile().has_value());
  CHECK(src.gnssFixes().size() == 3);
  const Drained got = drain(src);
  CHECK(got.gnss == 2);
  for (std::size_t i = 2; i < got.events.size(); ++i)
    REQUIRE(slam::eventTime(got.events[i]) >= slam::eventTime(got.events[i - 1]));
  // at equal stamps: IMU, then GNSS, then the stereo pair
  for (std::size_t i = 0; i < got.events.size(); ++i) {
    if (!std::holds_alternative<gnss::Fix>(got.events[i]) || slam::eventTime(got.events[i]) != ds.frames[3].t_ns) continue;
    REQUIRE(i + 1 < got.events.size());
    CHECK(std::holds_alternative<slam::StereoImages>(got.events[i + 1]));
    CHECK(std::holds_alternative<imu::ImuSampled>(got.events[i - 1]));
  }

  slam::AslSourceOptions off;
  off.disable_gnss = true;
  CHECK(drain(*std::make_unique<slam::AslSource>(d, off)).gnss == 0);

  slam::AslSourceOptions other;
  other.gnss_file = d / "no_such_gnss.csv";
  CHECK_THROWS_WITH(slam::AslSource(d, other), Catch::Contains("no_such_gnss.csv") && Catch::Contains("no such file"));

  std::ofstream(d / "gnss.csv", std::ios::app) << "1,2,3\n";
  CHECK_THROWS_WITH(slam::AslSource(d), Catch::Contains((d / "gnss.csv").string() + ":5:"));
}

TEST_CASE("AslSource: a folder without images is an error naming it", "[asl_source]") {
  CHECK_THROWS_AS(slam::AslSource("/nonexistent/furrow_asl"), InvalidInput);
}
