#pragma once
/// @file
/// A fixed-capacity multi-producer / multi-consumer queue for the hand-off from a device's
/// reader thread to the live loop (and from there to the SLAM thread). It never grows: when it
/// is full, `push` applies the queue's drop policy and counts what it dropped.
///
/// Drop policies:
/// - `DropPolicy::kDropOldest` (default): the oldest queued item is discarded to make room for
///   the new one. For sensor streams this keeps the newest data, which is what a real-time
///   estimator wants after a stall (stale frames are worth less than fresh ones).
/// - `DropPolicy::kDropNewest`: the new item is refused and the queue keeps its contents
///   (for streams where continuity of the oldest data matters more).
/// Either way `push` never blocks, so a slow consumer can never stall a reader thread (and the
/// device driver behind it, whose own buffers would then overflow). A producer that must lose
/// nothing (a deterministic run) waits for room first with `waitBelow`.
///
/// Shutdown: `close()` wakes every waiting consumer (and producer in `waitBelow`); after it
/// `push` refuses items (counted as `rejected_closed`, not as drops) and `pop` returns the items
/// still queued, then nullopt.
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>

namespace furrow::live {

enum class DropPolicy : std::uint8_t { kDropOldest, kDropNewest };

/// Counters of a queue (a consistent snapshot).
struct QueueStats {
  std::uint64_t pushed = 0;           ///< items accepted by push (including ones dropped later)
  std::uint64_t popped = 0;           ///< items handed to a consumer
  std::uint64_t dropped = 0;          ///< items lost to the drop policy
  std::uint64_t rejected_closed = 0;  ///< pushes after close()
  std::size_t high_water = 0;         ///< largest number of items queued at once
  std::size_t size = 0;               ///< items queued now
  std::size_t capacity = 0;
};

/// Outcome of one push.
enum class PushResult : std::uint8_t {
  kQueued,          ///< queued, nothing lost
  kDroppedOldest,   ///< queued; the oldest item was discarded to make room
  kDroppedNewest,   ///< the queue was full and this item was discarded
  kClosed,          ///< the queue is closed; the item was discarded
};

template <typename T>
class BoundedQueue {
 public:
  /// `capacity` ≥ 1 items; throws std::invalid_argument for 0.
  explicit BoundedQueue(std::size_t capacity, DropPolicy policy = DropPolicy::kDropOldest)
      : capacity_(capacity), policy_(policy) {
    if (capacity == 0) throw std::invalid_argument("BoundedQueue: capacity must be at least 1");
  }
  BoundedQueue(const BoundedQueue&) = delete;
  BoundedQueue& operator=(const BoundedQueue&) = delete;

  /// Adds an item without ever blocking (see the drop policies).
  PushResult push(T item) {
    PushResult r = PushResult::kQueued;
    {
      std::lock_guard<std::mutex> lock(m_);
      if (closed_) {
        ++stats_.rejected_closed;
        return PushResult::kClosed;
      }
      if (items_.size() >= capacity_) {
        ++stats_.dropped;
        if (policy_ == DropPolicy::kDropNewest) return PushResult::kDroppedNewest;
        items_.pop_front();
        r = PushResult::kDroppedOldest;
      }
      items_.push_back(std::move(item));
      ++stats_.pushed;
      if (items_.size() > stats_.high_water) stats_.high_water = items_.size();
    }
    cv_.notify_one();
    return r;
  }

  /// Waits at most `timeout` for an item. Returns nullopt on timeout, or when the queue is
  /// closed and empty.
  template <typename Rep, typename Period>
  std::optional<T> pop(std::chrono::duration<Rep, Period> timeout) {
    std::unique_lock<std::mutex> lock(m_);
    if (!cv_.wait_for(lock, timeout, [&] { return !items_.empty() || closed_; })) return std::nullopt;
    return takeLocked();
  }
  /// The next item if one is queued now (never waits).
  std::optional<T> tryPop() {
    std::lock_guard<std::mutex> lock(m_);
    return takeLocked();
  }
  /// Waits at most `timeout` until fewer than `n` items are queued. True: there is room; false:
  /// timed out, or the queue is closed (close() wakes the waiter).
  template <typename Rep, typename Period>
  bool waitBelow(std::size_t n, std::chrono::duration<Rep, Period> timeout) {
    std::unique_lock<std::mutex> lock(m_);
    return room_cv_.wait_for(lock, timeout, [&] { return items_.size() < n || closed_; }) && !closed_;
  }
  /// A copy of the oldest item, if any (does not remove it).
  std::optional<T> peek() const {
    std::lock_guard<std::mutex> lock(m_);
    if (items_.empty()) return std::nullopt;
    return items_.front();
  }

  /// Refuse further pushes and wake all waiting consumers (and producers in waitBelow).
  void close() {
    {
      std::lock_guard<std::mutex> lock(m_);
      closed_ = true;
    }
    cv_.notify_all();
    room_cv_.notify_all();
  }
  bool closed() const {
    std::lock_guard<std::mutex> lock(m_);
    return closed_;
  }
  /// Closed and nothing left to pop.
  bool drained() const {
    std::lock_guard<std::mutex> lock(m_);
    return closed_ && items_.empty();
  }
  std::size_t size() const {
    std::lock_guard<std::mutex> lock(m_);
    return items_.size();
  }
  std::size_t capacity() const { return capacity_; }
  DropPolicy policy() const { return policy_; }
  QueueStats stats() const {
    std::lock_guard<std::mutex> lock(m_);
    QueueStats s = stats_;
    s.size = items_.size();
    s.capacity = capacity_;
    return s;
  }

 private:
  std::optional<T> takeLocked() {
    if (items_.empty()) return std::nullopt;
    std::optional<T> out(std::move(items_.front()));
    items_.pop_front();
    ++stats_.popped;
    room_cv_.notify_all();  // no system call without a waiter
    return out;
  }

  const std::size_t capacity_;
  const DropPolicy policy_;
  mutable std::mutex m_;
  std::condition_variable cv_;       // an item or close(), for consumers
  std::condition_variable room_cv_;  // a pop or close(), for waitBelow
  std::deque<T> items_;
  QueueStats stats_;
  bool closed_ = false;
};

}  // namespace furrow::live
