#pragma once
/// @file
/// InvenSense MPU-9250 / MPU-9255 6-axis driver (gyro + accelerometer + temperature through the
/// FIFO, data-ready interrupt for timing), written from the MPU-9250 register map (RM-MPU-9250A-00
/// rev 1.6) and product specification (PS-MPU-9250A-01 rev 1.1).
///
/// Timing follows the idea of Linux's inv_mpu6050 driver: the chip's sample clock is its own
/// oscillator (±1-2 %), so the true sample period is estimated from the interrupt edges' kernel
/// time stamps (edges that arrive n periods apart reveal n−1 lost edges); FIFO samples, which
/// carry no time, are back-dated from the newest one by multiples of the estimated period, and
/// the newest one's time is tracked by a continuity prediction pulled gently towards the edge
/// time (edge jitter is interrupt latency, the chip clock is steady).
///
/// Robustness: FIFO overflow (INT_STATUS.FIFO_OFLOW or a full FIFO) resets the FIFO and restarts
/// the time line; the configuration registers are read back every `recheck_period_ns` and after
/// any bus error, and a mismatch (e.g. the chip browned out and reset) or `max_bus_errors`
/// consecutive failed transactions trigger a full re-initialisation.

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdint>
#include <optional>
#include <vector>

#include "furrow/common/types.hpp"
#include "furrow/drivers/imu/interfaces.hpp"

namespace furrow::drivers::imu {

/// Register addresses (register map §4).
namespace reg {
inline constexpr std::uint8_t kSmplrtDiv = 0x19, kConfig = 0x1A, kGyroConfig = 0x1B, kAccelConfig = 0x1C,
                              kAccelConfig2 = 0x1D, kFifoEn = 0x23, kIntPinCfg = 0x37, kIntEnable = 0x38,
                              kIntStatus = 0x3A, kAccelXoutH = 0x3B, kUserCtrl = 0x6A, kPwrMgmt1 = 0x6B,
                              kPwrMgmt2 = 0x6C, kFifoCountH = 0x72, kFifoRW = 0x74, kWhoAmI = 0x75;
}

inline constexpr std::uint8_t kWhoAmIMpu9250 = 0x71;
inline constexpr std::uint8_t kWhoAmIMpu9255 = 0x73;
inline constexpr std::size_t kFifoBytes = 512;        ///< FIFO size [bytes]
inline constexpr std::size_t kFifoSampleBytes = 14;   ///< accel(6) + temp(2) + gyro(6), big endian

enum class GyroRange : std::uint8_t { k250dps = 0, k500dps = 1, k1000dps = 2, k2000dps = 3 };
enum class AccelRange : std::uint8_t { k2g = 0, k4g = 1, k8g = 2, k16g = 3 };

struct Mpu9250Config {
  /// Output data rate [Hz]: 1 kHz internal rate / (1 + SMPLRT_DIV); 4..1000, rounded to a divider.
  double rate_hz = 200.0;
  /// Gyro/temperature DLPF_CFG 0..6 (1: 184 Hz, 2: 92 Hz, 3: 41 Hz, 4: 20 Hz, 5: 10 Hz, 6: 5 Hz).
  std::uint8_t gyro_dlpf = 2;
  /// Accelerometer A_DLPF_CFG 0..7 (1: 184 Hz, 2: 92 Hz, 3: 41 Hz, ...).
  std::uint8_t accel_dlpf = 2;
  GyroRange gyro_range = GyroRange::k500dps;
  AccelRange accel_range = AccelRange::k4g;
  std::int64_t recheck_period_ns = 1'000'000'000;  ///< configuration read-back period [ns]
  int max_bus_errors = 3;                          ///< consecutive failures before re-init
  double max_clock_error = 0.05;                   ///< accepted |period/nominal − 1| [-]
};

/// One IMU sample in SI units, in the sensor frame.
struct ImuSample {
  TimeNs t_ns = 0;               ///< CLOCK_MONOTONIC time of the sample [ns]
  Vec3<double> gyro_rad_s;       ///< angular rate [rad/s]
  Vec3<double> accel_m_s2;       ///< specific force [m/s²]
  double temp_c = 0.0;           ///< die temperature [°C]
  bool gyro_saturated = false;   ///< an axis at the full-scale limit
  bool accel_saturated = false;  ///< an axis at the full-scale limit
  bool after_gap = false;        ///< first sample after an overflow / re-init (time line restarted)
};

struct Mpu9250Stats {
  std::uint64_t samples = 0;
  std::uint64_t edges = 0;
  std::uint64_t lost_edges = 0;        ///< edges inferred missing from the edge spacing
  std::uint64_t fifo_overflows = 0;
  std::uint64_t bus_errors = 0;
  std::uint64_t config_mismatches = 0;  ///< read-back differences found
  std::uint64_t reinits = 0;            ///< full re-initialisations after the first
  std::uint64_t time_resets = 0;        ///< time line restarted from an edge
};

class Mpu9250 {
 public:
  Mpu9250(RegisterBus& bus, EdgeSource& edges, Mpu9250Config cfg = {});

  /// Identify (WHO_AM_I 0x71 or 0x73, else furrow::Error), reset, wake up and configure the
  /// chip, and start the FIFO. Throws BusError if the bus fails.
  void init();

  /// Wait up to `timeout_ms` for data-ready edges, then read the FIFO and append its samples to
  /// `out`. Bus errors are counted and handled (re-check, re-init), not thrown. Returns the
  /// number of samples appended.
  std::size_t poll(int timeout_ms, std::vector<ImuSample>& out);

  double periodEstimateS() const { return period_ns_ * 1e-9; }  ///< estimated sample period [s]
  double nominalPeriodS() const { return nominal_period_ns_ * 1e-9; }
  std::uint8_t whoAmI() const { return who_am_i_; }
  const Mpu9250Stats& stats() const { return stats_; }

  /// Full-scale sensitivities in force [rad/s per LSB], [m/s² per LSB].
  double gyroScale() const { return gyro_scale_; }
  double accelScale() const { return accel_scale_; }

 private:
  void configure();
  bool configMatches();
  void resetFifo();
  void handleEdges(std::span<const std::int64_t> edges);
  std::size_t readFifo(std::vector<ImuSample>& out);
  void onBusError();

  RegisterBus& bus_;
  EdgeSource& edges_;
  Mpu9250Config cfg_;
  std::uint8_t who_am_i_ = 0;
  std::uint8_t smplrt_div_ = 0;
  double gyro_scale_ = 0, accel_scale_ = 0;
  double nominal_period_ns_ = 0, period_ns_ = 0;
  std::optional<std::int64_t> last_edge_ns_;
  std::size_t edges_since_read_ = 0;
  std::size_t ahead_ = 0;  // samples already read whose edge had not been seen yet
  std::uint64_t period_updates_ = 0;
  std::uint64_t forced_reinits_ = 0;
  std::optional<double> last_sample_ns_;  // time of the newest sample delivered
  bool gap_ = true;
  int consecutive_errors_ = 0;
  bool need_recheck_ = false;
  std::int64_t next_recheck_ns_ = 0;
  std::array<std::int64_t, 64> edge_buf_{};
  std::array<std::uint8_t, kFifoBytes> fifo_buf_{};
  Mpu9250Stats stats_;
  bool initialised_ = false;
};

}  // namespace furrow::drivers::imu
