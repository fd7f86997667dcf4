#pragma once
/// @file
/// Hardware-in-the-loop playback of a generated sequence (furrow-sim output, EuRoC/ASL layout
/// plus gnss.nmea) in real time, behind the same interfaces the real devices have:
/// - `NmeaPtyPlayer`: the sequence's gnss.nmea written, epoch by epoch at the epoch's time plus
///   a receiver latency and paced at the configured baud, into the master side of a
///   pseudo-terminal; the GNSS reader opens the slave side with the real `io::SerialPort`;
/// - `loadImuPlayback`: mav0/imu0/data.csv as the samples of the MPU-9250 emulator
///   (`drivers::imu::Mpu9250Emulator`, monotonic clock), read by the real `imu::Mpu9250` driver
///   through its data-ready edges and FIFO;
/// - `PngFrameSource`: mav0/camN/data.csv + PNGs served as a `camera::FrameSource`, each frame
///   at its time stamp.
/// Time mapping: a sequence time t_seq [ns] (furrow-sim stamps are UTC) plays at
/// CLOCK_MONOTONIC t_mono = t_seq − seq0 + mono0 (`HilClock`).
#include <atomic>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "furrow/common/types.hpp"
#include "furrow/drivers/camera/frames.hpp"
#include "furrow/drivers/imu/mpu9250_emulator.hpp"

namespace furrow::live {

/// Sequence time ↔ monotonic time of a playback.
struct HilClock {
  TimeNs seq0_ns = 0;   ///< sequence time that plays at mono0_ns [ns]
  TimeNs mono0_ns = 0;  ///< [ns] CLOCK_MONOTONIC
  TimeNs toMono(TimeNs t_seq) const { return t_seq - seq0_ns + mono0_ns; }
  TimeNs toSeq(TimeNs t_mono) const { return t_mono - mono0_ns + seq0_ns; }
};

/// Sleeps until CLOCK_MONOTONIC `t_ns` or until `stop` is set (checked every 20 ms).
/// Returns false when stopped.
bool sleepUntilMono(TimeNs t_ns, const std::atomic<bool>* stop);

/// The first IMU stamp of a sequence (mav0/imu0/data.csv) [ns]; throws furrow::InvalidInput.
TimeNs sequenceStartNs(const std::filesystem::path& dir);

/// mav0/imu0/data.csv as an emulator playback on the monotonic clock `clock` (samples before
/// `from_seq_ns` and after `to_seq_ns` left out). Throws furrow::InvalidInput for a malformed file.
drivers::imu::EmulatorPlayback loadImuPlayback(const std::filesystem::path& dir, const HilClock& clock,
                                               TimeNs from_seq_ns, TimeNs to_seq_ns);

/// One epoch of an NMEA log: its sentences (with CR LF) and the sequence time of the epoch.
struct NmeaEpoch {
  TimeNs t_seq_ns = 0;
  std::string bytes;
};
/// Groups gnss.nmea into epochs by the sentences' time field; the date is the sequence's
/// (day of `seq0_ns`, advanced past midnight). Throws furrow::InvalidInput when unreadable.
std::vector<NmeaEpoch> loadNmeaEpochs(const std::filesystem::path& file, TimeNs seq0_ns);

/// Plays NMEA epochs into the master side of a new pseudo-terminal on its own thread.
class NmeaPtyPlayer {
 public:
  /// Opens the pty (throws furrow::Error). `latency_ns`: delay between an epoch's time and its
  /// first byte [ns]; `baud`: bytes are paced at 10 bits per byte.
  NmeaPtyPlayer(std::vector<NmeaEpoch> epochs, HilClock clock, TimeNs latency_ns, int baud);
  ~NmeaPtyPlayer();
  NmeaPtyPlayer(const NmeaPtyPlayer&) = delete;
  NmeaPtyPlayer& operator=(const NmeaPtyPlayer&) = delete;

  const std::string& slavePath() const { return slave_path_; }
  /// Starts playing epochs with times in [from_seq_ns, to_seq_ns].
  void start(TimeNs from_seq_ns, TimeNs to_seq_ns);
  void stop();
  bool done() const { return done_.load(); }
  std::uint64_t epochsWritten() const { return epochs_written_.load(); }
  std::uint64_t bytesWritten() const { return bytes_written_.load(); }

 private:
  void run(TimeNs from, TimeNs to);
  std::vector<NmeaEpoch> epochs_;
  HilClock clock_;
  TimeNs latency_ns_;
  int baud_;
  int master_ = -1;
  std::string slave_path_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, done_{false};
  std::atomic<std::uint64_t> epochs_written_{0}, bytes_written_{0};
};

/// PNG frames of one camera of a sequence, served at their time stamps.
class PngFrameSource final : public drivers::camera::FrameSource {
 public:
  /// `cam` is "cam0" or "cam1"; frames with times in [from, to] (sequence time) are served.
  /// `readout_ns`: delay between a frame's stamp and its delivery [ns]. Throws InvalidInput.
  PngFrameSource(const std::filesystem::path& dir, const std::string& cam, const HilClock& clock, TimeNs from_seq_ns,
                 TimeNs to_seq_ns, TimeNs readout_ns = 5'000'000);
  /// The next frame once its time has come; nullopt after `timeout_ms` without one, or at the end.
  std::optional<drivers::camera::RawFrame> next(int timeout_ms) override;
  bool done() const { return next_ >= frames_.size(); }
  std::size_t size() const { return frames_.size(); }
  std::uint64_t unreadable() const { return unreadable_; }

 private:
  struct Entry {
    TimeNs t_seq_ns;
    std::filesystem::path file;
  };
  std::vector<Entry> frames_;
  std::size_t next_ = 0;
  HilClock clock_;
  TimeNs readout_ns_;
  cv::Mat current_;
  std::uint64_t unreadable_ = 0;
};

}  // namespace furrow::live
