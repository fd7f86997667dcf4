// The furrow-eval command line through runCli (what the executable runs): ape/rpe text and JSON
// on the real KITTI data, plots (SVG + PNG written), the paper-style table, GeoJSON/KML export,
// the recovery after outages, help and error exit codes.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "furrow/eval/cli.hpp"
#include "furrow/common/error.hpp"
#include "furrow/eval/export.hpp"
#include "furrow/eval/plot.hpp"
#include "furrow/gnss/enu.hpp"
#include "json_number.hpp"
#include "read_file.hpp"

using namespace furrow::eval;
using furrow::test::jsonNumber;
using furrow::test::readFile;

namespace {

const std::string kEvo = std::string(FURROW_SHARED_DATA_DIR "/evo/");

struct Run {
  int code;
  std::string out, err;
};
Run run(const std::vector<std::string>& args) {
  std::ostringstream o, e;
  const int c = runCli(args, o, e);
  return {c, o.str(), e.str()};
}

std::filesystem::path tmpDir() {
  const auto d = std::filesystem::temp_directory_path() / "furrow_test_eval_cli";
  std::filesystem::create_directories(d);
  return d;
}

std::string write(const std::string& name, const std::string& text) {
  const std::string p = (tmpDir() / name).string();
  std::ofstream(p) << text;
  return p;
}

}  // namespace

TEST_CASE("furrow-eval ape and rpe on KITTI 00 match evo", "[eval][cli]") {
  const Run a = run({"ape", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt", "--ref-format",
                     "kitti", "--est-format", "kitti", "--align", "se3", "--json"});
  REQUIRE(a.code == 0);
  CHECK(a.err.empty());
  CHECK(std::count(a.out.begin(), a.out.end(), '\n') == 1);  // one JSON object, one line
  CHECK(jsonNumber(a.out, "rmse") == Approx(1.3034497145650266).epsilon(1e-6));
  CHECK(jsonNumber(a.out, "median") == Approx(1.065624769555848).epsilon(1e-6));
  CHECK(jsonNumber(a.out, "sse") == Approx(7715.073440292808).epsilon(1e-6));
  CHECK(jsonNumber(a.out, "pairs") == 4541);

  const Run r = run({"rpe", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt", "--delta", "10",
                     "--delta-unit", "m", "--json"});
  REQUIRE(r.code == 0);
  CHECK(jsonNumber(r.out, "rmse") == Approx(0.22626134329310163).epsilon(1e-6));
  CHECK(jsonNumber(r.out, "max") == Approx(1.2722090778658726).epsilon(1e-6));
  CHECK(jsonNumber(r.out, "std") == Approx(0.1504238127053164).epsilon(1e-6));

  // Text output: the evo-style table.
  const Run t = run({"ape", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt"});
  REQUIRE(t.code == 0);
  CHECK(t.out.find("SE(3) Umeyama alignment") != std::string::npos);
  CHECK(t.out.find("rmse  1.303450") != std::string::npos);
  CHECK(t.out.find("pairs  4541") != std::string::npos);
}

TEST_CASE("furrow-eval plots write SVG and PNG", "[eval][cli][plot]") {
  const std::string prefix = (tmpDir() / "kitti").string();
  for (const char* ext : {"_traj.svg", "_traj.png", "_error.svg", "_error.png"}) std::filesystem::remove(prefix + ext);
  const Run a = run({"ape", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt", "--plot", prefix,
                     "--json"});
  REQUIRE(a.code == 0);
  for (const char* ext : {"_traj.svg", "_error.svg"}) {
    const std::string svg = readFile(prefix + ext);
    CHECK(svg.find("<svg") != std::string::npos);
    CHECK(svg.size() > 10000);
  }
  for (const char* ext : {"_traj.png", "_error.png"}) {
    const std::string png = readFile(prefix + ext);
    REQUIRE(png.size() > 1000);
    CHECK(png.substr(1, 3) == "PNG");
  }
  // Several estimates in one top view.
  const std::string multi = (tmpDir() / "multi").string();
  const Run p = run({"plot", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt", "--est",
                     kEvo + "KITTI_00_ORB.txt", "--label", "ORB-SLAM2 se3", "--label", "ORB-SLAM2 again", "--out", multi,
                     "--title", "KITTI 00"});
  REQUIRE(p.code == 0);
  CHECK(p.out.find(multi + ".svg") != std::string::npos);
  CHECK(std::filesystem::file_size(multi + ".png") > 1000);
  CHECK(readFile(multi + ".svg").find("<svg") != std::string::npos);
  CHECK(run({"plot", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt", "--label", "a", "--label",
             "b", "--out", multi})
            .code == kExitUsage);
}

TEST_CASE("furrow-eval table: mean (std), best in bold, change against a baseline", "[eval][cli][table]") {
  const std::string csv = write("runs.csv",
                                "method,sequence,ate_m\n"
                                "ORB-SLAM3,seq01,0.40\n"
                                "ORB-SLAM3,seq01,0.60\n"
                                "GNSS-SI,seq01,0.20\n"
                                "GNSS-SI,seq01,0.30\n"
                                "ORB-SLAM3,seq02,1.00\n"
                                "ORB-SLAM3,seq02,lost\n"
                                "GNSS-SI,seq02,1.50\n"
                                "GNSS-SI,seq02,1.50\n");
  const Run t = run({"table", "--results", csv, "--baseline", "ORB-SLAM3", "--digits", "3"});
  REQUIRE(t.code == 0);
  const std::string& md = t.out;
  CHECK(md.find("| Sequence | ORB-SLAM3 | GNSS-SI | GNSS-SI vs ORB-SLAM3 |") != std::string::npos);
  // seq01: ORB 0.500 (0.141), GNSS 0.250 (0.071) best, -50 %.
  CHECK(md.find("| seq01 | 0.500 (0.141) | **0.250 (0.071)** | -50.0 % |") != std::string::npos);
  // seq02: ORB 1.000 from one good run of two (lost run shown), GNSS 1.500, +50 %.
  CHECK(md.find("| seq02 | **1.000 (0.000)** [1/2 lost] | 1.500 (0.000) | +50.0 % |") != std::string::npos);
  CHECK(md.find("| *mean* | **0.750** | 0.875 | +16.7 % |") != std::string::npos);
  const std::string bad = write("bad.csv", "a,b\n");
  const Run e = run({"table", "--results", bad});
  CHECK(e.code == kExitDataError);
  CHECK(e.err.find(bad + ":1:") != std::string::npos);
  CHECK(run({"table", "--results", csv, "--baseline", "nobody"}).code == kExitDataError);
}

TEST_CASE("furrow-eval export to GeoJSON and KML through the ENU anchor", "[eval][cli][export]") {
  // 3 poses in ENU: origin, 100 m east, 100 m east + 50 m north.
  const std::string traj = write("enu.tum",
                                 "0 0 0 0 0 0 0 1\n"
                                 "1 100 0 0 0 0 0 1\n"
                                 "2 100 50 0 0 0 0 1\n");
  const std::string gj = (tmpDir() / "t.geojson").string(), kml = (tmpDir() / "t.kml").string();
  const Run r = run({"export", "--traj", traj, "--name", "run <1>", "--anchor", "-33.0,-60.65,30", "--geojson", gj,
                     "--kml", kml});
  REQUIRE(r.code == 0);
  const std::string g = readFile(gj);
  CHECK(g.find("\"type\":\"FeatureCollection\"") != std::string::npos);
  CHECK(g.find("\"name\":\"run <1>\"") != std::string::npos);
  CHECK(g.find("[-60.650000000,-33.000000000,30.000]") != std::string::npos);  // lon, lat, h
  CHECK(g.find("\"path_length_m\":150.000") != std::string::npos);
  const std::string k = readFile(kml);
  CHECK(k.find("<name>run &lt;1&gt;</name>") != std::string::npos);
  CHECK(k.find("-60.650000000,-33.000000000,30.000") != std::string::npos);
  // The exported east point lies 100 m east of the anchor.
  const furrow::gnss::LocalEnu enu(parseAnchor("-33.0,-60.65,30"));
  const std::regex re("\\[(-60\\.64[0-9]+),(-3[23]\\.[0-9]+),([0-9.]+)\\]");
  std::smatch m;
  REQUIRE(std::regex_search(g, m, re));
  const auto p = enu.toEnu(furrow::gnss::Geodetic{std::stod(m[2]), std::stod(m[1]), std::stod(m[3])});
  CHECK(p.x() == Approx(100.0).margin(1e-3));
  CHECK(p.y() == Approx(0.0).margin(1e-3));
  CHECK(run({"export", "--traj", traj, "--anchor", "-33.0,-60.65", "--kml", kml}).code == kExitDataError);
  CHECK(run({"export", "--traj", traj, "--anchor", "-33.0,-60.65,30"}).code == kExitUsage);
}

TEST_CASE("furrow-eval help and errors", "[eval][cli]") {
  const Run h = run({"--help"});
  CHECK(h.code == 0);
  for (const char* s : {"ape", "rpe", "plot", "recovery", "table", "export", "--ref-format", "--align", "--max-dt",
                        "--delta-unit", "--json", "--outage", "--gaps"})
    CHECK(h.out.find(s) != std::string::npos);
  CHECK(run({}).code == kExitUsage);
  CHECK(run({"frobnicate"}).code == kExitUsage);
  const Run unk = run({"ape", "--ref", "a", "--est", "b", "--colour", "red"});
  CHECK(unk.code == kExitUsage);
  CHECK(unk.err.find("--colour") != std::string::npos);
  CHECK(run({"ape", "--ref", "a"}).code == kExitUsage);  // --est missing
  CHECK(run({"rpe", "--ref", "a", "--est", "b"}).code == kExitUsage);  // --delta missing
  const Run missing = run({"ape", "--ref", "/nonexistent/gt.txt", "--est", "/nonexistent/est.txt"});
  CHECK(missing.code == kExitDataError);
  CHECK(missing.err.find("/nonexistent/gt.txt") != std::string::npos);
  const Run badalign = run({"ape", "--ref", kEvo + "KITTI_00_gt.txt", "--est", kEvo + "KITTI_00_ORB.txt", "--align",
                            "affine"});
  CHECK(badalign.code == kExitDataError);
  CHECK(badalign.err.find("unknown alignment") != std::string::npos);
  CHECK(run({"ape", "--ref", "a", "--est", "b", "--max-dt", "abc"}).code == kExitUsage);
}

TEST_CASE("plot edge cases: far coordinates, one point, nothing to draw", "[eval][plot]") {
  const std::string prefix = (tmpDir() / "edge").string();
  PlotStyle st;
  st.png_scale = 1.0;
  // Metre-scale motion 1e12 m from the origin: ticks cannot be resolved, still no hang or crash.
  Series far{"far", {}};
  for (int i = 0; i < 10; ++i) far.points.emplace_back(1e12 + 0.1 * i, 1e12, 0.0);
  CHECK(plotTopView(far, {}, Plane::kXY, st, prefix).size() == 2);
  CHECK(std::filesystem::file_size(prefix + ".png") > 100);
  // A single point, and a series with a NaN among valid points.
  Series one{"one", {Eigen::Vector3d(1, 2, 3)}};
  Series holes{"holes", {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d(1, 1, 0)}};
  CHECK_NOTHROW(plotTopView(one, {holes}, Plane::kAuto, st, prefix));
  CHECK_THROWS_AS(plotTopView(Series{}, {}, Plane::kAuto, st, prefix), furrow::InvalidInput);
  const ErrorStats s{1, 1, 1, 0, 1, 1, 1, 1};
  CHECK_NOTHROW(plotErrorOverTime({5.0}, {1.0}, s, "m", st, prefix + "_err"));
  CHECK_THROWS_AS(plotErrorOverTime({}, {}, s, "m", st, prefix + "_err"), furrow::InvalidInput);
  CHECK_THROWS_AS(plotTopView(one, {}, Plane::kXY, st, "/nonexistent/dir/plot"), furrow::Error);
}

TEST_CASE("furrow-eval with position-only ground truth, offsets and the aligned output", "[eval][cli]") {
  // Rosario-style ground truth "t x y z" and a TUM estimate 0.55 s late, yawed by 30 deg.
  std::string gt, est;
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  char buf[160];
  for (int i = 0; i < 200; ++i) {
    const double t = 100.0 + 0.1 * i, x = 0.5 * i, y = 3.0 * std::sin(0.05 * i), z = 0.01 * i;
    std::snprintf(buf, sizeof buf, "%.3f %.6f %.6f %.6f\n", t, x, y, z);
    gt += buf;
    std::snprintf(buf, sizeof buf, "%.3f %.6f %.6f %.6f 0 0 0 1\n", t + 0.55, c * x - s * y + 7, s * x + c * y - 1, z);
    est += buf;
  }
  const std::string gt_path = write("gt_xyz.txt", gt), est_path = write("est_yaw.tum", est);
  // Without the offset no stamps are within 10 ms (the nearest are 50 ms apart).
  CHECK(run({"ape", "--ref", gt_path, "--est", est_path}).code == kExitDataError);
  const std::string aligned = (tmpDir() / "aligned.tum").string();
  const Run a = run({"ape", "--ref", gt_path, "--est", est_path, "--offset", "-0.55", "--align", "posyaw", "--n-align",
                     "50", "--save-aligned", aligned, "--json"});
  REQUIRE(a.code == 0);
  CHECK(jsonNumber(a.out, "pairs") == 200);
  CHECK(jsonNumber(a.out, "align_pairs") == 50);
  CHECK(jsonNumber(a.out, "max") < 1e-5);
  // The aligned estimate lies on the ground truth (first line: t = 100.55, at x = y = z = 0).
  const std::string aligned_text = readFile(aligned);
  const std::string first = aligned_text.substr(0, aligned_text.find('\n'));
  std::istringstream in(first);
  double t = 0, x = 1, y = 1, z = 1;
  in >> t >> x >> y >> z;
  CHECK(t == Approx(100.55));
  CHECK(std::abs(x) < 1e-5);
  CHECK(std::abs(y) < 1e-5);
  // RPE needs orientation in the ground truth: refused with a clear message.
  const Run r = run({"rpe", "--ref", gt_path, "--est", est_path, "--offset", "-0.55", "--delta", "5"});
  CHECK(r.code == kExitDataError);
  CHECK(r.err.find("orientation") != std::string::npos);
}

TEST_CASE("furrow-eval recovery: outages given or found in a sensor's stamps", "[eval][cli][recovery]") {
  // Reference along x from t = 1000 s at 10 Hz; the estimate is off in y by 0.05 m, rising to
  // 0.25 m over the outage [40, 60) s after the start, then 0.05 + 0.2 exp(-(t - 60) / 2): back
  // within 1.25 * 0.05 + 0.02 m from 63.7 s (as the metrics test, here through the files).
  std::ostringstream ref, est, fixes;
  ref.precision(12);
  est.precision(12);
  fixes << "# t_ns,lat,lon,h\n";
  for (int i = 0; i <= 1000; ++i) {
    const double t = 0.1 * i;
    const double e = t < 40 ? 0.05 : t < 60 ? 0.05 + 0.2 * (t - 40) / 20 : 0.05 + 0.2 * std::exp(-(t - 60) / 2);
    ref << 1000 + t << ' ' << t << " 0 0 0 0 0 1\n";
    est << 1000 + t << ' ' << t << ' ' << e << " 0 0 0 0 1\n";
    if (i % 2 == 0 && (t < 40 || t >= 60)) fixes << (1000000 + 100 * i) * 1000000LL << ",0,0,0\n";
  }
  const std::string r = write("rec_ref.tum", ref.str()), e = write("rec_est.tum", est.str());
  const Run given = run({"recovery", "--ref", r, "--est", e, "--align", "none", "--outage", "40:20", "--json"});
  REQUIRE(given.code == 0);
  CHECK(jsonNumber(given.out, "from_s") == Approx(40.0));
  CHECK(jsonNumber(given.out, "level_m") == Approx(0.05));
  CHECK(jsonNumber(given.out, "peak_m") == Approx(0.25));
  CHECK(jsonNumber(given.out, "recovery_s") == Approx(3.7).margin(1e-6));
  CHECK(given.out.find("\"recovered\":true") != std::string::npos);
  const Run found =
      run({"recovery", "--ref", r, "--est", e, "--align", "none", "--gaps", write("rec_gnss.csv", fixes.str())});
  REQUIRE(found.code == 0);
  CHECK(found.out.find("recovery after 1 outage(s)") != std::string::npos);
  CHECK(found.out.find("39.80    20.20") != std::string::npos);  // from the last fix before the gap
  CHECK(found.out.find("3.70") != std::string::npos);
  // A hold longer than what is left of the run: not recovered.
  const Run none = run({"recovery", "--ref", r, "--est", e, "--align", "none", "--outage", "40:20", "--hold", "50"});
  REQUIRE(none.code == 0);
  CHECK(none.out.find("none") != std::string::npos);

  // A found gap past the trajectory's end is reported as skipped, the others measured.
  const Run tail = run({"recovery", "--ref", r, "--est", e, "--align", "none", "--gaps",
                        write("rec_gnss_tail.csv", fixes.str() + "1120000000000,0,0,0\n"), "--json"});
  REQUIRE(tail.code == 0);
  CHECK(tail.out.find("\"skipped\":\"no pose after it\"") != std::string::npos);
  CHECK(tail.out.find("\"recovery_s\":3.7") != std::string::npos);

  CHECK(run({"recovery", "--ref", r, "--est", e}).code == kExitUsage);  // no outage
  CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", "40:20", "--min-gap", "3"}).code == kExitUsage);
  CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", "40:20", "--hold", "0"}).code == kExitUsage);
  CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", "40:20", "--rel", "-1"}).code == kExitUsage);
  CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", "40:20", "--plot", "/tmp/x"}).code == kExitUsage);
  CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", "40:20", "--n-align", "2.5"}).code == kExitUsage);
  CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", "40:20", "--gaps", r}).code == kExitUsage);
  for (const char* bad : {"40", "40:", ":20", "40:0", "40:-3", "a:20", "40:20x"})
    CHECK(run({"recovery", "--ref", r, "--est", e, "--outage", bad}).code == kExitUsage);
  const Run badcsv = run({"recovery", "--ref", r, "--est", e, "--gaps", write("rec_bad.csv", "12,0\nabc,1\n")});
  CHECK(badcsv.code == kExitDataError);
  CHECK(badcsv.err.find("rec_bad.csv:2") != std::string::npos);
  const Run late = run({"recovery", "--ref", r, "--est", e, "--outage", "95:20"});
  CHECK(late.code == kExitDataError);
  CHECK(late.err.find("no pose after") != std::string::npos);
}
