// The ASL/EuRoC reader on the real EuRoC V1_01 excerpt and on broken copies of it.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "furrow/common/error.hpp"
#include "furrow/slam/asl_dataset.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {
const fs::path kEuroc = fs::path(FURROW_SHARED_DATA_DIR) / "euroc_v101_micro";

// A writable copy of the dataset's text files (images are not copied; paths are only listed).
fs::path copyText(const std::string& tag) {
  const fs::path dst = fs::temp_directory_path() / ("furrow_asl_" + tag);
  fs::remove_all(dst);
  for (const char* sub : {"cam0", "cam1", "imu0", "state_groundtruth_estimate0"}) {
    fs::create_directories(dst / "mav0" / sub);
    for (const auto& e : fs::directory_iterator(kEuroc / "mav0" / sub))
      if (e.is_regular_file()) fs::copy_file(e.path(), dst / "mav0" / sub / e.path().filename());
  }
  return dst;
}
void appendLine(const fs::path& file, const std::string& line) {
  std::ofstream(file, std::ios::app) << line << "\n";
}
}  // namespace

TEST_CASE("ASL reader loads the real EuRoC V1_01 excerpt", "[asl]") {
  REQUIRE(fs::is_directory(kEuroc));
  const slam::AslDataset ds = slam::loadAslDataset(kEuroc);
  CHECK(ds.frames.size() == 95);
  CHECK(ds.unpaired_frames == 4);  // the excerpt's cam1 has 99 images, cam0 95
  for (const auto& f : ds.frames) {
    CHECK(fs::exists(f.left));
    CHECK(fs::exists(f.right));
  }
  CHECK(ds.cam0.width == 752);
  CHECK(ds.cam0.height == 480);
  CHECK(ds.cam0.fx == Approx(458.654));
  CHECK(ds.cam0.distortion.size() == 4);
  CHECK(ds.cam0.T_B_C.translation().x() == Approx(-0.0216401454975));
  // the two cameras are about 11 cm apart
  CHECK((ds.cam0.T_B_C.translation() - ds.cam1.T_B_C.translation()).norm() == Approx(0.110).margin(0.002));
  // 145.6 s of IMU at 200 Hz
  CHECK(ds.imu_rate_hz == 200.0);
  CHECK(nsToSeconds(ds.imu.back().t_ns - ds.imu.front().t_ns) == Approx(145.6).margin(0.5));
  CHECK(ds.imu.size() > 29000);
  REQUIRE(ds.imu_noise.has_value());
  CHECK(ds.imu_noise->gyro_noise_density == Approx(1.6968e-4));
  // ground truth with biases at camera rate; gravity-magnitude sanity of the first IMU sample
  REQUIRE(ds.ground_truth.size() > 2800);
  CHECK(ds.ground_truth.front().state.b_a.norm() > 0.0);
  CHECK(ds.imu.front().accel.norm() == Approx(9.81).margin(0.2));
}

TEST_CASE("ASL reader rejects broken files with file and line", "[asl]") {
  SECTION("missing folder") {
    CHECK_THROWS_AS(slam::loadAslDataset("/nonexistent/furrow"), InvalidInput);
  }
  SECTION("IMU line with a wrong column count") {
    const fs::path d = copyText("cols");
    appendLine(d / "mav0/imu0/data.csv", "1503715273262142976,0.1,0.2");
    CHECK_THROWS_WITH(slam::loadAslDataset(d), Catch::Contains("imu0/data.csv:") && Catch::Contains("7 columns"));
  }
  SECTION("IMU time going backwards") {
    const fs::path d = copyText("back");
    appendLine(d / "mav0/imu0/data.csv", "1003715273262142976,0,0,0,0,0,9.8");
    CHECK_THROWS_WITH(slam::loadAslDataset(d), Catch::Contains("must increase"));
  }
  SECTION("NaN in the IMU") {
    const fs::path d = copyText("nan");
    appendLine(d / "mav0/imu0/data.csv", "1503715273262142976,nan,0,0,0,0,9.8");
    CHECK_THROWS_WITH(slam::loadAslDataset(d), Catch::Contains("non-finite"));
  }
  SECTION("camera yaml without intrinsics") {
    const fs::path d = copyText("yaml");
    std::ofstream(d / "mav0/cam1/sensor.yaml") << "%YAML:1.0\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\nresolution: [752, 480]\n";
    CHECK_THROWS_WITH(slam::loadAslDataset(d), Catch::Contains("cam1/sensor.yaml") && Catch::Contains("intrinsics"));
  }
  SECTION("unpaired images are counted, not paired") {
    const fs::path d = copyText("unpaired");
    appendLine(d / "mav0/cam0/data.csv", "1503715273262142976,extra.png");
    const auto ds = slam::loadAslDataset(d);
    CHECK(ds.frames.size() == 95);
    CHECK(ds.unpaired_frames == 4 + 1);
  }
}
