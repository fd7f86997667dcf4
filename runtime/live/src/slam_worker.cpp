#include "furrow/live/slam_worker.hpp"

#include <chrono>

namespace furrow::live {

SlamWorker::SlamWorker(slam::System& system, const Options& options)
    : slam_(system),
      o_(options),
      in_(options.capacity + options.max_stereo_in_flight, DropPolicy::kDropNewest),
      // each input gives at most one output, and the caller drains them before handing over
      // more than a queue's worth: this one never fills (outputsLost() counts it if it did)
      out_(options.capacity + options.max_stereo_in_flight, DropPolicy::kDropNewest) {
  slam_.on_frame = [this](const slam::FramePose& f) {
    out_.push(FrameDone{f, o_.geo ? slam_.geoReference() : std::nullopt});
  };
  takeSnapshot();
  thread_ = std::thread([this] { run(); });
}

SlamWorker::~SlamWorker() {
  in_.close();
  if (thread_.joinable()) thread_.join();
  slam_.on_frame = nullptr;
}

bool SlamWorker::hand(Input&& in, std::size_t limit) {
  if (failed_.load()) return false;
  if (in_.size() >= limit) {
    if (!o_.deterministic) {
      ++refused_;
      return false;
    }
    // A deterministic run loses nothing: wait for room (the worker is behind the sensors; the
    // queue holds seconds of IMU data, so this happens only when the SLAM stalls).
    // A failing worker closes the queue, which ends the wait (and the push below refuses).
    while (!in_.waitBelow(limit, std::chrono::seconds(1)) && !in_.closed()) continue;
  }
  return in_.push(std::move(in)) == PushResult::kQueued;
}

// IMU samples and fixes leave max_stereo_in_flight places free, so that a pair is never refused
// for room: the stereo pairs in the queue are at most the ones in flight.
bool SlamWorker::addImu(const imu::ImuSampled& s) { return hand(Input(s), o_.capacity); }
bool SlamWorker::addGnss(const gnss::Fix& fix) { return hand(Input(fix), o_.capacity); }
bool SlamWorker::addStereo(const slam::StereoImages& images) {
  ++stereo_in_flight_;
  if (hand(Input(images), o_.capacity + o_.max_stereo_in_flight)) return true;
  --stereo_in_flight_;
  return false;
}

QueueStats SlamWorker::inputStats() const {
  QueueStats s = in_.stats();
  s.dropped += refused_.load();
  return s;
}

void SlamWorker::run() {
  for (;;) {
    std::optional<Input> in = in_.pop(std::chrono::milliseconds(100));
    if (!in) {
      if (in_.drained()) return;
      continue;
    }
    try {
      if (auto* s = std::get_if<imu::ImuSampled>(&*in)) {
        slam_.addImu(*s);
      } else if (auto* g = std::get_if<gnss::Fix>(&*in)) {
        const auto before = slam_.stats().gnss_rejected;
        slam_.addGnss(*g);
        out_.push(FixDone{*g, slam_.stats().gnss_rejected == before});
        takeSnapshot();
      } else {
        slam_.addStereo(std::get<slam::StereoImages>(*in));  // its frame comes back through on_frame
        --stereo_in_flight_;
        takeSnapshot();
      }
    } catch (...) {
      error_ = std::current_exception();
      stereo_in_flight_ = 0;  // a pair that threw is not in flight: the next one is refused (counted)
      failed_ = true;
      in_.close();
      return;
    }
  }
}

void SlamWorker::takeSnapshot() {
  Snapshot s;
  s.stats = slam_.stats();
  if (o_.geo) s.geo = slam_.geoReference();
  std::lock_guard<std::mutex> lock(snap_m_);
  snap_ = std::move(s);
}

SlamWorker::Snapshot SlamWorker::snapshot() const {
  std::lock_guard<std::mutex> lock(snap_m_);
  return snap_;
}

void SlamWorker::finish() {
  if (finished_) return;
  finished_ = true;
  in_.close();  // the worker takes what is queued, then stops
  if (thread_.joinable()) thread_.join();
  if (error_) std::rethrow_exception(error_);
  slam_.finish();  // on this thread: the worker has ended
  takeSnapshot();
}

}  // namespace furrow::live
