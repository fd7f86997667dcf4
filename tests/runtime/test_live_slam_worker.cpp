// The SLAM on its own thread (furrow/live/slam_worker.hpp), on the generated 20 s smoke
// sequence: a deterministic worker gives the trajectory of the System fed directly, bit for
// bit, and loses nothing even through a queue of 4 inputs (the caller waits); every fix comes
// back with the SLAM's verdict; the snapshot has the System's counters. A real-time worker
// whose queue is too small refuses inputs, counts each refusal, never refuses a stereo pair for
// room, and still finishes with finite poses. A SLAM that throws stops the worker: inputs are
// refused, a pair is refused (not left in flight), finish() rethrows, nothing hangs.
#include <catch2/catch.hpp>

#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include "furrow/live/slam_worker.hpp"
#include "slam_sequence.hpp"

using namespace furrow;
using live::SlamWorker;

namespace {

struct WorkerRun {
  std::vector<slam::FramePose> frames;  // FrameDone poses, in order
  std::int64_t fixes_done = 0, fixes_accepted = 0;
  std::uint64_t handed = 0, stereo_handed = 0, stereo_refused = 0;
  live::QueueStats input;
  std::uint64_t outputs_lost = 0;
  SlamWorker::Snapshot snapshot;
  slam::System::Stats stats;  // the System's own after finish()
};

WorkerRun runWorker(std::size_t capacity, bool deterministic) {
  slam::SystemOptions o;
  o.mode = slam::FusionMode::kTight;
  o.deterministic = deterministic;
  slam::System sys(slamtest::rig(), o);
  SlamWorker::Options wo;
  wo.capacity = capacity;
  wo.deterministic = deterministic;
  WorkerRun r;
  {
    SlamWorker w(sys, wo);
    auto drain = [&] {
      while (auto out = w.pop()) {
        if (const auto* d = std::get_if<SlamWorker::FrameDone>(&*out)) {
          r.frames.push_back(d->pose);
        } else {
          ++r.fixes_done;
          r.fixes_accepted += std::get<SlamWorker::FixDone>(*out).accepted;
        }
      }
    };
    slam::AslSource src(slamtest::sequence());
    while (auto e = src.next()) {
      if (const auto* s = std::get_if<imu::ImuSampled>(&*e)) {
        w.addImu(*s);
        ++r.handed;
      } else if (const auto* g = std::get_if<gnss::Fix>(&*e)) {
        w.addGnss(*g);
        ++r.handed;
      } else if (const auto* st = std::get_if<slam::StereoImages>(&*e)) {
        while (!w.canTakeStereo()) {  // as furrow-run: the next pair waits until the worker can take it
          drain();
          std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
        ++r.stereo_handed;
        ++r.handed;
        if (!w.addStereo(*st)) ++r.stereo_refused;
      }
      drain();
    }
    w.finish();
    drain();
    r.input = w.inputStats();
    r.outputs_lost = w.outputsLost();
    r.snapshot = w.snapshot();
    REQUIRE_FALSE(w.failed());
  }
  r.stats = sys.stats();
  return r;
}

}  // namespace

TEST_CASE("SLAM worker: deterministic, the System's trajectory bit for bit, nothing lost", "[live][slam]") {
  const slamtest::Run direct = slamtest::run(slam::FusionMode::kTight);
  REQUIRE(direct.traj.size() > 200);
  const WorkerRun w = runWorker(4, /*deterministic=*/true);
  CHECK(slamtest::sameTrajectory(direct.traj, w.frames));
  CHECK(w.stereo_refused == 0);
  CHECK(w.input.dropped == 0);
  CHECK(w.input.pushed == w.handed);
  CHECK(w.input.high_water >= 4);  // the queue was full: the caller waited for room
  CHECK(w.outputs_lost == 0);
  // every fix came back, with the SLAM's verdict
  CHECK(w.fixes_done == direct.stats.gnss_fixes);
  CHECK(w.fixes_accepted == direct.stats.gnss_fixes - direct.stats.gnss_rejected);
  CHECK(w.fixes_accepted > 0);
  // the snapshot after finish() has the System's counters
  CHECK(w.snapshot.stats.frames == w.stats.frames);
  CHECK(w.snapshot.stats.keyframes == w.stats.keyframes);
  CHECK(w.snapshot.stats.gnss_attached == direct.stats.gnss_attached);
  REQUIRE(w.snapshot.geo.has_value());
  REQUIRE(direct.geo.has_value());
  CHECK(w.snapshot.geo->T_E_W.translation() == direct.geo->T_E_W.translation());
}

TEST_CASE("SLAM worker: real-time with a queue too small refuses and counts, never a stereo pair", "[live][slam][bad_input]") {
  const WorkerRun w = runWorker(2, /*deterministic=*/false);
  CHECK(w.stereo_refused == 0);
  CHECK(w.input.pushed + w.input.dropped == w.handed);
  CHECK(w.input.dropped > 0);  // fed as fast as read: a queue of 2 cannot keep up
  CHECK(w.input.high_water >= 2);
  CHECK(w.outputs_lost == 0);
  CHECK(w.frames.size() <= w.stereo_handed);
  CHECK(!w.frames.empty());
  CHECK(slamtest::allFinite(w.frames));
  CHECK(w.snapshot.stats.frames == w.stats.frames);
}

TEST_CASE("SLAM worker: a SLAM that throws stops the worker; finish() rethrows, nothing hangs", "[live][slam][bad_input]") {
  slam::SystemOptions o;
  o.mode = slam::FusionMode::kTight;
  slam::System sys(slamtest::rig(), o);
  SlamWorker::Options wo;
  wo.deterministic = true;
  // 4: the caller waits for room (waitBelow) when the SLAM throws; the failing worker must wake it
  wo.capacity = GENERATE(std::size_t{4096}, std::size_t{4});
  SlamWorker w(sys, wo);
  // after the worker took on_frame over, before any pair is handed (the queue orders the two)
  sys.on_frame = [](const slam::FramePose&) { throw std::runtime_error("tracking failed (test)"); };
  slam::AslSource src(slamtest::sequence());
  int pairs = 0;
  while (auto e = src.next()) {
    if (w.failed()) break;
    if (const auto* s = std::get_if<imu::ImuSampled>(&*e)) {
      w.addImu(*s);
    } else if (const auto* st = std::get_if<slam::StereoImages>(&*e)) {
      while (!w.canTakeStereo() && !w.failed()) std::this_thread::sleep_for(std::chrono::microseconds(200));
      if (w.failed()) break;
      w.addStereo(*st);
      ++pairs;
    }
  }
  for (int i = 0; i < 5000 && !w.failed(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  REQUIRE(w.failed());
  CHECK(pairs < 60);  // it failed at the first tracked frame, within the first seconds
  if (wo.capacity == 4) CHECK(w.inputStats().high_water >= 4);  // the queue filled: the caller waited
  CHECK_FALSE(w.addImu(imu::ImuSampled{}));
  CHECK(w.canTakeStereo());  // the pair that threw is not left in flight
  CHECK_FALSE(w.addStereo(slam::StereoImages{}));
  CHECK_THROWS_AS(w.finish(), std::runtime_error);
  CHECK_NOTHROW(w.finish());  // once
}
