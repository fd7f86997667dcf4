#pragma once
/// @file
/// An emulated MPU-9250 behind the driver's two interfaces (`RegisterBus` + `EdgeSource`):
/// registers with their reset values, a 512-byte FIFO filled at the configured rate by the
/// chip's own (slightly wrong) oscillator, data-ready edges with interrupt latency and jitter,
/// and injected faults (bus errors, lost edges, brown-out). Used by the driver tests and by the
/// hardware-in-the-loop runtime (`furrow-run --hil`).
///
/// Two clocks:
/// - `ClockMode::kSimulated` (default): the chip runs on its own simulated clock `now_ns`, which
///   only moves when the driver sleeps or waits for edges (tests run faster than real time);
/// - `ClockMode::kMonotonic`: `now_ns` follows CLOCK_MONOTONIC and `wait` really sleeps until
///   the next edge (the runtime's HIL mode).
///
/// Two sample sources:
/// - `truth` functions of time [s], sampled at the oscillator's period (1 kHz / (1 + SMPLRT_DIV)
///   × (1 + clock_error));
/// - a `Playback` of recorded samples: their time stamps [ns, on the emulator's clock] define
///   the chip's sample instants (the register rate is then not used for timing), their values
///   are quantised to the configured full-scale ranges. Samples due while the FIFO is off are
///   skipped. `playbackDone()` tells when the recording is exhausted.
///
/// Single-threaded: the driver's thread is the only caller.
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <random>
#include <span>
#include <vector>

#include "furrow/drivers/imu/mpu9250.hpp"

namespace furrow::drivers::imu {

/// The chip's physical input when no playback is given.
struct EmulatorTruth {
  std::function<furrow::Vec3<double>(double)> gyro_rad_s = [](double t) {
    return furrow::Vec3<double>(0.5 * std::sin(2.0 * M_PI * 0.5 * t), 0.2, -0.3);
  };
  std::function<furrow::Vec3<double>(double)> accel_m_s2 = [](double t) {
    return furrow::Vec3<double>(0.3 * std::cos(2.0 * M_PI * 0.2 * t), -0.1, 9.80665);
  };
  double temp_c = 31.5;  ///< die temperature [°C]
};

/// Recorded samples the emulated chip replays (sensor frame, SI units).
struct EmulatorPlayback {
  std::vector<std::int64_t> t_ns;            ///< sample instants on the emulator's clock [ns], increasing
  std::vector<furrow::Vec3<double>> gyro_rad_s;  ///< angular rate [rad/s]
  std::vector<furrow::Vec3<double>> accel_m_s2;  ///< specific force [m/s²]
};

class Mpu9250Emulator final : public RegisterBus, public EdgeSource {
 public:
  enum class ClockMode : std::uint8_t { kSimulated, kMonotonic };

  double clock_error = 0.008;        ///< chip oscillator: +0.8 % slow (truth mode only)
  std::int64_t latency_ns = 30'000;  ///< interrupt latency: constant part [ns]
  std::int64_t jitter_ns = 20'000;   ///< plus uniform [0, jitter) [ns]
  double edge_loss = 0.0;            ///< probability to lose an edge
  int fail_next = 0;                 ///< the next transactions that fail (BusError)
  /// A burst of bus errors scheduled on the emulator's clock: from this time [ns] the next
  /// `fail_burst` transactions fail (fault injection in a running HIL, set before the run).
  std::int64_t fail_burst_at_ns = -1;
  int fail_burst = 0;                ///< transactions of that burst
  std::uint8_t who_am_i = 0x71;
  std::int64_t brownout_at_ns = -1;  ///< registers back to reset values at this time [ns]
  EmulatorTruth truth;
  std::int64_t now_ns = 1'000'000'000;  ///< the emulator's clock [ns]
  std::uint64_t samples_written = 0, samples_dropped_full = 0, edges_lost = 0;
  std::uint64_t samples_skipped_fifo_off = 0;  ///< playback samples due while the FIFO was off
  std::vector<std::int64_t> sample_times;      ///< true time of every sample written [ns]
  bool record_sample_times = true;             ///< keep `sample_times` (off for long runs)

  Mpu9250Emulator() { powerOnReset(); }
  explicit Mpu9250Emulator(ClockMode mode) : mode_(mode) {
    if (mode_ == ClockMode::kMonotonic) now_ns = monoNs();
    powerOnReset();
  }

  /// Replay recorded samples instead of `truth` (see the file comment).
  void setPlayback(EmulatorPlayback p) {
    playback_ = std::move(p);
    play_next_ = 0;
    has_playback_ = true;
  }
  bool playbackDone() const { return has_playback_ && play_next_ >= playback_.t_ns.size(); }
  ClockMode clockMode() const { return mode_; }

  // ---- RegisterBus
  void write(std::uint8_t r, std::uint8_t v) override {
    syncClock();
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
    syncClock();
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
  void sleepMs(int ms) override {
    if (mode_ == ClockMode::kMonotonic) {
      sleepUntil(monoNs() + ms * 1'000'000LL);
      syncClock();
    } else {
      advanceTo(now_ns + ms * 1'000'000LL);
    }
  }

  // ---- EdgeSource
  std::size_t wait(std::span<std::int64_t> out, int timeout_ms) override {
    syncClock();
    if (pending_edges_.empty()) {
      const std::int64_t limit = now_ns + timeout_ms * 1'000'000LL;
      while (pending_edges_.empty() && now_ns < limit) {
        // the next sample's edge has surely become visible by then
        const std::int64_t next = nextSampleNs() + latency_ns + jitter_ns;
        if (mode_ == ClockMode::kMonotonic) {
          const std::int64_t until = std::min(limit, std::max(next, now_ns + 1));
          sleepUntil(until);
          advanceTo(std::max(until, monoNs()));
        } else {
          advanceTo(std::min(limit, next));
        }
      }
    }
    std::size_t n = 0;
    while (!pending_edges_.empty() && n < out.size()) out[n++] = pending_edges_.front(), pending_edges_.pop_front();
    return n;
  }

  /// Run the chip's clock forward without anybody reading (the host stalls).
  void advanceTo(std::int64_t t) {
    if (has_playback_) {
      while (play_next_ < playback_.t_ns.size() && playback_.t_ns[play_next_] <= t) {
        const std::size_t i = play_next_++;
        if (!running()) continue;
        produceSample(playback_.t_ns[i], playback_.gyro_rad_s[i], playback_.accel_m_s2[i]);
      }
    } else {
      while (running() && next_sample_ns_ <= t) {
        const double ts = next_sample_ns_ * 1e-9;
        produceSample(next_sample_ns_, truth.gyro_rad_s(ts), truth.accel_m_s2(ts));
        next_sample_ns_ = next_sample_ns_ + static_cast<std::int64_t>(std::llround(truePeriodNs()));
      }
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
  static std::int64_t monoNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
  }
  static void sleepUntil(std::int64_t t_ns) {
    if (t_ns <= monoNs()) return;
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000LL);
    ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000LL);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
  void syncClock() {
    if (mode_ == ClockMode::kMonotonic) advanceTo(std::max(now_ns, monoNs()));
  }
  std::int64_t nextSampleNs() const {
    if (!has_playback_) return next_sample_ns_;
    if (play_next_ < playback_.t_ns.size()) return playback_.t_ns[play_next_];
    return now_ns + 1'000'000'000LL;  // recording over: nothing more will happen
  }
  void transaction() {
    if (fail_burst_at_ns >= 0 && now_ns >= fail_burst_at_ns) {
      fail_next += fail_burst;
      fail_burst_at_ns = -1;
    }
    if (fail_next > 0) {
      --fail_next;
      throw BusError("emulated i2c: NACK");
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
  void produceSample(std::int64_t t, const furrow::Vec3<double>& g, const furrow::Vec3<double>& a) {
    const bool fifo_on = (regs_[reg::kUserCtrl] & 0x40) && regs_[reg::kFifoEn] == 0xF8;
    if (fifo_on) {
      if (fifo_.size() + kFifoSampleBytes > kFifoBytes) {
        regs_[reg::kIntStatus] |= 0x10;  // FIFO_OFLOW; FIFO_MODE=1 keeps the old data
        ++samples_dropped_full;
      } else {
        const double gs = (M_PI / 180.0) / (131.0 / (1 << ((regs_[reg::kGyroConfig] >> 3) & 3)));
        const double as = 9.80665 / (16384.0 / (1 << ((regs_[reg::kAccelConfig] >> 3) & 3)));
        for (int i = 0; i < 3; ++i) push16(toRaw(a[i], as));
        push16(static_cast<std::int16_t>(std::lround((truth.temp_c - 21.0) * 333.87)));
        for (int i = 0; i < 3; ++i) push16(toRaw(g[i], gs));
        ++samples_written;
        if (record_sample_times) sample_times.push_back(t);
      }
    } else if (has_playback_) {
      ++samples_skipped_fifo_off;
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

  ClockMode mode_ = ClockMode::kSimulated;
  std::array<std::uint8_t, 256> regs_{};  // every 8-bit address (bursts may run past 0x7F)
  std::deque<std::uint8_t> fifo_;
  std::deque<std::int64_t> edge_queue_, pending_edges_;
  std::int64_t next_sample_ns_ = 0;
  EmulatorPlayback playback_;
  std::size_t play_next_ = 0;
  bool has_playback_ = false;
  std::mt19937 rng_{7};
  std::uniform_real_distribution<double> uni_{0.0, 1.0};
};

}  // namespace furrow::drivers::imu
