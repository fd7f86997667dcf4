#pragma once
/// @file
/// Rate limit of an error that repeats (a camera that fails on every read): the retries and the
/// log lines back off exponentially, and the lines that are written carry the number of errors
/// not logged since the previous one, so that a dead device costs a handful of lines instead of
/// one per attempt.
#include <algorithm>
#include <cstdint>

#include "furrow/common/types.hpp"

namespace furrow::live {

class ErrorBackoff {
 public:
  /// What to do about one error.
  struct Decision {
    bool log = false;              ///< write this error (1st, 2nd, 4th, 8th, ... of a streak)
    std::uint64_t suppressed = 0;  ///< errors of this streak not logged since the last line
    std::uint64_t streak = 0;      ///< consecutive errors so far, this one included
    TimeNs retry_at_ns = 0;        ///< do not try again before this time [ns] (the clock of `now_ns`)
  };

  /// Retries wait `first_delay_ns` [ns] after the first error of a streak, twice as long after
  /// each further one, at most `max_delay_ns` [ns].
  explicit ErrorBackoff(TimeNs first_delay_ns = 100'000'000, TimeNs max_delay_ns = 10'000'000'000)
      : first_delay_ns_(std::max<TimeNs>(first_delay_ns, 0)), max_delay_ns_(std::max(max_delay_ns, first_delay_ns_)) {}

  /// Records an error at `now_ns` [ns].
  Decision failed(TimeNs now_ns) {
    Decision d;
    d.streak = ++streak_;
    d.log = (streak_ & (streak_ - 1)) == 0;  // a power of two
    if (d.log) {
      d.suppressed = suppressed_;
      suppressed_ = 0;
    } else {
      ++suppressed_;
    }
    delay_ns_ = streak_ == 1 ? first_delay_ns_ : (delay_ns_ > max_delay_ns_ / 2 ? max_delay_ns_ : 2 * delay_ns_);
    d.retry_at_ns = now_ns + delay_ns_;
    ++total_;
    return d;
  }
  /// Records a success; returns the length of the error streak it ends (0: there was none).
  std::uint64_t succeeded() {
    const std::uint64_t n = streak_;
    streak_ = 0;
    suppressed_ = 0;
    delay_ns_ = 0;
    return n;
  }
  /// Errors recorded over the lifetime.
  std::uint64_t total() const { return total_; }
  /// Consecutive errors now (0 after a success).
  std::uint64_t streak() const { return streak_; }

 private:
  TimeNs first_delay_ns_, max_delay_ns_;
  TimeNs delay_ns_ = 0;
  std::uint64_t streak_ = 0, suppressed_ = 0, total_ = 0;
};

}  // namespace furrow::live
