// The MPU-9250 emulator on CLOCK_MONOTONIC replaying recorded samples (the HIL mode of
// furrow-run), read by the real Mpu9250 driver: every sample arrives, at its time, with its
// values quantised to the configured full scale.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "furrow/drivers/imu/mpu9250.hpp"
#include "furrow/drivers/imu/mpu9250_emulator.hpp"
#include "furrow/drivers/io/byte_stream.hpp"

using namespace furrow::drivers::imu;

TEST_CASE("Mpu9250Emulator: monotonic-clock playback through the driver", "[imu][emulator]") {
  Mpu9250Emulator chip(Mpu9250Emulator::ClockMode::kMonotonic);
  chip.record_sample_times = true;
  // After init, which really sleeps ~150 ms (reset and wake-up): a second of margin for a loaded
  // machine (samples due while the FIFO is still off would be skipped and the count would fail).
  const std::int64_t t0 = furrow::drivers::io::monotonicNowNs() + 1'000'000'000;
  EmulatorPlayback p;
  const std::int64_t period = 5'020'000;  // 199.2 Hz: a chip 0.4 % slow
  for (int i = 0; i < 160; ++i) {        // 0.8 s
    p.t_ns.push_back(t0 + i * period);
    const double t = i * period * 1e-9;
    p.gyro_rad_s.emplace_back(0.3 * std::sin(6.0 * t), -0.1, 0.05 * i / 160.0);
    p.accel_m_s2.emplace_back(0.2, -0.4 * std::cos(3.0 * t), 9.81);
  }
  chip.setPlayback(p);
  Mpu9250Config cfg;
  cfg.rate_hz = 200;
  Mpu9250 drv(chip, chip, cfg);
  drv.init();
  std::vector<ImuSample> got;
  const std::int64_t deadline = furrow::drivers::io::monotonicNowNs() + 3'000'000'000LL;
  while (!(chip.playbackDone() && chip.fifoBytes() == 0) && furrow::drivers::io::monotonicNowNs() < deadline)
    drv.poll(100, got);
  drv.poll(50, got);
  CHECK(chip.playbackDone());
  CHECK(chip.samples_skipped_fifo_off == 0);
  REQUIRE(got.size() == p.t_ns.size());
  CHECK(drv.stats().fifo_overflows == 0);
  CHECK(drv.stats().lost_edges == 0);
  // it really ran on the monotonic clock: the last sample came after its time
  CHECK(furrow::drivers::io::monotonicNowNs() >= p.t_ns.back());
  const double gs = drv.gyroScale(), as = drv.accelScale();
  double worst_dt_ns = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    worst_dt_ns = std::max(worst_dt_ns, std::fabs(static_cast<double>(got[i].t_ns - p.t_ns[i])));
    for (int k = 0; k < 3; ++k) {
      CHECK(std::fabs(got[i].gyro_rad_s[k] - p.gyro_rad_s[i][k]) <= 0.5 * gs + 1e-12);
      CHECK(std::fabs(got[i].accel_m_s2[k] - p.accel_m_s2[i][k]) <= 0.5 * as + 1e-12);
    }
  }
  INFO("worst time error " << worst_dt_ns << " ns");
  CHECK(worst_dt_ns < 1.0e6);  // the driver's time line within 1 ms of the recorded instants
  CHECK(drv.periodEstimateS() == Approx(period * 1e-9).epsilon(0.002));
}
