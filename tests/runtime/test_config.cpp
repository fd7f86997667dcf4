// Rig configuration: the shipped configs load; every kind of bad key is an error naming it.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <regex>

#include "furrow/common/error.hpp"
#include "furrow/slam/config.hpp"

namespace fs = std::filesystem;
using namespace furrow;

namespace {
const fs::path kConfigs = fs::path(FURROW_SOURCE_DIR) / "configs";

std::string readAll(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
// Writes the Rosario config with `from` replaced by `to` and returns its path.
fs::path variant(const std::string& tag, const std::string& from, const std::string& to) {
  std::string text = readAll(kConfigs / "rosario.yaml");
  const auto pos = text.find(from);
  REQUIRE(pos != std::string::npos);
  text.replace(pos, from.size(), to);
  const fs::path out = fs::temp_directory_path() / ("furrow_cfg_" + tag + ".yaml");
  std::ofstream(out) << text;
  return out;
}
}  // namespace

TEST_CASE("shipped rig configs load with the documented values", "[config]") {
  const auto r = slam::loadRigConfig(kConfigs / "rosario.yaml");
  CHECK(r.width == 672);
  CHECK(r.height == 376);
  CHECK(r.left.fx == 347.6564);
  CHECK(r.baseline_m * r.left.fx == Approx(41.2733));
  CHECK(r.rectified());
  CHECK(r.T_B_C.rotationMatrix()(0, 1) == Approx(-0.99390817).epsilon(1e-6));
  CHECK(r.T_B_C.translation().z() == Approx(0.02651249));
  CHECK(r.imu_rate_hz == 142);
  CHECK(r.lever_arm_m.x() == Approx(0.22183));
  CHECK(r.orb.n_features == 1200);

  const auto e = slam::loadRigConfig(kConfigs / "euroc.yaml");
  CHECK_FALSE(e.rectified());
  REQUIRE(e.T_c1_c2.has_value());
  CHECK(e.T_c1_c2->translation().x() == Approx(0.110074).margin(1e-5));
  CHECK(e.right.fx == 457.587);
  CHECK(e.left.k1 == Approx(-0.28340811));
}

TEST_CASE("bad rig configs are errors naming the key and line", "[config]") {
  CHECK_THROWS_WITH(slam::loadRigConfig("/nonexistent.yaml"), Catch::Contains("cannot open"));
  // unknown key
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("unknown", "Camera.fps: 15", "Camera.fps: 15\nCamera.fsp: 15")),
                    Catch::Contains("'Camera.fsp'") && Catch::Contains("unknown key") && Catch::Contains(".yaml:"));
  // wrong type
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("type", "Camera.fps: 15", "Camera.fps: fast")),
                    Catch::Contains("'Camera.fps'") && Catch::Contains("number"));
  // missing required key
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("missing", "IMU.NoiseGyro: 2.9e-4\n", "")),
                    Catch::Contains("IMU.NoiseGyro"));
  // wrong units: baseline in millimetres, IMU rate in kHz, gyro noise in deg
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("mm", "Camera.bf: 41.2733", "Stereo.b: 118.7")),
                    Catch::Contains("Stereo.b") && Catch::Contains("units"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("khz", "IMU.Frequency: 142", "IMU.Frequency: 0.142")),
                    Catch::Contains("IMU.Frequency"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("deg", "IMU.NoiseGyro: 2.9e-4", "IMU.NoiseGyro: 0.9")),
                    Catch::Contains("IMU.NoiseGyro"));
  // not a rotation
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("rot", "0.00947144, -0.99390817", "0.5, -0.99390817")),
                    Catch::Contains("IMU.T_b_c1") && Catch::Contains("rotation"));
  // NaN
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("nan", "Camera1.cx: 339.3758", "Camera1.cx: .nan")),
                    Catch::Contains("Camera1.cx"));
  // duplicate key
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("dup", "Camera.fps: 15", "Camera.fps: 15\nCamera.fps: 15")),
                    Catch::Contains("twice"));
  // malformed YAML
  CHECK_THROWS_AS(slam::loadRigConfig(variant("yaml", "Camera.fps: 15", "Camera.fps: [15")), InvalidInput);
  // R_A0W refit: 0 (held) or a growth factor of at least 1.05
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("regrow", "Camera.fps: 15", "Camera.fps: 15\nGNSS.realign_growth: 1.01")),
                    Catch::Contains("GNSS.realign_growth"));
  CHECK(slam::loadRigConfig(variant("regrow_ok", "Camera.fps: 15", "Camera.fps: 15\nGNSS.realign_growth: 1.25"))
            .gnss_realign_growth == 1.25);
  CHECK(slam::loadRigConfig(variant("regrow_def", "Camera.fps: 15", "Camera.fps: 15")).gnss_realign_growth == 0.0);
  {
    const auto def = slam::loadRigConfig(variant("anchor_def", "Camera.fps: 15", "Camera.fps: 15"));
    CHECK(def.gnss_anchor_prior == slam::GnssAnchorPrior::kFilter);
    const auto f = slam::loadRigConfig(variant("anchor_f", "Camera.fps: 15",
                                               "Camera.fps: 15\nGNSS.anchor_prior: filter\nGNSS.drift_v_m_per_sqrt_s: 0.02"));
    CHECK(f.gnss_anchor_prior == slam::GnssAnchorPrior::kFilter);
    CHECK(f.gnss_drift_v_m == 0.02);
    CHECK(f.gnss_drift_h_m == def.gnss_drift_h_m);
  }
  CHECK(slam::loadRigConfig(variant("anchor_h", "Camera.fps: 15", "Camera.fps: 15\nGNSS.anchor_prior: held")).gnss_anchor_prior ==
        slam::GnssAnchorPrior::kHeld);
  CHECK(slam::loadRigConfig(variant("anchor_x", "Camera.fps: 15", "Camera.fps: 15\nGNSS.anchor_prior: fixed")).gnss_anchor_prior ==
        slam::GnssAnchorPrior::kFixedSigma);
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("anchor_bad", "Camera.fps: 15", "Camera.fps: 15\nGNSS.anchor_prior: rigid")),
                    Catch::Contains("GNSS.anchor_prior"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("drift_bad", "Camera.fps: 15", "Camera.fps: 15\nGNSS.drift_yaw_rad_per_sqrt_s: -1")),
                    Catch::Contains("GNSS.drift_yaw_rad_per_sqrt_s"));
  // The scale of the correction: 0 switches it off; negative or NaN is an error.
  CHECK(slam::loadRigConfig(variant("scale_off", "Camera.fps: 15", "Camera.fps: 15\nGNSS.drift_scale_per_sqrt_s: 0")).gnss_drift_scale == 0.0);
  CHECK(slam::loadRigConfig(variant("scale_on", "Camera.fps: 15", "Camera.fps: 15\nGNSS.drift_scale_per_sqrt_s: 0.002")).gnss_drift_scale ==
        0.002);
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("scale_bad", "Camera.fps: 15", "Camera.fps: 15\nGNSS.drift_scale_per_sqrt_s: -0.001")),
                    Catch::Contains("GNSS.drift_scale_per_sqrt_s"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("scale_nan", "Camera.fps: 15", "Camera.fps: 15\nGNSS.drift_scale_per_sqrt_s: .nan")),
                    Catch::Contains("GNSS.drift_scale_per_sqrt_s"));
  // The gyro bias random walk the estimator assumes: a multiple (≥ 1) of the sensor's.
  CHECK_FALSE(slam::loadRigConfig(variant("gws_def", "Camera.fps: 15", "Camera.fps: 15")).gyro_walk_scale.has_value());
  CHECK(slam::loadRigConfig(variant("gws_1", "Camera.fps: 15", "Camera.fps: 15\nLocalBA.gyro_walk_scale: 1")).gyro_walk_scale == 1.0);
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("gws_bad", "Camera.fps: 15", "Camera.fps: 15\nLocalBA.gyro_walk_scale: 0.5")),
                    Catch::Contains("LocalBA.gyro_walk_scale"));
  // The receiver's bias state: its model, and only in the anchor filter.
  {
    const auto b = slam::loadRigConfig(variant("bias_on", "Camera.fps: 15",
                                               "Camera.fps: 15\nGNSS.bias_state: 1\nGNSS.bias_sigma_h_m: 0.4\nGNSS.bias_sigma_v_m: 2\nGNSS.bias_tau_s: 90"));
    CHECK(b.gnss_bias_state);
    CHECK(b.gnss_bias_sigma_h_m == 0.4);
    CHECK(b.gnss_bias_sigma_v_m == 2.0);
    CHECK(b.gnss_bias_tau_s == 90.0);
    CHECK(b.gnss_align_min_spread_m == 20.0);  // a drifting receiver's default: a longer path
  }
  CHECK(slam::loadRigConfig(variant("spread_def", "Camera.fps: 15", "Camera.fps: 15")).gnss_align_min_spread_m == 8.0);
  CHECK(slam::loadRigConfig(variant("spread_bias", "Camera.fps: 15", "Camera.fps: 15\nGNSS.bias_state: 1\nGNSS.align_min_spread_m: 12"))
            .gnss_align_min_spread_m == 12.0);
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("bias_held", "Camera.fps: 15", "Camera.fps: 15\nGNSS.bias_state: 1\nGNSS.anchor_prior: held")),
                    Catch::Contains("GNSS.bias_state"));
  // The covariance scale from the innovations: off by default, only in the anchor filter.
  CHECK_FALSE(slam::loadRigConfig(variant("adapt_def", "Camera.fps: 15", "Camera.fps: 15")).gnss_adapt_covariance);
  CHECK(slam::loadRigConfig(variant("adapt_on", "Camera.fps: 15", "Camera.fps: 15\nGNSS.adapt_covariance: 1")).gnss_adapt_covariance);
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("adapt_held", "Camera.fps: 15", "Camera.fps: 15\nGNSS.adapt_covariance: 1\nGNSS.anchor_prior: held")),
                    Catch::Contains("GNSS.adapt_covariance"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("adapt_bad", "Camera.fps: 15", "Camera.fps: 15\nGNSS.adapt_covariance: 2")),
                    Catch::Contains("GNSS.adapt_covariance"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("bias_tau0", "Camera.fps: 15", "Camera.fps: 15\nGNSS.bias_tau_s: 0")),
                    Catch::Contains("GNSS.bias_tau_s"));
  CHECK_THROWS_WITH(slam::loadRigConfig(variant("bias_nan", "Camera.fps: 15", "Camera.fps: 15\nGNSS.bias_sigma_v_m: .nan")),
                    Catch::Contains("GNSS.bias_sigma_v_m"));
}
