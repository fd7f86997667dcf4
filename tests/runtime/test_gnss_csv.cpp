// The strict reader of furrow-sim's gnss.csv: values, a round trip through the generator's
// writer, and every kind of bad line rejected with file:line.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "furrow/common/error.hpp"
#include "furrow/sim/writers.hpp"
#include "furrow/slam/gnss_csv.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {
const char* kHeader =
    "#t_ns,lat_deg,lon_deg,h_ellipsoid_m,cov_ee_m2,cov_en_m2,cov_eu_m2,cov_ne_m2,cov_nn_m2,cov_nu_m2,cov_ue_m2,"
    "cov_un_m2,cov_uu_m2,quality,satellites,hdop";
const char* kGood1 = "1600000000000000000,-33.0349930367,-60.8859958348,25.6468,0.25,0.01,0,0.01,0.36,0,0,0,1.0,2,10,0.50";
const char* kGood2 = "1600000000200000000,-33.0349947296,-60.8859894058,24.8312,0.25,0,0,0,0.25,0,0,0,0.25,4,12,0.80";

fs::path writeFile(const std::string& name, const std::vector<std::string>& lines) {
  const fs::path p = fs::temp_directory_path() / ("furrow_gnss_csv_" + name + ".csv");
  std::ofstream o(p);
  for (const auto& l : lines) o << l << "\n";
  return p;
}
}  // namespace

TEST_CASE("gnss.csv: fields, covariance, quality", "[gnss_csv]") {
  const fs::path p = writeFile("good", {kHeader, kGood1, "", kGood2});
  const auto fixes = slam::loadGnssCsv(p);
  REQUIRE(fixes.size() == 2);
  const gnss::Fix& f = fixes[0];
  CHECK(f.t_ns == 1600000000000000000);
  CHECK(f.lat_deg == -33.0349930367);
  CHECK(f.lon_deg == -60.8859958348);
  CHECK(f.h_ellipsoid_m == 25.6468);
  CHECK(f.cov_enu_m2(0, 0) == 0.25);
  CHECK(f.cov_enu_m2(0, 1) == 0.01);
  CHECK(f.cov_enu_m2(1, 0) == 0.01);
  CHECK(f.cov_enu_m2(1, 1) == 0.36);
  CHECK(f.cov_enu_m2(2, 2) == 1.0);
  CHECK(f.cov_source == gnss::CovarianceSource::kReceiver);
  CHECK(f.quality == gnss::FixQuality::kDgps);
  CHECK(f.satellites == 10);
  CHECK(f.hdop == 0.5);
  CHECK(fixes[1].quality == gnss::FixQuality::kRtkFixed);
  CHECK(fixes[1].t_ns - fixes[0].t_ns == 200000000);
}

TEST_CASE("gnss.csv: round trip through furrow-sim's writer", "[gnss_csv]") {
  std::vector<sim::GnssSample> samples(3);
  for (int i = 0; i < 3; ++i) {
    gnss::Fix& f = samples[i].fix;
    f.t_ns = 1600000000000000000 + i * 200000000LL;
    f.lat_deg = -33.035 + 1e-6 * i;
    f.lon_deg = -60.886 - 2e-6 * i;
    f.h_ellipsoid_m = 25.0 + 0.1 * i;
    f.cov_enu_m2 = Mat3<double>::Identity() * (0.25 + i);
    f.quality = gnss::FixQuality::kSingle;
    f.satellites = 8 + i;
    f.hdop = 0.9;
  }
  samples[1].valid = false;  // a dropout is not written
  const fs::path p = fs::temp_directory_path() / "furrow_gnss_csv_roundtrip.csv";
  sim::writeGnssCsv(p.string(), samples);
  const auto fixes = slam::loadGnssCsv(p);
  REQUIRE(fixes.size() == 2);
  for (int k = 0; k < 2; ++k) {
    const gnss::Fix& want = samples[k == 0 ? 0 : 2].fix;
    CHECK(fixes[k].t_ns == want.t_ns);
    CHECK(fixes[k].lat_deg == Approx(want.lat_deg).margin(1e-10));
    CHECK(fixes[k].lon_deg == Approx(want.lon_deg).margin(1e-10));
    CHECK(fixes[k].h_ellipsoid_m == Approx(want.h_ellipsoid_m).margin(1e-4));
    CHECK((fixes[k].cov_enu_m2 - want.cov_enu_m2).norm() < 1e-6);
    CHECK(fixes[k].satellites == want.satellites);
    CHECK(fixes[k].quality == gnss::FixQuality::kSingle);
  }
}

TEST_CASE("gnss.csv: bad lines name the file and the line", "[gnss_csv]") {
  const std::string base = "1600000000400000000,-33.03,-60.88,25.0,";
  const std::string cov = "0.25,0,0,0,0.25,0,0,0,0.25";
  struct Case {
    const char* name;
    std::string line;
    const char* what;
  };
  const std::vector<Case> cases = {
      {"columns", base + "0.25,0,0,0,0.25,0,0,0,0.25,2,10", "expected 16"},
      {"notnumber", base + cov + ",2,ten,0.5", "satellites: 'ten' is not a number"},
      {"trailing", "1600000000400000000x,-33.03,-60.88,25.0," + cov + ",2,10,0.5", "t_ns"},
      {"nan", "1600000000400000000,nan,-60.88,25.0," + cov + ",2,10,0.5", "lat_deg is not finite"},
      {"nancov", base + "0.25,0,0,0,nan,0,0,0,0.25,2,10,0.5", "cov_nn_m2 is not finite"},
      {"negvar", base + "0.25,0,0,0,0.25,0,0,0,-0.25,2,10,0.5", "negative variance in column cov_uu_m2"},
      {"asym", base + "0.25,0.1,0,0,0.25,0,0,0,0.25,2,10,0.5", "not symmetric"},
      {"lat", "1600000000400000000,-93.0,-60.88,25.0," + cov + ",2,10,0.5", "outside [-90, 90]"},
      {"quality", base + cov + ",9,10,0.5", "quality 9"},
      {"hdop", base + cov + ",2,10,-1", "negative hdop"},
      {"backwards", "1500000000000000000,-33.03,-60.88,25.0," + cov + ",2,10,0.5", "earlier than the previous"},
  };
  for (const auto& c : cases) {
    SECTION(c.name) {
      const fs::path p = writeFile(c.name, {kHeader, kGood1, c.line});
      INFO(c.name);
      CHECK_THROWS_AS(slam::loadGnssCsv(p), InvalidInput);
      CHECK_THROWS_WITH(slam::loadGnssCsv(p), Catch::Contains(p.string() + ":3:") && Catch::Contains(c.what));
    }
  }
  SECTION("time going backwards is a TimeOrderError") {
    const fs::path p = writeFile("order", {kHeader, kGood2, kGood1});
    CHECK_THROWS_AS(slam::loadGnssCsv(p), TimeOrderError);
  }
  SECTION("missing file") {
    CHECK_THROWS_WITH(slam::loadGnssCsv("/nonexistent/furrow/gnss.csv"),
                      Catch::Contains("/nonexistent/furrow/gnss.csv") && Catch::Contains("cannot open"));
  }
}
