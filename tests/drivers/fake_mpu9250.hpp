#pragma once
// An emulated MPU-9250 on a simulated clock: registers with their reset values, the FIFO
// filled at the configured rate by the chip's own (slightly wrong) oscillator, data-ready
// edges with interrupt latency, and injected faults (bus errors, lost edges, brown-out).
#include <cmath>
#include <deque>
#include <functional>
#include <random>

#include "furrow/drivers/imu/mpu9250.hpp"

namespace fakeimu {

using namespace furrow::drivers::imu;

struct Truth {
  std::function<furrow::Vec3<double>(double)> gyro_rad_s = [](double t) {
    return furrow::Vec3<double>(0.5 * std::sin(2.0 * M_PI * 0.5 * t), 0.2, -0.3);
  };
  std::function<furrow::Vec3<double>(double)> accel_m_s2 = [](double t) {
    return furrow::Vec3<double>(0.3 * std::cos(2.0 * M_PI * 0.2 * t), -0.1, 9.80665);
  };
  double temp_c = 31.5;
};

class FakeMpu9250 final : public RegisterBus, public EdgeSource {
 public:
  double clock_error = 0.008;        // chip oscillator: +0.8 % slow
  std::int64_t latency_ns = 30'000;  // interrupt latency: constant part [ns]
  std::int64_t jitter_ns = 20'000;   // plus uniform [0, jitter) [ns]
  double edge_loss = 0.0;            // probability to lose an edge
  int fail_next = 0;                 // the next transactions that fail
  std::uint8_t who_am_i = 0x71;
  std::int64_t brownout_at_ns = -1;  // registers back to reset values at this time
  Truth truth;
  std::int64_t now_ns = 1'000'000'000;
  std::uint64_t samples_written = 0, samples_dropped_full = 0, edges_lost = 0;
  std::vector<std::int64_t> sample_times;  // true time of every sample written

  FakeMpu9250() { powerOnReset(); }

  // ---- RegisterBus
  void write(std::uint8_t r, std::uint8_t v) override {
    transaction();
    if (r == reg::kPwrMgmt1 && (v & 0x80)) {
      powerOnReset();
      return;
    }
    if (r == reg::kUserCtrl && (v & 0x04)) {
      fifo_.clear();
      v &= static_cast<std::uint8_t>(~0x04);
    }
    regs_[r] = v;
    if (r == reg::kSmplrtDiv || r == reg::kPwrMgmt1 || r == reg::kUserCtrl) scheduleFrom(now_ns);
  }
  void read(std::uint8_t r, std::span<std::uint8_t> out) override {
    transaction();
    if (r == reg::kFifoRW) {
      for (auto& b : out) {
        if (fifo_.empty()) b = 0xFF;
        else b = fifo_.front(), fifo_.pop_front();
      }
      return;
    }
    for (std::size_t i = 0; i < out.size(); ++i) {
      const std::uint8_t a = static_cast<std::uint8_t>(r + i);
      if (a == reg::kFifoCountH) out[i] = static_cast<std::uint8_t>(fifo_.size() >> 8);
      else if (a == reg::kFifoCountH + 1) out[i] = static_cast<std::uint8_t>(fifo_.size() & 0xFF);
      else if (a == reg::kWhoAmI) out[i] = who_am_i;
      else out[i] = regs_[a];
      if (a == reg::kIntStatus) regs_[a] = 0;  // cleared by reading
    }
  }
  void sleepMs(int ms) override { advanceTo(now_ns + ms * 1'000'000LL); }

  // ---- EdgeSource
  std::size_t wait(std::span<std::int64_t> out, int timeout_ms) override {
    if (pending_edges_.empty()) {
      const std::int64_t limit = now_ns + timeout_ms * 1'000'000LL;
      while (pending_edges_.empty() && now_ns < limit) advanceTo(std::min(limit, next_sample_ns_ + latency_ns + jitter_ns));
    }
    std::size_t n = 0;
    while (!pending_edges_.empty() && n < out.size()) out[n++] = pending_edges_.front(), pending_edges_.pop_front();
    return n;
  }

  /// Run the chip's clock forward without anybody reading (the host stalls).
  void advanceTo(std::int64_t t) {
    while (running() && next_sample_ns_ <= t) {
      produceSample(next_sample_ns_);
      next_sample_ns_ = next_sample_ns_ + static_cast<std::int64_t>(std::llround(truePeriodNs()));
    }
    now_ns = t;
    if (brownout_at_ns >= 0 && now_ns >= brownout_at_ns) {
      brownout_at_ns = -1;
      powerOnReset();
    }
    // edges become visible once their latency has passed
    while (!edge_queue_.empty() && edge_queue_.front() <= now_ns) {
      pending_edges_.push_back(edge_queue_.front());
      edge_queue_.pop_front();
    }
  }

  double truePeriodNs() const { return (1.0 + regs_[reg::kSmplrtDiv]) * 1e6 * (1.0 + clock_error); }
  std::uint8_t regValue(std::uint8_t r) const { return regs_[r]; }
  std::size_t fifoBytes() const { return fifo_.size(); }

 private:
  void transaction() {
    if (fail_next > 0) {
      --fail_next;
      throw BusError("fake i2c: NACK");
    }
  }
  void powerOnReset() {
    regs_.fill(0);
    regs_[reg::kPwrMgmt1] = 0x01;
    regs_[reg::kWhoAmI] = who_am_i;
    fifo_.clear();
  }
  bool running() const { return (regs_[reg::kPwrMgmt1] & 0x40) == 0; }
  void scheduleFrom(std::int64_t t) { next_sample_ns_ = t + static_cast<std::int64_t>(std::llround(truePeriodNs())); }

  static std::int16_t toRaw(double v, double scale) {
    const double r = std::round(v / scale);
    return static_cast<std::int16_t>(std::clamp(r, -32768.0, 32767.0));
  }
  void push16(std::int16_t v) {
    fifo_.push_back(static_cast<std::uint8_t>(static_cast<std::uint16_t>(v) >> 8));
    fifo_.push_back(static_cast<std::uint8_t>(v & 0xFF));
  }
  void produceSample(std::int64_t t) {
    const bool fifo_on = (regs_[reg::kUserCtrl] & 0x40) && regs_[reg::kFifoEn] == 0xF8;
    if (fifo_on) {
      if (fifo_.size() + kFifoSampleBytes > kFifoBytes) {
        regs_[reg::kIntStatus] |= 0x10;  // FIFO_OFLOW; FIFO_MODE=1 keeps the old data
        ++samples_dropped_full;
      } else {
        const double ts = t * 1e-9;
        const double gs = (M_PI / 180.0) / (131.0 / (1 << ((regs_[reg::kGyroConfig] >> 3) & 3)));
        const double as = 9.80665 / (16384.0 / (1 << ((regs_[reg::kAccelConfig] >> 3) & 3)));
        const auto a = truth.accel_m_s2(ts);
        const auto g = truth.gyro_rad_s(ts);
        for (int i = 0; i < 3; ++i) push16(toRaw(a[i], as));
        push16(static_cast<std::int16_t>(std::lround((truth.temp_c - 21.0) * 333.87)));
        for (int i = 0; i < 3; ++i) push16(toRaw(g[i], gs));
        ++samples_written;
        sample_times.push_back(t);
      }
    }
    regs_[reg::kIntStatus] |= 0x01;
    if (regs_[reg::kIntEnable] & 0x01) {
      if (edge_loss > 0.0 && uni_(rng_) < edge_loss) {
        ++edges_lost;
      } else {
        const std::int64_t j = jitter_ns > 0 ? static_cast<std::int64_t>(uni_(rng_) * jitter_ns) : 0;
        edge_queue_.push_back(t + latency_ns + j);
      }
    }
  }

  std::array<std::uint8_t, 128> regs_{};
  std::deque<std::uint8_t> fifo_;
  std::deque<std::int64_t> edge_queue_, pending_edges_;
  std::int64_t next_sample_ns_ = 0;
  std::mt19937 rng_{7};
  std::uniform_real_distribution<double> uni_{0.0, 1.0};
};

}  // namespace fakeimu
