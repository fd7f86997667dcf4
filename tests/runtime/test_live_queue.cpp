// furrow::live::BoundedQueue: capacity, drop policies, counters, timeouts, close(), and a
// producer/consumer hand-off across threads.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "furrow/live/bounded_queue.hpp"

using furrow::live::BoundedQueue;
using furrow::live::DropPolicy;
using furrow::live::PushResult;
using namespace std::chrono_literals;

TEST_CASE("BoundedQueue drops the oldest item by default and counts it", "[live]") {
  BoundedQueue<int> q(3);
  CHECK(q.policy() == DropPolicy::kDropOldest);
  CHECK(q.push(1) == PushResult::kQueued);
  CHECK(q.push(2) == PushResult::kQueued);
  CHECK(q.push(3) == PushResult::kQueued);
  CHECK(q.push(4) == PushResult::kDroppedOldest);
  CHECK(q.push(5) == PushResult::kDroppedOldest);
  CHECK(q.size() == 3);
  auto s = q.stats();
  CHECK(s.pushed == 5);
  CHECK(s.dropped == 2);
  CHECK(s.high_water == 3);
  CHECK(s.capacity == 3);
  CHECK(q.tryPop() == 3);
  CHECK(q.tryPop() == 4);
  CHECK(q.pop(1ms) == 5);
  CHECK_FALSE(q.tryPop().has_value());
  s = q.stats();
  CHECK(s.popped == 3);
  CHECK(s.size == 0);
  CHECK(s.high_water == 3);
}

TEST_CASE("BoundedQueue with kDropNewest keeps its contents", "[live]") {
  BoundedQueue<int> q(2, DropPolicy::kDropNewest);
  q.push(1);
  q.push(2);
  CHECK(q.push(3) == PushResult::kDroppedNewest);
  CHECK(q.stats().dropped == 1);
  CHECK(q.stats().pushed == 2);
  CHECK(q.tryPop() == 1);
  CHECK(q.tryPop() == 2);
}

TEST_CASE("BoundedQueue rejects capacity 0", "[live]") {
  CHECK_THROWS_AS(BoundedQueue<int>(0), std::invalid_argument);
}

TEST_CASE("BoundedQueue pop times out, and close wakes a waiting consumer", "[live]") {
  BoundedQueue<int> q(4);
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(q.pop(30ms).has_value());
  CHECK(std::chrono::steady_clock::now() - t0 >= 29ms);

  q.push(7);
  std::atomic<bool> woke{false};
  std::vector<int> got;
  std::thread consumer([&] {
    while (auto v = q.pop(10s)) got.push_back(*v);
    woke = true;
  });
  std::this_thread::sleep_for(50ms);
  CHECK_FALSE(woke.load());  // waiting: 7 was taken, nothing else came
  const auto t1 = std::chrono::steady_clock::now();
  q.close();
  consumer.join();
  CHECK(woke.load());
  CHECK(std::chrono::steady_clock::now() - t1 < 2s);  // close() woke it, not the 10 s timeout
  CHECK(got == std::vector<int>{7});
  CHECK(q.push(8) == PushResult::kClosed);
  CHECK(q.stats().rejected_closed == 1);
  CHECK(q.drained());
}

TEST_CASE("BoundedQueue waitBelow: room after a pop, a timeout when none comes, false once closed", "[live]") {
  BoundedQueue<int> q(4, DropPolicy::kDropNewest);
  for (int i = 0; i < 3; ++i) q.push(i);
  CHECK(q.waitBelow(4, 0ms));       // room already
  CHECK_FALSE(q.waitBelow(3, 20ms)); // nobody pops: times out
  std::thread consumer([&] {
    std::this_thread::sleep_for(30ms);
    q.tryPop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(q.waitBelow(3, 5s));  // woken by the pop, long before the timeout
  CHECK(std::chrono::steady_clock::now() - t0 < 4s);
  consumer.join();
  CHECK(q.size() == 2);
  std::thread closer([&] {
    std::this_thread::sleep_for(30ms);
    q.close();
  });
  const auto t1 = std::chrono::steady_clock::now();
  CHECK_FALSE(q.waitBelow(1, 5s));  // no room will come: woken by close(), long before the timeout
  CHECK(std::chrono::steady_clock::now() - t1 < 4s);
  closer.join();
  CHECK_FALSE(q.waitBelow(4, 0ms));  // closed: false even with room
}

TEST_CASE("BoundedQueue: items queued before close are still delivered", "[live]") {
  BoundedQueue<int> q(4);
  q.push(1);
  q.push(2);
  q.close();
  CHECK_FALSE(q.drained());
  CHECK(q.pop(1ms) == 1);
  CHECK(q.pop(1ms) == 2);
  CHECK_FALSE(q.pop(1ms).has_value());
  CHECK(q.drained());
}

TEST_CASE("BoundedQueue hands items across threads in order; counters add up", "[live]") {
  constexpr int kItems = 20000;
  SECTION("a consumer that keeps up loses nothing") {
    BoundedQueue<int> q(64, DropPolicy::kDropNewest);
    std::vector<int> got;
    std::thread consumer([&] {
      while (auto v = q.pop(5s)) got.push_back(*v);
    });
    int refused = 0;
    for (int i = 0; i < kItems; ++i) {
      while (q.push(i) == PushResult::kDroppedNewest) {  // back-pressure by retry in this test
        ++refused;
        std::this_thread::yield();
      }
    }
    q.close();
    consumer.join();
    REQUIRE(got.size() == static_cast<std::size_t>(kItems));
    for (int i = 0; i < kItems; ++i) REQUIRE(got[static_cast<std::size_t>(i)] == i);
    const auto s = q.stats();
    CHECK(s.pushed == static_cast<std::uint64_t>(kItems));
    CHECK(s.popped == static_cast<std::uint64_t>(kItems));
    CHECK(s.dropped == static_cast<std::uint64_t>(refused));
    CHECK(s.high_water <= 64);
  }
  SECTION("a stalled consumer: drop-oldest keeps the newest items, never grows") {
    BoundedQueue<int> q(16);
    std::atomic<bool> go{false};
    std::vector<int> got;
    std::thread consumer([&] {
      while (!go) std::this_thread::sleep_for(1ms);
      while (auto v = q.pop(1s)) got.push_back(*v);
    });
    std::thread producer([&] {
      for (int i = 0; i < kItems; ++i) q.push(i);
    });
    producer.join();
    CHECK(q.size() == 16);
    go = true;
    q.close();
    consumer.join();
    REQUIRE(got.size() == 16);
    for (int i = 0; i < 16; ++i) CHECK(got[static_cast<std::size_t>(i)] == kItems - 16 + i);
    const auto s = q.stats();
    CHECK(s.dropped == static_cast<std::uint64_t>(kItems - 16));
    CHECK(s.pushed == static_cast<std::uint64_t>(kItems));
    CHECK(s.high_water == 16);
  }
  SECTION("two producers, two consumers: every item exactly once") {
    BoundedQueue<int> q(8, DropPolicy::kDropNewest);
    std::atomic<long long> sum{0};
    std::atomic<int> count{0};
    auto consume = [&] {
      while (auto v = q.pop(5s)) sum += *v, ++count;
    };
    auto produce = [&](int base) {
      for (int i = 0; i < kItems; ++i)
        while (q.push(base + i) == PushResult::kDroppedNewest) std::this_thread::yield();
    };
    std::thread c1(consume), c2(consume), p1(produce, 0), p2(produce, kItems);
    p1.join();
    p2.join();
    q.close();
    c1.join();
    c2.join();
    CHECK(count.load() == 2 * kItems);
    const long long n = 2LL * kItems;
    CHECK(sum.load() == n * (n - 1) / 2);
  }
}
