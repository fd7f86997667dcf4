// Trajectory readers: every format, auto-detection, real EuRoC ground truth, and bad files
// (wrong column count, NaN, non-monotonic time, empty...) giving errors that name file and line.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>

#include "furrow/common/error.hpp"
#include "furrow/eval/trajectory.hpp"

using namespace furrow;
using namespace furrow::eval;

namespace {

std::string tmpFile(const std::string& name, const std::string& content) {
  const auto dir = std::filesystem::temp_directory_path() / "furrow_test_eval_io";
  std::filesystem::create_directories(dir);
  const std::string p = (dir / name).string();
  std::ofstream(p) << content;
  return p;
}

/// The message of the exception `f` throws (of type E), or "" if it does not throw.
template <typename E, typename F>
std::string messageOf(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("readers: tum, kitti (+times), euroc, xyz and auto-detection", "[eval][io]") {
  const std::string tum = tmpFile("a.tum",
                                  "# t x y z qx qy qz qw\n"
                                  "1.0 1 2 3 0 0 0 1\n"
                                  "\n"
                                  "1.5 2 2 3 0 0 0.7071067811865476 0.7071067811865476\n"
                                  "2.0 3 2 3 0 0 0 2\n");
  const Trajectory t = readTrajectory(tum);
  REQUIRE(t.size() == 3);
  CHECK(t.has_orientation);
  CHECK(t.has_stamps);
  CHECK(t.t_s[1] == 1.5);
  CHECK(t.position(2).isApprox(Eigen::Vector3d(3, 2, 3)));
  CHECK(t.poses[1].block<3, 3>(0, 0).isApprox(
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix(), 1e-12));
  CHECK(t.poses[2].block<3, 3>(0, 0).isApprox(Eigen::Matrix3d::Identity()));  // quaternion normalised
  CHECK(t.pathLength() == Approx(2.0));

  const std::string kitti = tmpFile("a.kitti", "1 0 0 5 0 1 0 6 0 0 1 7\n0 -1 0 1 1 0 0 2 0 0 1 3\n");
  const Trajectory k = readTrajectory(kitti);
  REQUIRE(k.size() == 2);
  CHECK_FALSE(k.has_stamps);
  CHECK(k.t_s[1] == 1.0);
  CHECK(k.poses[1](0, 1) == -1.0);
  CHECK(k.position(0) == Eigen::Vector3d(5, 6, 7));
  const std::string times = tmpFile("a.times", "0.0\n0.1\n");
  const Trajectory kt = readTrajectory(kitti, Format::kKitti, times);
  CHECK(kt.has_stamps);
  CHECK(kt.t_s[1] == 0.1);

  const std::string xyz = tmpFile("a.xyz", "10.0 1 2 3\n10.2 1.5 2 3\n");
  const Trajectory x = readTrajectory(xyz);
  CHECK_FALSE(x.has_orientation);
  CHECK(x.size() == 2);

  const Trajectory e = readTrajectory(std::string(FURROW_SHARED_DATA_DIR
                                      "/euroc_v101_micro/mav0/state_groundtruth_estimate0/groundtruth_at_camera_rate.csv"));
  CHECK(e.size() > 1000);
  CHECK(e.has_orientation);
  CHECK(e.t_s.front() == Approx(1403715273.262142976).margin(1e-6));
  CHECK(e.position(0).isApprox(Eigen::Vector3d(0.878895, 2.1834, 0.948427)));
  // First row's quaternion (w x y z) = (0.069433, -0.824237, -0.106942, -0.551702).
  const Eigen::Quaterniond q(Eigen::Matrix3d(e.poses[0].block<3, 3>(0, 0)));
  CHECK(std::abs(q.dot(Eigen::Quaterniond(0.069433, -0.824237, -0.106942, -0.551702).normalized())) ==
        Approx(1.0).margin(1e-9));

  CHECK(parseFormat("tum") == Format::kTum);
  CHECK_THROWS_AS(parseFormat("csv"), InvalidInput);

  // writeTum round trip.
  const std::string out = (std::filesystem::temp_directory_path() / "furrow_test_eval_io" / "w.tum").string();
  writeTum(out, t);
  const Trajectory back = readTrajectory(out, Format::kTum);
  REQUIRE(back.size() == t.size());
  for (std::size_t i = 0; i < t.size(); ++i) CHECK(back.poses[i].isApprox(t.poses[i], 1e-8));
}

TEST_CASE("bad trajectory files give errors naming file and line", "[eval][io]") {
  const std::string cols = tmpFile("cols.tum", "1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n");
  std::string m = messageOf<InvalidInput>([&] { readTrajectory(cols, Format::kTum); });
  CHECK(m.find(cols + ":2:") != std::string::npos);
  CHECK(m.find("expected 8 columns") != std::string::npos);
  CHECK(m.find("got 7") != std::string::npos);

  const std::string nan = tmpFile("nan.tum", "# header\n1 0 0 0 0 0 0 1\n2 nan 0 0 0 0 0 1\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(nan); });
  CHECK(m.find(nan + ":3:") != std::string::npos);
  CHECK(m.find("non-finite") != std::string::npos);

  const std::string word = tmpFile("word.xyz", "1 0 0 0\n2 0 zero 0\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(word); });
  CHECK(m.find(word + ":2:") != std::string::npos);
  CHECK(m.find("column 3") != std::string::npos);

  const std::string back = tmpFile("back.tum", "1 0 0 0 0 0 0 1\n3 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n");
  m = messageOf<TimeOrderError>([&] { readTrajectory(back); });
  CHECK(m.find(back + ":3:") != std::string::npos);
  CHECK(m.find("not after") != std::string::npos);
  const std::string dup = tmpFile("dup.xyz", "1 0 0 0\n1 0 0 0\n");
  CHECK_THROWS_AS(readTrajectory(dup), TimeOrderError);

  const std::string empty = tmpFile("empty.tum", "# only a comment\n\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(empty); });
  CHECK(m.find(empty) != std::string::npos);
  CHECK(m.find("no poses") != std::string::npos);

  m = messageOf<InvalidInput>([&] { readTrajectory("/nonexistent/furrow.tum"); });
  CHECK(m.find("/nonexistent/furrow.tum: cannot open") != std::string::npos);

  const std::string zeroq = tmpFile("zq.tum", "1 0 0 0 0 0 0 0\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(zeroq); });
  CHECK(m.find(":1: zero quaternion") != std::string::npos);

  const std::string odd = tmpFile("odd.txt", "1 2 3 4 5\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(odd); });
  CHECK(m.find("cannot tell the format") != std::string::npos);

  const std::string kitti = tmpFile("k.kitti", "1 0 0 5 0 1 0 6 0 0 1 7\n1 0 0 5 0 1 0 6 0 0 1 8\n");
  const std::string times = tmpFile("k.times", "0.0\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(kitti, Format::kKitti, times); });
  CHECK(m.find("1 stamps for 2 poses") != std::string::npos);
  const std::string times_back = tmpFile("kb.times", "0.5\n0.2\n");
  CHECK_THROWS_AS(readTrajectory(kitti, Format::kKitti, times_back), TimeOrderError);
  CHECK_THROWS_AS(readTrajectory(cols, Format::kTum, times), InvalidInput);

  const std::string euroc_short = tmpFile("e.csv", "#t,x\n1000,1,2,3,1,0,0\n");
  m = messageOf<InvalidInput>([&] { readTrajectory(euroc_short); });
  CHECK(m.find(euroc_short + ":2:") != std::string::npos);
}
