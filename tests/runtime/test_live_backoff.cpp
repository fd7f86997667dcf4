// The rate limit of a repeating device error (furrow-run's camera reader): retries back off
// exponentially up to a cap, only the 1st, 2nd, 4th, 8th, ... error of a streak is logged, each
// logged line carries the count of errors suppressed since the previous one, and a success
// ends the streak.
#include <catch2/catch.hpp>

#include "furrow/live/error_backoff.hpp"

using furrow::TimeNs;
using furrow::live::ErrorBackoff;

TEST_CASE("ErrorBackoff: exponential retry delay with a cap", "[live][backoff]") {
  ErrorBackoff b(100, 1000);
  TimeNs now = 0;
  const TimeNs expect[] = {100, 200, 400, 800, 1000, 1000, 1000};
  for (TimeNs d : expect) {
    const auto x = b.failed(now);
    CHECK(x.retry_at_ns - now == d);
    now = x.retry_at_ns;
  }
  CHECK(b.streak() == 7);
  CHECK(b.succeeded() == 7);
  CHECK(b.streak() == 0);
  CHECK(b.failed(now).retry_at_ns - now == 100);  // a new streak starts from the first delay
  CHECK(b.total() == 8);
}

TEST_CASE("ErrorBackoff: log lines at powers of two with the suppressed count", "[live][backoff]") {
  ErrorBackoff b;
  std::uint64_t logged = 0, suppressed_reported = 0;
  for (int i = 1; i <= 1000; ++i) {
    const auto d = b.failed(0);
    CHECK(d.streak == static_cast<std::uint64_t>(i));
    if (d.log) {
      ++logged;
      suppressed_reported += d.suppressed;
      CHECK((i & (i - 1)) == 0);
    }
  }
  CHECK(logged == 10);  // 1, 2, 4, ..., 512
  // every error is either logged or counted in a later line, except those after the last line
  CHECK(logged + suppressed_reported == 512);
  b.succeeded();
  const auto d = b.failed(0);
  CHECK(d.log);
  CHECK(d.suppressed == 0);
}
