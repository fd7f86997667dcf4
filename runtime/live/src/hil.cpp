#include "furrow/live/hil.hpp"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "furrow/common/error.hpp"
#include "furrow/drivers/gnss/nmea.hpp"
#include "furrow/drivers/io/byte_stream.hpp"
#include "tty.hpp"

namespace furrow::live {
namespace fs = std::filesystem;

namespace {
constexpr TimeNs kNsPerDay = 86'400'000'000'000LL;
constexpr TimeNs kStopPollNs = 20'000'000;    ///< sleepUntilMono checks its stop flag this often [ns]
constexpr TimeNs kPtyFullRetryNs = 1'000'000;  ///< wait before writing again to a full pty [ns]

/// Splits "a,b,c" (no quoting in these files).
std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream is(line);
  while (std::getline(is, cur, ',')) out.push_back(cur);
  return out;
}

}  // namespace

bool sleepUntilMono(TimeNs t_ns, const std::atomic<bool>* stop) {
  for (;;) {
    if (stop && stop->load()) return false;
    const TimeNs now = drivers::io::monotonicNowNs();
    if (now >= t_ns) return true;
    const TimeNs step = std::min<TimeNs>(t_ns - now, kStopPollNs);
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(step / 1'000'000'000LL);
    ts.tv_nsec = static_cast<long>(step % 1'000'000'000LL);
    nanosleep(&ts, nullptr);
  }
}

TimeNs sequenceStartNs(const slam::AslDataset& seq) {
  if (seq.imu.empty()) throw InvalidInput((seq.root / "mav0/imu0/data.csv").string() + ": no sample");
  return seq.imu.front().t_ns;
}

drivers::imu::EmulatorPlayback loadImuPlayback(const slam::AslDataset& seq, const HilClock& clock, TimeNs from_seq_ns,
                                               TimeNs to_seq_ns) {
  drivers::imu::EmulatorPlayback p;
  for (const imu::ImuSampled& s : seq.imu) {
    if (s.t_ns < from_seq_ns || s.t_ns > to_seq_ns) continue;
    p.t_ns.push_back(clock.toMono(s.t_ns));
    p.gyro_rad_s.push_back(s.gyro);
    p.accel_m_s2.push_back(s.accel);
  }
  return p;
}

std::vector<NmeaEpoch> loadNmeaEpochs(const fs::path& file, TimeNs seq0_ns) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InvalidInput(file.string() + ": cannot read");
  const TimeNs day0 = (seq0_ns / kNsPerDay) * kNsPerDay;
  std::vector<NmeaEpoch> out;
  std::string line;
  std::optional<std::int64_t> cur_tod, prev_tod;
  TimeNs day = day0;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] != '$') continue;
    // the time field of sentences that have one (GGA, RMC, GST, GNS, ZDA: field 1; GLL: field 5)
    std::optional<std::int64_t> tod;
    const auto addr = drivers::gnss::nmea::parseAddress(line);
    const auto fields = splitCsv(line.substr(0, line.find('*')));
    if (addr && fields.size() > 1) {
      using drivers::gnss::nmea::SentenceType;
      const std::size_t k = addr->type == SentenceType::kGLL ? 5 : 1;
      if (addr->type != SentenceType::kGSA && addr->type != SentenceType::kVTG && fields.size() > k)
        tod = drivers::gnss::nmea::parseTimeOfDay(fields[k]);
    }
    if (tod && (!cur_tod || *tod != *cur_tod)) {
      if (prev_tod && *tod < *prev_tod) day += kNsPerDay;  // past midnight
      prev_tod = tod;
      cur_tod = tod;
      out.push_back(NmeaEpoch{day + *tod, {}});
    }
    if (out.empty()) continue;  // timeless sentences before the first epoch
    out.back().bytes += line + "\r\n";
  }
  return out;
}

namespace {
std::atomic<int> g_player_count{0};
}

NmeaPtyPlayer::NmeaPtyPlayer(std::vector<NmeaEpoch> epochs, HilClock clock, TimeNs latency_ns, int baud)
    : epochs_(std::move(epochs)), clock_(clock), latency_ns_(latency_ns), baud_(baud) {
  // The reader opens a symbolic link, as it would a udev name such as /dev/gnss0: a re-opened
  // pty (after a hang-up) has another slave path, and the link is moved to it.
  slave_path_ = (std::filesystem::temp_directory_path() /
                 ("furrow-hil-gnss-" + std::to_string(::getpid()) + "-" + std::to_string(g_player_count++)))
                    .string();
  openPty();
}

void NmeaPtyPlayer::openPty() {
  detail::RawPty pty = detail::openRawPty();
  const std::string tmp = slave_path_ + ".new";
  std::error_code ec;
  std::filesystem::remove(tmp, ec);
  std::filesystem::create_symlink(pty.slave_path, tmp, ec);
  if (!ec) std::filesystem::rename(tmp, slave_path_, ec);  // atomic: the link always exists
  if (ec) {
    std::error_code ec2;
    std::filesystem::remove(tmp, ec2);
    ::close(pty.master_fd);
    throw Error("HIL: cannot link " + slave_path_ + " to " + pty.slave_path + ": " + ec.message());
  }
  master_ = pty.master_fd;
}

NmeaPtyPlayer::~NmeaPtyPlayer() {
  stop();
  if (master_ >= 0) ::close(master_);
  std::error_code ec;
  std::filesystem::remove(slave_path_, ec);
}

void NmeaPtyPlayer::scheduleHangup(TimeNs at_seq_ns, TimeNs duration_ns) {
  hangup_at_seq_ns_ = at_seq_ns;
  hangup_ns_ = std::max<TimeNs>(duration_ns, 0);
}

void NmeaPtyPlayer::start(TimeNs from, TimeNs to) {
  stop_ = false;
  done_ = false;
  thread_ = std::thread([this, from, to] { run(from, to); });
}

void NmeaPtyPlayer::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void NmeaPtyPlayer::run(TimeNs from, TimeNs to) {
  const double ns_per_byte = baud_ > 0 ? 10.0 * 1e9 / baud_ : 0.0;
  for (const NmeaEpoch& e : epochs_) {
    if (e.t_seq_ns < from) continue;
    if (e.t_seq_ns > to) break;
    if (hangup_at_seq_ns_ && e.t_seq_ns >= *hangup_at_seq_ns_ && e.t_seq_ns < *hangup_at_seq_ns_ + hangup_ns_) {
      if (master_ >= 0) {
        // the receiver unplugged, at the hang-up's time: the master closed (the reader gets a
        // hang-up), the device link pointed nowhere (as /dev/gnss0 goes away with the USB device;
        // the pty's number may be taken by another process meanwhile), its epochs lost
        if (!sleepUntilMono(clock_.toMono(*hangup_at_seq_ns_), &stop_)) break;
        std::error_code ec;
        const std::string tmp = slave_path_ + ".new";
        std::filesystem::remove(tmp, ec);
        std::filesystem::create_symlink(slave_path_ + ".unplugged", tmp, ec);
        if (!ec) std::filesystem::rename(tmp, slave_path_, ec);
        if (ec) std::filesystem::remove(tmp, ec);
        ::close(master_);
        master_ = -1;
        ++hangups_;
      }
      ++epochs_skipped_;
      continue;
    }
    if (master_ < 0 && hangup_at_seq_ns_) {
      // plugged in again: a new pty behind the same link, from the first epoch after the hang-up
      if (!sleepUntilMono(clock_.toMono(*hangup_at_seq_ns_ + hangup_ns_), &stop_)) break;
      try {
        openPty();
      } catch (const std::exception&) {
        break;  // no pty: the player ends (done), the reader keeps retrying
      }
    }
    TimeNs t = clock_.toMono(e.t_seq_ns) + latency_ns_;
    if (!sleepUntilMono(t, &stop_)) break;
    // one sentence at a time, each at the time its last byte leaves the UART
    std::size_t a = 0;
    while (a < e.bytes.size() && !stop_) {
      std::size_t b = e.bytes.find('\n', a);
      b = b == std::string::npos ? e.bytes.size() : b + 1;
      std::size_t off = a;
      while (off < b && !stop_) {
        const ssize_t w = ::write(master_, e.bytes.data() + off, b - off);
        if (w > 0) {
          off += static_cast<std::size_t>(w);
          bytes_written_ += static_cast<std::uint64_t>(w);
        } else if (w < 0 && errno != EAGAIN && errno != EINTR && errno != EIO) {
          break;  // pty gone
        } else {
          sleepUntilMono(drivers::io::monotonicNowNs() + kPtyFullRetryNs, &stop_);
        }
      }
      t += static_cast<TimeNs>(ns_per_byte * static_cast<double>(b - a));
      a = b;
      if (a < e.bytes.size()) sleepUntilMono(t, &stop_);
    }
    ++epochs_written_;
  }
  done_ = true;
}

PngFrameSource::PngFrameSource(const slam::AslDataset& seq, Camera cam, const HilClock& clock, TimeNs from_seq_ns,
                               TimeNs to_seq_ns, TimeNs readout_ns)
    : clock_(clock), readout_ns_(readout_ns) {
  for (const slam::StereoFrameRecord& f : seq.frames) {
    if (f.t_ns < from_seq_ns || f.t_ns > to_seq_ns) continue;
    frames_.push_back({f.t_ns, cam == Camera::kLeft ? f.left : f.right});
  }
}

std::optional<drivers::camera::RawFrame> PngFrameSource::next(int timeout_ms) {
  if (next_ >= frames_.size()) return std::nullopt;
  const Entry& e = frames_[next_];
  const TimeNs due = clock_.toMono(e.t_seq_ns) + readout_ns_;
  const TimeNs limit = drivers::io::monotonicNowNs() + static_cast<TimeNs>(timeout_ms) * 1'000'000;
  if (due > limit) {
    sleepUntilMono(limit, nullptr);
    return std::nullopt;
  }
  sleepUntilMono(due, nullptr);
  const std::uint32_t seq = static_cast<std::uint32_t>(next_);
  ++next_;
  current_ = cv::imread(e.file.string(), cv::IMREAD_GRAYSCALE);
  if (current_.empty() || !current_.isContinuous()) {
    ++unreadable_;
    return std::nullopt;  // a camera that failed to deliver this frame (the sequence gap shows it)
  }
  drivers::camera::RawFrame f;
  f.data = std::span<const std::uint8_t>(current_.data, current_.total());
  f.format = drivers::camera::PixelFormat::kGrey;
  f.width = current_.cols;
  f.height = current_.rows;
  f.stride_bytes = current_.cols;
  f.t_ns = clock_.toMono(e.t_seq_ns);
  f.sequence = seq;
  return f;
}

}  // namespace furrow::live
