#pragma once
/// @file
/// Hardware-in-the-loop playback of a generated sequence (furrow-sim output, EuRoC/ASL layout
/// plus gnss.nmea) in real time, behind the same interfaces the real devices have:
/// - `NmeaPtyPlayer`: the sequence's gnss.nmea written, epoch by epoch at the epoch's time plus
///   a receiver latency and paced at the configured baud, into the master side of a
///   pseudo-terminal; the GNSS reader opens the slave side with the real `io::SerialPort`;
/// - `loadImuPlayback`: the sequence's IMU samples (mav0/imu0) as the samples of the MPU-9250
///   emulator (`drivers::imu::Mpu9250Emulator`, monotonic clock), read by the real
///   `imu::Mpu9250` driver through its data-ready edges and FIFO;
/// - `PngFrameSource`: the PNGs of one camera of the sequence's stereo pairs served as a
///   `camera::FrameSource`, each frame at its time stamp.
/// The sequence itself is read by `slam::loadAslDataset` (the reader `furrow-slam` uses); this
/// file only maps its times onto the monotonic clock.
/// Time mapping: a sequence time t_seq [ns] (furrow-sim stamps are UTC) plays at
/// CLOCK_MONOTONIC t_mono = t_seq − seq0 + mono0 (`HilClock`).
#include <atomic>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "furrow/common/types.hpp"
#include "furrow/drivers/camera/frames.hpp"
#include "furrow/drivers/imu/mpu9250_emulator.hpp"
#include "furrow/slam/asl_dataset.hpp"

namespace furrow::live {

/// Sequence time ↔ monotonic time of a playback.
struct HilClock {
  TimeNs seq0_ns = 0;   ///< sequence time that plays at mono0_ns [ns]
  TimeNs mono0_ns = 0;  ///< [ns] CLOCK_MONOTONIC
  /// CLOCK_MONOTONIC time [ns] at which the sequence time `t_seq_ns` [ns] plays.
  TimeNs toMono(TimeNs t_seq_ns) const { return t_seq_ns - seq0_ns + mono0_ns; }
  /// Sequence time [ns] that plays at CLOCK_MONOTONIC `t_mono_ns` [ns].
  TimeNs toSeq(TimeNs t_mono_ns) const { return t_mono_ns - mono0_ns + seq0_ns; }
};

/// Sleeps until CLOCK_MONOTONIC `t_ns` [ns] or until `stop` is set (checked every 20 ms).
/// Returns false when stopped.
bool sleepUntilMono(TimeNs t_ns, const std::atomic<bool>* stop);

/// The first IMU stamp of a sequence [ns] (sequence time); throws furrow::InvalidInput when
/// it has no IMU sample.
TimeNs sequenceStartNs(const slam::AslDataset& seq);

/// The sequence's IMU samples with sequence times in [from_seq_ns, to_seq_ns] [ns] as an
/// emulator playback, stamped on the monotonic clock by `clock`.
drivers::imu::EmulatorPlayback loadImuPlayback(const slam::AslDataset& seq, const HilClock& clock,
                                               TimeNs from_seq_ns, TimeNs to_seq_ns);

/// One epoch of an NMEA log: its sentences (with CR LF) and the sequence time of the epoch.
struct NmeaEpoch {
  TimeNs t_seq_ns = 0;  ///< [ns] sequence time (UTC for furrow-sim)
  std::string bytes;    ///< the epoch's sentences, each ending with CR LF
};
/// Groups gnss.nmea into epochs by the sentences' time field; the date is the sequence's
/// (day of `seq0_ns` [ns], advanced past midnight). Throws furrow::InvalidInput when unreadable.
std::vector<NmeaEpoch> loadNmeaEpochs(const std::filesystem::path& file, TimeNs seq0_ns);

/// Plays NMEA epochs into the master side of a new pseudo-terminal on its own thread.
class NmeaPtyPlayer {
 public:
  /// Opens the pty (throws furrow::Error). `latency_ns`: delay between an epoch's time and its
  /// first byte [ns]; `baud` [bit/s]: bytes are paced at 10 bits per byte (0: not paced).
  NmeaPtyPlayer(std::vector<NmeaEpoch> epochs, HilClock clock, TimeNs latency_ns, int baud);
  ~NmeaPtyPlayer();
  NmeaPtyPlayer(const NmeaPtyPlayer&) = delete;
  NmeaPtyPlayer& operator=(const NmeaPtyPlayer&) = delete;

  /// The device the GNSS reader opens: a symbolic link (in the temporary folder) to the pty's
  /// slave side, moved to the new pty when one is opened after a hang-up.
  const std::string& slavePath() const { return slave_path_; }
  /// Fault injection, before `start`: the epochs with sequence times in [at_seq_ns,
  /// at_seq_ns + duration_ns) [ns] are not written; at the first of them the master side is
  /// closed (the reader sees a hang-up, as when a USB receiver is unplugged), and at the end a
  /// new pty is opened behind the same link (plugged in again).
  void scheduleHangup(TimeNs at_seq_ns, TimeNs duration_ns);
  /// Hang-ups done / epochs not written because of them.
  std::uint64_t hangups() const { return hangups_.load(); }
  std::uint64_t epochsSkipped() const { return epochs_skipped_.load(); }
  /// Starts playing epochs with sequence times in [from_seq_ns, to_seq_ns] [ns].
  void start(TimeNs from_seq_ns, TimeNs to_seq_ns);
  /// Stops the playing thread and waits for it (the epoch being written is cut short).
  void stop();
  /// The last epoch to play was written.
  bool done() const { return done_.load(); }
  /// Epochs written so far.
  std::uint64_t epochsWritten() const { return epochs_written_.load(); }
  /// Bytes written so far.
  std::uint64_t bytesWritten() const { return bytes_written_.load(); }

 private:
  void run(TimeNs from, TimeNs to);
  void openPty();  // a new pty, the link moved to its slave; throws furrow::Error
  std::vector<NmeaEpoch> epochs_;
  HilClock clock_;
  TimeNs latency_ns_;
  int baud_;
  int master_ = -1;
  std::string slave_path_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, done_{false};
  std::atomic<std::uint64_t> epochs_written_{0}, bytes_written_{0};
  std::optional<TimeNs> hangup_at_seq_ns_;
  TimeNs hangup_ns_ = 0;
  std::atomic<std::uint64_t> hangups_{0}, epochs_skipped_{0};
};

/// PNG frames of one camera of a sequence's stereo pairs, served at their time stamps.
class PngFrameSource final : public drivers::camera::FrameSource {
 public:
  enum class Camera : std::uint8_t { kLeft, kRight };  ///< cam0, cam1
  /// Default delay between a frame's stamp and its delivery [ns].
  static constexpr TimeNs kDefaultReadoutNs = 5'000'000;
  /// Serves `cam`'s image of the pairs of `seq` with sequence times in [from_seq_ns,
  /// to_seq_ns] [ns]; `readout_ns`: delay between a frame's stamp and its delivery [ns].
  PngFrameSource(const slam::AslDataset& seq, Camera cam, const HilClock& clock, TimeNs from_seq_ns,
                 TimeNs to_seq_ns, TimeNs readout_ns = kDefaultReadoutNs);
  /// The next frame once its time has come (stamped on the monotonic clock); nullopt after
  /// `timeout_ms` [ms] without one, for an unreadable PNG, or at the end.
  std::optional<drivers::camera::RawFrame> next(int timeout_ms) override;
  /// Every frame was served.
  bool done() const { return next_ >= frames_.size(); }
  /// Frames to serve.
  std::size_t size() const { return frames_.size(); }
  /// PNGs that could not be read (served as nullopt).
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
