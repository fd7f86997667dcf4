// MPU-9250 driver against an emulated chip: configuration, SI units, timing from the interrupt
// edges, lost edges, FIFO overflow, bus errors and a brown-out.
#include <catch2/catch.hpp>

#include "fake_mpu9250.hpp"

using namespace furrow::drivers::imu;
using fakeimu::FakeMpu9250;

namespace {

struct Run {
  std::vector<ImuSample> samples;
  void poll(Mpu9250& d, int n, int timeout_ms = 50) {
    for (int i = 0; i < n; ++i) d.poll(timeout_ms, samples);
  }
};

// mean edge latency of the fake: samples are dated at the interrupt, i.e. this late
constexpr double kMeanLatencyNs = 30'000 + 10'000;

}  // namespace

TEST_CASE("init: identification, reset, configuration registers", "[imu]") {
  FakeMpu9250 chip;
  Mpu9250Config cfg;
  cfg.rate_hz = 200;
  cfg.gyro_range = GyroRange::k1000dps;
  cfg.accel_range = AccelRange::k8g;
  cfg.gyro_dlpf = 3;
  cfg.accel_dlpf = 2;
  Mpu9250 imu(chip, chip, cfg);
  imu.init();
  CHECK(imu.whoAmI() == 0x71);
  CHECK(chip.regValue(reg::kSmplrtDiv) == 4);  // 1 kHz / (1 + 4) = 200 Hz
  CHECK(chip.regValue(reg::kConfig) == 0x43);
  CHECK(chip.regValue(reg::kGyroConfig) == 0x10);
  CHECK(chip.regValue(reg::kAccelConfig) == 0x10);
  CHECK(chip.regValue(reg::kAccelConfig2) == 0x02);
  CHECK(chip.regValue(reg::kFifoEn) == 0xF8);
  CHECK(chip.regValue(reg::kIntEnable) == 0x11);
  CHECK(chip.regValue(reg::kUserCtrl) == 0x40);
  CHECK(chip.regValue(reg::kPwrMgmt1) == 0x01);
  CHECK(imu.nominalPeriodS() == Approx(0.005));
  CHECK(imu.gyroScale() == Approx(M_PI / 180.0 / 32.8));
  CHECK(imu.accelScale() == Approx(9.80665 / 4096.0));

  FakeMpu9250 m9255;
  m9255.who_am_i = 0x73;
  Mpu9250 imu2(m9255, m9255);
  CHECK_NOTHROW(imu2.init());
  CHECK(imu2.whoAmI() == 0x73);
  FakeMpu9250 other;
  other.who_am_i = 0x68;  // an MPU-6050
  Mpu9250 imu3(other, other);
  CHECK_THROWS_WITH(imu3.init(), Catch::Contains("WHO_AM_I is 0x68"));
  Mpu9250Config bad;
  bad.rate_hz = 2000;
  CHECK_THROWS_AS(Mpu9250(chip, chip, bad), furrow::InvalidInput);
  bad = {};
  bad.gyro_dlpf = 0;  // 8 kHz internal rate: the divider would not apply
  CHECK_THROWS_AS(Mpu9250(chip, chip, bad), furrow::InvalidInput);
}

TEST_CASE("samples in SI units, time stamps from the estimated period", "[imu]") {
  FakeMpu9250 chip;
  chip.clock_error = 0.008;  // the chip runs 0.8 % slow
  Mpu9250 imu(chip, chip);   // 200 Hz, ±500 °/s, ±4 g
  imu.init();
  Run run;
  run.poll(imu, 600);  // 3 s
  REQUIRE(run.samples.size() == chip.samples_written);
  REQUIRE(run.samples.size() > 550);
  CHECK(imu.stats().lost_edges == 0);
  CHECK(imu.stats().fifo_overflows == 0);
  // the period estimate converges to the chip's true period, not the nominal one
  CHECK(imu.periodEstimateS() == Approx(chip.truePeriodNs() * 1e-9).epsilon(2e-4));
  double worst_dt = 0, worst_gyro = 0, worst_acc = 0;
  for (std::size_t i = 200; i < run.samples.size(); ++i) {  // after one second of convergence
    const auto& s = run.samples[i];
    const double t_true = chip.sample_times[i];
    worst_dt = std::max(worst_dt, std::abs(s.t_ns - t_true - kMeanLatencyNs));
    const auto g = chip.truth.gyro_rad_s(t_true * 1e-9);
    const auto a = chip.truth.accel_m_s2(t_true * 1e-9);
    worst_gyro = std::max(worst_gyro, (s.gyro_rad_s - g).cwiseAbs().maxCoeff());
    worst_acc = std::max(worst_acc, (s.accel_m_s2 - a).cwiseAbs().maxCoeff());
    CHECK_FALSE(s.gyro_saturated);
    CHECK_FALSE(s.accel_saturated);
    if (i > 0) CHECK(s.t_ns > run.samples[i - 1].t_ns);
  }
  CHECK(worst_dt < 15'000);                       // < 15 µs from the true time + mean latency
  CHECK(worst_gyro <= 0.5 * imu.gyroScale() + 1e-12);  // quantisation only
  CHECK(worst_acc <= 0.5 * imu.accelScale() + 1e-12);
  CHECK(run.samples.back().temp_c == Approx(31.5).margin(0.002));
}

TEST_CASE("lost edges are counted and do not disturb the time line", "[imu]") {
  FakeMpu9250 chip;
  chip.edge_loss = 0.1;
  Mpu9250 imu(chip, chip);
  imu.init();
  Run run;
  run.poll(imu, 600);
  REQUIRE(run.samples.size() + 2 >= chip.samples_written);  // the newest may still be in the FIFO
  CHECK(imu.stats().lost_edges + 2 >= chip.edges_lost);
  CHECK(imu.stats().lost_edges <= chip.edges_lost);
  CHECK(chip.edges_lost > 30);
  double worst_dt = 0;
  for (std::size_t i = 200; i < run.samples.size(); ++i)
    worst_dt = std::max(worst_dt, std::abs(run.samples[i].t_ns - chip.sample_times[i] - kMeanLatencyNs));
  CHECK(worst_dt < 20'000);
  CHECK(imu.stats().time_resets == 1);  // only the initial one
}

TEST_CASE("FIFO overflow while the host stalls: detected, reset, time line restarted", "[imu]") {
  FakeMpu9250 chip;
  Mpu9250 imu(chip, chip);
  imu.init();
  Run run;
  run.poll(imu, 100);
  const std::size_t before = run.samples.size();
  chip.advanceTo(chip.now_ns + 400'000'000);  // 0.4 s without reading: 80 samples > 36 fit
  REQUIRE(chip.samples_dropped_full > 0);
  run.poll(imu, 200);
  CHECK(imu.stats().fifo_overflows == 1);
  std::size_t gaps = 0;
  for (std::size_t i = before; i < run.samples.size(); ++i) gaps += run.samples[i].after_gap;
  CHECK(gaps == 1);
  // after the gap the times are right again
  const auto& last = run.samples.back();
  CHECK(std::abs(last.t_ns - chip.sample_times.back() - kMeanLatencyNs) < 25'000);
}

TEST_CASE("bus errors: single failures are absorbed, repeated ones re-initialise", "[imu]") {
  FakeMpu9250 chip;
  Mpu9250 imu(chip, chip);
  imu.init();
  Run run;
  run.poll(imu, 50);
  chip.fail_next = 1;
  run.poll(imu, 50);
  CHECK(imu.stats().bus_errors == 1);
  CHECK(imu.stats().reinits == 0);
  const std::size_t mid = run.samples.size();
  chip.fail_next = 3;  // three consecutive polls fail
  run.poll(imu, 100);
  CHECK(imu.stats().bus_errors >= 3);
  CHECK(imu.stats().reinits >= 1);
  CHECK(run.samples.size() > mid + 80);  // data flows again
  CHECK(std::abs(run.samples.back().t_ns - chip.sample_times.back() - kMeanLatencyNs) < 25'000);
}

TEST_CASE("bus errors: a scheduled burst of 20 failed transactions, recovered without a restart", "[imu]") {
  FakeMpu9250 chip;
  Mpu9250 imu(chip, chip);
  imu.init();
  chip.fail_burst_at_ns = chip.now_ns + 300'000'000;
  chip.fail_burst = 20;
  Run run;
  run.poll(imu, 150);
  CHECK(imu.stats().bus_errors >= 20);  // (re-initialisations tried inside the burst fail too)
  CHECK(chip.fail_next == 0);
  CHECK(chip.fail_burst_at_ns == -1);
  // data flows again, stamped right
  const std::size_t n = run.samples.size();
  run.poll(imu, 100);
  CHECK(run.samples.size() > n + 80);
  CHECK(std::abs(run.samples.back().t_ns - chip.sample_times.back() - kMeanLatencyNs) < 25'000);
}

TEST_CASE("brown-out: the periodic read-back finds reset registers and re-initialises", "[imu]") {
  FakeMpu9250 chip;
  Mpu9250 imu(chip, chip);
  imu.init();
  chip.brownout_at_ns = chip.now_ns + 500'000'000;
  Run run;
  run.poll(imu, 400);
  CHECK(imu.stats().config_mismatches == 1);
  CHECK(imu.stats().reinits == 1);
  CHECK(chip.regValue(reg::kFifoEn) == 0xF8);
  const auto& last = run.samples.back();
  CHECK(std::abs(last.t_ns - chip.sample_times.back() - kMeanLatencyNs) < 25'000);
}

TEST_CASE("saturation is flagged per sample at the configured full scale", "[imu]") {
  FakeMpu9250 chip;
  chip.truth.gyro_rad_s = [](double t) {  // a 0.2 s burst at 12 rad/s > 500 °/s = 8.73 rad/s
    return furrow::Vec3<double>(std::fmod(t, 1.0) < 0.2 ? 12.0 : 1.0, 0, 0);
  };
  chip.truth.accel_m_s2 = [](double) { return furrow::Vec3<double>(0, 0, 9.80665); };
  Mpu9250 imu(chip, chip);
  imu.init();
  Run run;
  run.poll(imu, 400);
  std::size_t sat = 0, unsat_ok = 0;
  for (const auto& s : run.samples) {
    if (s.gyro_saturated) {
      ++sat;
      CHECK(s.gyro_rad_s.x() == Approx(32767 * imu.gyroScale()));
    } else if (std::abs(s.gyro_rad_s.x() - 1.0) < imu.gyroScale()) {
      ++unsat_ok;
    }
    CHECK_FALSE(s.accel_saturated);
  }
  CHECK(sat > 50);
  CHECK(sat + unsat_ok == run.samples.size());
}
