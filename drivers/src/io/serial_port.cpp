#include "furrow/drivers/io/serial_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <type_traits>

#include "furrow/common/error.hpp"

namespace furrow::drivers::io {

std::int64_t monotonicNowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

static_assert(std::is_same_v<speed_t, unsigned int>, "termiosSpeed returns speed_t as unsigned int");

namespace {
// The termios constant of each of kSupportedBauds (B0 for any other rate).
constexpr speed_t speedConstant(int baud) {
  switch (baud) {
    case 4800: return B4800;
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    default: return B0;
  }
}
static_assert([] {
  for (int b : kSupportedBauds)
    if (speedConstant(b) == B0) return false;
  return true;
}(), "every rate of kSupportedBauds needs its termios constant in speedConstant");

std::string speedName(speed_t sp) {
  for (int b : kSupportedBauds)
    if (speedConstant(b) == sp) return std::to_string(b) + " bit/s";
  return "termios speed " + std::to_string(sp);
}
}  // namespace

unsigned int termiosSpeed(int baud, const std::string& who) {
  if (!isSupportedBaud(baud)) {
    std::string list;
    for (int b : kSupportedBauds) list += (list.empty() ? "" : ", ") + std::to_string(b);
    throw InvalidInput(who + ": unsupported baud rate " + std::to_string(baud) + " (supported: " + list + ")");
  }
  return speedConstant(baud);
}

std::string termiosMismatch(int fd, const termios& wanted) {
  termios got{};
  if (tcgetattr(fd, &got) != 0) {
    const int e = errno;
    return std::string("tcgetattr: ") + std::strerror(e);
  }
  // what cfmakeraw clears, and the character format (8N1)
  constexpr tcflag_t kIflag = IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON;
  constexpr tcflag_t kOflag = OPOST;
  constexpr tcflag_t kLflag = ECHO | ECHONL | ICANON | ISIG | IEXTEN;
  constexpr tcflag_t kCflag = CSIZE | PARENB | CSTOPB;
  std::string what;
  const auto add = [&](const std::string& w) { what += (what.empty() ? "" : "; ") + w; };
  // Some USB-serial drivers read the speed back as BOTHER (CBAUDEX alone: the rate is only in
  // termios2's c_ospeed, which termios cannot see): not a mismatch we can tell, so accepted.
#ifdef CBAUDEX
  const bool speed_unknown = cfgetospeed(&got) == CBAUDEX;
#else
  const bool speed_unknown = false;
#endif
  if (!speed_unknown && (cfgetospeed(&got) != cfgetospeed(&wanted) || cfgetispeed(&got) != cfgetispeed(&wanted)))
    add("the speed reads back as " + speedName(cfgetospeed(&got)) + ", not " + speedName(cfgetospeed(&wanted)));
  if ((got.c_iflag & kIflag) != (wanted.c_iflag & kIflag) || (got.c_oflag & kOflag) != (wanted.c_oflag & kOflag) ||
      (got.c_lflag & kLflag) != (wanted.c_lflag & kLflag))
    add("raw mode did not take");
  if ((got.c_cflag & kCflag) != (wanted.c_cflag & kCflag)) add("the character format (8N1) did not take");
  if (got.c_cc[VMIN] != wanted.c_cc[VMIN] || got.c_cc[VTIME] != wanted.c_cc[VTIME]) add("VMIN/VTIME did not take");
  return what;
}

SerialPort::SerialPort(SerialConfig cfg) : SerialPort(std::move(cfg), Later{}) {
  if (!isOpen()) throw Error("serial: cannot open " + cfg_.device + ": " + last_error_);
}

SerialPort::SerialPort(SerialConfig cfg, Later) : cfg_(std::move(cfg)) {
  termiosSpeed(cfg_.baud);  // validate early
  if (cfg_.retry_period_ms <= 0) throw InvalidInput("serial: retry period must be positive");
  tryOpen();
}

SerialPort SerialPort::openLater(SerialConfig cfg) { return SerialPort(std::move(cfg), Later{}); }

SerialPort::SerialPort(SerialPort&& o) noexcept
    : cfg_(std::move(o.cfg_)), fd_(o.fd_), next_retry_ns_(o.next_retry_ns_), stats_(o.stats_),
      last_error_(std::move(o.last_error_)) {
  o.fd_ = -1;
}

SerialPort::~SerialPort() { closeFd(); }

void SerialPort::closeFd() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SerialPort::tryOpen() {
  next_retry_ns_ = monotonicNowNs() + static_cast<std::int64_t>(cfg_.retry_period_ms) * 1000000LL;
  const int fd = ::open(cfg_.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    last_error_ = std::strerror(errno);
    ++stats_.failed_opens;
    return false;
  }
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    last_error_ = std::string("not a tty: ") + std::strerror(errno);
    ::close(fd);
    ++stats_.failed_opens;
    return false;
  }
  cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const speed_t sp = termiosSpeed(cfg_.baud);
  cfsetispeed(&tio, sp);
  cfsetospeed(&tio, sp);
  if (tcsetattr(fd, TCSANOW, &tio) != 0) {
    last_error_ = std::string("tcsetattr: ") + std::strerror(errno);
    ::close(fd);
    ++stats_.failed_opens;
    return false;
  }
  if (std::string m = termiosMismatch(fd, tio); !m.empty()) {
    last_error_ = "tcsetattr did not take: " + m;
    ::close(fd);
    ++stats_.failed_opens;
    return false;
  }
  tcflush(fd, TCIFLUSH);
  fd_ = fd;
  ++stats_.opens;
  last_error_.clear();
  return true;
}

ReadResult SerialPort::read(std::span<std::uint8_t> buf, int timeout_ms) {
  ReadResult r;
  if (fd_ < 0) {
    // wait for the next retry instant (bounded by the timeout), then try to reopen
    const std::int64_t now = monotonicNowNs();
    const std::int64_t wait_ns = next_retry_ns_ - now;
    if (wait_ns > 0) {
      const std::int64_t sleep_ns = std::min<std::int64_t>(wait_ns, timeout_ms * 1000000LL);
      timespec ts{static_cast<time_t>(sleep_ns / 1000000000LL), static_cast<long>(sleep_ns % 1000000000LL)};
      nanosleep(&ts, nullptr);
      if (sleep_ns < wait_ns) {
        r.status = ReadResult::Status::kTimeout;
        r.t_ns = monotonicNowNs();
        return r;
      }
    }
    if (!tryOpen()) {
      r.status = ReadResult::Status::kTimeout;
      r.t_ns = monotonicNowNs();
      return r;
    }
  }
  pollfd p{fd_, POLLIN, 0};
  const int pr = ::poll(&p, 1, timeout_ms);
  r.t_ns = monotonicNowNs();
  if (pr < 0) {
    if (errno == EINTR) return r;  // timeout-like
    last_error_ = std::strerror(errno);
  } else if (pr == 0) {
    return r;
  } else if (p.revents & POLLIN) {
    const ssize_t n = ::read(fd_, buf.data(), buf.size());
    if (n > 0) {
      r.status = ReadResult::Status::kData;
      r.n = static_cast<std::size_t>(n);
      stats_.bytes += r.n;
      return r;
    }
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) return r;
    last_error_ = n == 0 ? "end of file (hang-up)" : std::strerror(errno);
  } else {
    last_error_ = (p.revents & POLLHUP) ? "hang-up" : "poll error";
  }
  // the device is gone: close, count, retry later
  closeFd();
  ++stats_.disconnects;
  next_retry_ns_ = monotonicNowNs() + static_cast<std::int64_t>(cfg_.retry_period_ms) * 1000000LL;
  r.status = ReadResult::Status::kDisconnected;
  return r;
}

FileStream::FileStream(const std::string& path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw Error("cannot open " + path + ": " + std::strerror(errno));
}

FileStream::~FileStream() {
  if (fd_ >= 0) ::close(fd_);
}

ReadResult FileStream::read(std::span<std::uint8_t> buf, int /*timeout_ms*/) {
  ReadResult r;
  r.t_ns = monotonicNowNs();
  const ssize_t n = ::read(fd_, buf.data(), buf.size());
  if (n > 0) {
    r.status = ReadResult::Status::kData;
    r.n = static_cast<std::size_t>(n);
  } else if (n == 0) {
    r.status = ReadResult::Status::kEnd;
  } else {
    if (errno == EINTR) return r;
    throw Error(std::string("read error: ") + std::strerror(errno));
  }
  return r;
}

}  // namespace furrow::drivers::io
