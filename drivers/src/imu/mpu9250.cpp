#include "furrow/drivers/imu/mpu9250.hpp"

#include <cmath>
#include <ctime>
#include <string>

namespace furrow::drivers::imu {

void RegisterBus::sleepMs(int ms) {
  timespec ts{ms / 1000, (ms % 1000) * 1000000L};
  while (nanosleep(&ts, &ts) != 0) {
  }
}

namespace {
constexpr double kG = 9.80665;  // standard gravity [m/s²]
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
// gyro sensitivity [LSB/(°/s)] and accel sensitivity [LSB/g] per range (product spec §3.1, §3.2)
constexpr double kGyroLsbPerDps[4] = {131.0, 65.5, 32.8, 16.4};
constexpr double kAccelLsbPerG[4] = {16384.0, 8192.0, 4096.0, 2048.0};
constexpr double kTempLsbPerC = 333.87;  // TEMP_degC = TEMP_OUT / 333.87 + 21
constexpr std::uint8_t kIntFifoOflow = 0x10;

std::int16_t be16(const std::uint8_t* p) {
  return static_cast<std::int16_t>(static_cast<std::uint16_t>((p[0] << 8) | p[1]));
}
bool saturated(std::int16_t v) { return v == 32767 || v == -32768; }
}  // namespace

Mpu9250::Mpu9250(RegisterBus& bus, EdgeSource& edges, Mpu9250Config cfg) : bus_(bus), edges_(edges), cfg_(cfg) {
  if (!std::isfinite(cfg_.rate_hz) || cfg_.rate_hz < 4.0 || cfg_.rate_hz > 1000.0)
    throw InvalidInput("mpu9250: rate_hz must be within [4, 1000] Hz");
  if (cfg_.gyro_dlpf < 1 || cfg_.gyro_dlpf > 6)
    throw InvalidInput("mpu9250: gyro_dlpf must be 1..6 (the sample-rate divider needs the 1 kHz rate)");
  if (cfg_.accel_dlpf > 7) throw InvalidInput("mpu9250: accel_dlpf must be 0..7");
  if (cfg_.recheck_period_ns <= 0 || cfg_.max_bus_errors < 1 || !(cfg_.max_clock_error > 0.0))
    throw InvalidInput("mpu9250: recheck period, bus error limit and clock error must be positive");
  const long div = std::lround(1000.0 / cfg_.rate_hz) - 1;
  smplrt_div_ = static_cast<std::uint8_t>(std::clamp(div, 0L, 255L));
  nominal_period_ns_ = (1.0 + smplrt_div_) * 1e6;
  period_ns_ = nominal_period_ns_;
  gyro_scale_ = kDegToRad / kGyroLsbPerDps[static_cast<int>(cfg_.gyro_range)];
  accel_scale_ = kG / kAccelLsbPerG[static_cast<int>(cfg_.accel_range)];
}

void Mpu9250::init() {
  std::uint8_t who = 0;
  bus_.read(reg::kWhoAmI, std::span<std::uint8_t>(&who, 1));
  if (who != kWhoAmIMpu9250 && who != kWhoAmIMpu9255) {
    char msg[96];
    std::snprintf(msg, sizeof msg, "mpu9250: WHO_AM_I is 0x%02X, expected 0x71 (MPU-9250) or 0x73 (MPU-9255)", who);
    throw furrow::Error(msg);
  }
  who_am_i_ = who;
  configure();
  initialised_ = true;
}

void Mpu9250::configure() {
  bus_.write(reg::kPwrMgmt1, 0x80);  // H_RESET: all registers to their defaults
  bus_.sleepMs(100);
  bus_.write(reg::kPwrMgmt1, 0x01);  // wake up, clock from the gyro PLL when ready
  bus_.write(reg::kPwrMgmt2, 0x00);  // all accel and gyro axes on
  bus_.sleepMs(50);                  // gyro start-up time (35 ms typ.)
  bus_.write(reg::kConfig, static_cast<std::uint8_t>(0x40 | cfg_.gyro_dlpf));  // FIFO_MODE: keep old data when full
  bus_.write(reg::kSmplrtDiv, smplrt_div_);
  bus_.write(reg::kGyroConfig, static_cast<std::uint8_t>(static_cast<int>(cfg_.gyro_range) << 3));  // FCHOICE_B = 0
  bus_.write(reg::kAccelConfig, static_cast<std::uint8_t>(static_cast<int>(cfg_.accel_range) << 3));
  bus_.write(reg::kAccelConfig2, cfg_.accel_dlpf);  // ACCEL_FCHOICE_B = 0
  bus_.write(reg::kIntPinCfg, 0x00);  // active high, push-pull, 50 µs pulse
  bus_.write(reg::kIntEnable, 0x11);  // FIFO_OFLOW_EN | RAW_RDY_EN
  bus_.write(reg::kFifoEn, 0xF8);     // TEMP, GYRO_X/Y/Z, ACCEL
  resetFifo();
  if (initialised_) ++stats_.reinits;
  gap_ = true;
  need_recheck_ = false;
}

void Mpu9250::resetFifo() {
  bus_.write(reg::kUserCtrl, 0x04);  // FIFO_RST (self-clearing)
  bus_.write(reg::kUserCtrl, 0x40);  // FIFO_EN
  edges_since_read_ = 0;
  ahead_ = 0;
  gap_ = true;
}

bool Mpu9250::configMatches() {
  std::array<std::uint8_t, 5> a{};
  bus_.read(reg::kSmplrtDiv, a);  // SMPLRT_DIV, CONFIG, GYRO_CONFIG, ACCEL_CONFIG, ACCEL_CONFIG2
  std::uint8_t fifo_en = 0, int_en = 0, user = 0, pwr = 0;
  bus_.read(reg::kFifoEn, std::span<std::uint8_t>(&fifo_en, 1));
  bus_.read(reg::kIntEnable, std::span<std::uint8_t>(&int_en, 1));
  bus_.read(reg::kUserCtrl, std::span<std::uint8_t>(&user, 1));
  bus_.read(reg::kPwrMgmt1, std::span<std::uint8_t>(&pwr, 1));
  return a[0] == smplrt_div_ && (a[1] & 0x47) == (0x40 | cfg_.gyro_dlpf) &&
         (a[2] & 0x1B) == (static_cast<int>(cfg_.gyro_range) << 3) &&
         (a[3] & 0x18) == (static_cast<int>(cfg_.accel_range) << 3) && (a[4] & 0x0F) == cfg_.accel_dlpf &&
         fifo_en == 0xF8 && int_en == 0x11 && (user & 0x40) && (pwr & 0x40) == 0;
}

void Mpu9250::handleEdges(std::span<const std::int64_t> edges) {
  for (std::int64_t t : edges) {
    if (last_edge_ns_ && t <= *last_edge_ns_) continue;  // not increasing: ignore
    ++stats_.edges;
    ++edges_since_read_;
    if (last_edge_ns_) {
      const double d = static_cast<double>(t - *last_edge_ns_);
      const double n = std::round(d / period_ns_);
      if (n >= 1.0 && n <= 100.0 && std::abs(d - n * period_ns_) < 0.3 * period_ns_) {
        stats_.lost_edges += static_cast<std::uint64_t>(n) - 1;
        edges_since_read_ += static_cast<std::size_t>(n) - 1;  // their samples are in the FIFO
        // running mean over the first edges, then a slow exponential average
        const double alpha = std::max(0.02, 1.0 / static_cast<double>(++period_updates_));
        period_ns_ += alpha * (d / n - period_ns_);
        const double lo = nominal_period_ns_ * (1.0 - cfg_.max_clock_error);
        const double hi = nominal_period_ns_ * (1.0 + cfg_.max_clock_error);
        period_ns_ = std::clamp(period_ns_, lo, hi);
      }
    }
    last_edge_ns_ = t;
  }
}

std::size_t Mpu9250::readFifo(std::vector<ImuSample>& out) {
  std::uint8_t st = 0;
  bus_.read(reg::kIntStatus, std::span<std::uint8_t>(&st, 1));  // clears the status bits
  std::array<std::uint8_t, 2> c{};
  bus_.read(reg::kFifoCountH, c);
  const std::size_t count = (static_cast<std::size_t>(c[0] & 0x1F) << 8) | c[1];
  if ((st & kIntFifoOflow) || count > kFifoBytes - kFifoSampleBytes) {
    ++stats_.fifo_overflows;
    resetFifo();
    return 0;
  }
  const std::size_t k = count / kFifoSampleBytes;
  if (k == 0) return 0;
  bus_.read(reg::kFifoRW, std::span<std::uint8_t>(fifo_buf_.data(), k * kFifoSampleBytes));

  // time of the newest sample
  const double p = period_ns_;
  std::optional<double> from_edge;
  const long e = static_cast<long>(edges_since_read_) - static_cast<long>(ahead_);
  if (e >= 1 && last_edge_ns_) {
    const long extra = static_cast<long>(k) - e;  // samples written after the last edge we saw
    from_edge = static_cast<double>(*last_edge_ns_) + static_cast<double>(std::max(0L, extra)) * p;
    ahead_ = static_cast<std::size_t>(std::max(0L, extra));
  } else {
    ahead_ = ahead_ > k ? ahead_ - k : 0;
  }
  edges_since_read_ = 0;
  std::optional<double> predicted;
  if (last_sample_ns_ && !gap_) predicted = *last_sample_ns_ + static_cast<double>(k) * p;
  double newest;
  bool restarted = false;
  if (predicted && from_edge) {
    if (std::abs(*from_edge - *predicted) < 0.5 * p) {
      newest = *predicted + 0.1 * (*from_edge - *predicted);
    } else {
      newest = *from_edge;
      restarted = true;
    }
  } else if (predicted) {
    newest = *predicted;
  } else if (from_edge) {
    newest = *from_edge;
    restarted = true;
  } else {
    return 0;  // no time reference yet (no edge seen): these samples cannot be dated
  }
  if (restarted) ++stats_.time_resets;
  const bool first_after_gap = gap_;
  gap_ = false;
  last_sample_ns_ = newest;

  for (std::size_t j = 0; j < k; ++j) {
    const std::uint8_t* b = fifo_buf_.data() + j * kFifoSampleBytes;
    ImuSample s;
    s.t_ns = static_cast<TimeNs>(std::llround(newest - static_cast<double>(k - 1 - j) * p));
    const std::int16_t ax = be16(b), ay = be16(b + 2), az = be16(b + 4), tr = be16(b + 6);
    const std::int16_t gx = be16(b + 8), gy = be16(b + 10), gz = be16(b + 12);
    s.accel_m_s2 = Vec3<double>(ax, ay, az) * accel_scale_;
    s.gyro_rad_s = Vec3<double>(gx, gy, gz) * gyro_scale_;
    s.temp_c = tr / kTempLsbPerC + 21.0;
    s.accel_saturated = saturated(ax) || saturated(ay) || saturated(az);
    s.gyro_saturated = saturated(gx) || saturated(gy) || saturated(gz);
    s.after_gap = first_after_gap && j == 0;
    out.push_back(s);
  }
  stats_.samples += k;
  return k;
}

void Mpu9250::onBusError() {
  ++stats_.bus_errors;
  ++consecutive_errors_;
  need_recheck_ = true;
  gap_ = true;
  if (consecutive_errors_ >= cfg_.max_bus_errors) {
    try {
      configure();
      consecutive_errors_ = 0;
      ++forced_reinits_;
    } catch (const BusError&) {
      ++stats_.bus_errors;  // still failing: try again on the next poll
    }
  }
}

std::size_t Mpu9250::poll(int timeout_ms, std::vector<ImuSample>& out) {
  const std::size_t n = edges_.wait(edge_buf_, timeout_ms);
  handleEdges(std::span<const std::int64_t>(edge_buf_.data(), n));
  if (n == 0) need_recheck_ = true;  // a silent chip may have reset
  std::size_t got = 0;
  try {
    if (!initialised_) init();
    const bool due = last_edge_ns_ && *last_edge_ns_ >= next_recheck_ns_;
    if (need_recheck_ || due) {
      if (!configMatches()) {
        ++stats_.config_mismatches;
        configure();
      }
      need_recheck_ = false;
      if (last_edge_ns_) next_recheck_ns_ = *last_edge_ns_ + cfg_.recheck_period_ns;
    }
    got = readFifo(out);
    consecutive_errors_ = 0;
  } catch (const BusError&) {
    onBusError();
  }
  return got;
}

}  // namespace furrow::drivers::imu
