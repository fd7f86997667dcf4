// The serial transport on real kernel ttys (openpty): raw mode, poll timeouts, a hang-up in the
// middle of a capture and the reconnection to a new tty behind the same udev-style symlink.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include "furrow/common/error.hpp"
#include "furrow/drivers/gnss/receiver.hpp"
#include "furrow/drivers/io/serial_port.hpp"
#include "gpsd_reference.hpp"

namespace fs = std::filesystem;
using namespace furrow::drivers;

namespace {

struct Pty {
  int master = -1;
  std::string slave_path;
  Pty() {
    int slave = -1;
    char name[256];
    REQUIRE(openpty(&master, &slave, name, nullptr, nullptr) == 0);
    slave_path = name;
    ::close(slave);  // the driver opens it by name
  }
  void hangUp() {
    if (master >= 0) ::close(master);
    master = -1;
  }
  ~Pty() { hangUp(); }
  void write(const std::uint8_t* p, std::size_t n) {
    while (n > 0) {
      const ssize_t w = ::write(master, p, n);
      if (w < 0) {
        if (errno == EAGAIN || errno == EINTR) {
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
          continue;
        }
        FAIL("write to pty master failed");
      }
      p += w, n -= static_cast<std::size_t>(w);
    }
  }
};

void pointLink(const fs::path& link, const std::string& target) {
  const fs::path tmp = link.string() + ".new";
  fs::remove(tmp);
  fs::create_symlink(target, tmp);
  fs::rename(tmp, link);  // atomic, as udev does
}

fs::path tempDir() {
  char tmpl[] = "/tmp/furrow-serial-XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  return tmpl;
}

}  // namespace

TEST_CASE("serial: clear errors for a missing device and a bad baud rate", "[serial]") {
  io::SerialConfig cfg;
  cfg.device = "/dev/does-not-exist-furrow";
  CHECK_THROWS_AS(io::SerialPort(cfg), furrow::Error);
  auto later = io::SerialPort::openLater(cfg);
  CHECK_FALSE(later.isOpen());
  CHECK(later.lastError().find("No such file") != std::string::npos);
  cfg.baud = 12345;
  CHECK_THROWS_AS(io::SerialPort(cfg), furrow::InvalidInput);
  cfg.baud = 115200;
  cfg.device = "/dev/null";  // exists but is not a tty
  CHECK_THROWS_AS(io::SerialPort(cfg), furrow::Error);
}

TEST_CASE("serial: one list of supported baud rates, named in the error", "[serial]") {
  CHECK(io::kSupportedBauds.front() == 4800);
  CHECK(io::kSupportedBauds.back() == 921600);
  for (int b : io::kSupportedBauds) {
    CHECK(io::isSupportedBaud(b));
    CHECK_NOTHROW(io::termiosSpeed(b));
  }
  CHECK(io::termiosSpeed(9600) == B9600);
  CHECK(io::termiosSpeed(921600) == B921600);
  for (int b : {0, -9600, 1200, 12345, 1000000}) CHECK_FALSE(io::isSupportedBaud(b));
  try {
    io::termiosSpeed(12345, "gnss");
    FAIL("12345 bit/s accepted");
  } catch (const furrow::InvalidInput& e) {
    CHECK(std::string(e.what()) ==
          "gnss: unsupported baud rate 12345 (supported: 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)");
  }
}

TEST_CASE("serial: settings are read back after tcsetattr", "[serial]") {
  Pty pty;
  const int fd = ::open(pty.slave_path.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
  REQUIRE(fd >= 0);
  termios cooked{};
  REQUIRE(tcgetattr(fd, &cooked) == 0);
  CHECK(io::termiosMismatch(fd, cooked).empty());
  // what a tty that ignored the settings would read back: the cooked mode, at another speed
  termios raw = cooked;
  cfmakeraw(&raw);
  raw.c_cc[VMIN] = 0;
  const speed_t other = cfgetospeed(&cooked) == B9600 ? B19200 : B9600;
  cfsetispeed(&raw, other);
  cfsetospeed(&raw, other);
  const std::string m = io::termiosMismatch(fd, raw);
  CHECK(m.find("the speed reads back as") != std::string::npos);
  CHECK(m.find(other == B9600 ? ", not 9600 bit/s" : ", not 19200 bit/s") != std::string::npos);
  CHECK(m.find("raw mode did not take") != std::string::npos);
  CHECK(m.find("VMIN/VTIME did not take") != std::string::npos);
  raw.c_cflag |= CSTOPB;
  CHECK(io::termiosMismatch(fd, raw).find("8N1") != std::string::npos);
  raw.c_cflag &= ~static_cast<tcflag_t>(CSTOPB);
  REQUIRE(tcsetattr(fd, TCSANOW, &raw) == 0);
  CHECK(io::termiosMismatch(fd, raw).empty());
  ::close(fd);
  const int not_tty = ::open("/dev/null", O_RDWR | O_CLOEXEC);
  REQUIRE(not_tty >= 0);
  CHECK(io::termiosMismatch(not_tty, raw).rfind("tcgetattr: ", 0) == 0);
  ::close(not_tty);
}

TEST_CASE("serial: raw mode and poll timeout on a pty", "[serial]") {
  Pty pty;
  io::SerialConfig cfg;
  cfg.device = pty.slave_path;
  io::SerialPort port(cfg);
  REQUIRE(port.isOpen());
  std::array<std::uint8_t, 64> buf{};
  const auto t0 = io::monotonicNowNs();
  auto r = port.read(buf, 50);
  CHECK(r.status == io::ReadResult::Status::kTimeout);
  CHECK(r.t_ns - t0 >= 45'000'000);
  // raw: CR, LF, ^C, ^D and 0xFF pass unchanged
  const std::uint8_t bytes[] = {'$', '\r', '\n', 0x03, 0x04, 0xFF, 0x00, 0xB5, 0x62};
  pty.write(bytes, sizeof bytes);
  std::size_t got = 0;
  while (got < sizeof bytes) {
    r = port.read(std::span<std::uint8_t>(buf.data() + got, buf.size() - got), 500);
    REQUIRE(r.status == io::ReadResult::Status::kData);
    got += r.n;
  }
  CHECK(std::equal(bytes, bytes + sizeof bytes, buf.begin()));
}

TEST_CASE("serial: a capture played through a pty survives a hang-up and a re-plug", "[serial][gnss]") {
  const auto capture = gpsdref::readBytes(std::string(FURROW_SHARED_DATA_DIR "/gpsd/nmea-rtk.log"));
  REQUIRE(capture.size() > 10000);
  // cut in the middle of a sentence
  std::size_t cut = capture.size() / 2;
  while (capture[cut] != ',') ++cut;
  furrow::drivers::gnss::LexerStats ref_stats;
  const auto reference = gpsdref::decode(capture, &ref_stats);

  const fs::path dir = tempDir();
  const fs::path link = dir / "gnss0";
  auto pty1 = std::make_unique<Pty>();
  pointLink(link, pty1->slave_path);

  io::SerialConfig cfg;
  cfg.device = link.string();
  cfg.retry_period_ms = 2000;
  io::SerialPort port(cfg);
  std::vector<gnss::Solution> sols;
  gnss::Receiver rx(port, [&](const gnss::Solution& s) { sols.push_back(s); });

  std::atomic<std::uint64_t> opens{port.stats().opens};
  std::atomic<bool> writer_done{false};
  std::int64_t t_hangup = 0, t_replug = 0;
  std::unique_ptr<Pty> pty2;
  std::thread writer([&] {
    auto play = [](Pty& p, const std::uint8_t* b, std::size_t n) {
      for (std::size_t i = 0; i < n; i += 200) {  // ~200 kB/s in 200-byte bursts
        p.write(b + i, std::min<std::size_t>(200, n - i));
        std::this_thread::sleep_for(std::chrono::microseconds(500));
      }
    };
    play(*pty1, capture.data(), cut);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    t_hangup = io::monotonicNowNs();
    pty1->hangUp();  // USB receiver unplugged
    std::this_thread::sleep_for(std::chrono::milliseconds(2300));  // the first retry finds nothing
    pty2 = std::make_unique<Pty>();  // plugged in again: a new tty behind the same link
    pointLink(link, pty2->slave_path);
    t_replug = io::monotonicNowNs();
    while (opens.load() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    play(*pty2, capture.data() + cut, capture.size() - cut);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    writer_done = true;
  });
  int disconnected_reports = 0;
  std::int64_t t_reopened = 0;
  const auto deadline = io::monotonicNowNs() + 30'000'000'000LL;
  while (!writer_done && io::monotonicNowNs() < deadline) {
    if (rx.poll(20) == io::ReadResult::Status::kDisconnected) ++disconnected_reports;
    if (port.stats().opens == 2 && t_reopened == 0) t_reopened = io::monotonicNowNs();
    opens = port.stats().opens;
  }
  for (int i = 0; i < 5; ++i) rx.poll(20);
  rx.flush();
  writer.join();
  fs::remove_all(dir);

  CHECK(disconnected_reports == 1);
  CHECK(port.stats().disconnects == 1);
  CHECK(port.stats().opens == 2);
  CHECK(port.stats().failed_opens >= 1);  // the link pointed at a vanished tty for a while
  // reconnection by the 2 s retry: the first retry (2 s) fails, the second (4 s) succeeds
  CHECK(t_reopened - t_hangup >= 3'900'000'000LL);
  CHECK(t_reopened - t_replug <= 2'200'000'000LL);
  // no lost state: every epoch except the one cut by the hang-up comes out, with the same content
  CHECK(sols.size() + 1 >= reference.size());
  CHECK(sols.size() <= reference.size());
  std::size_t same = 0;
  for (const auto& s : sols)
    for (const auto& r : reference)
      if (s.fix.t_utc_ns == r.fix.t_utc_ns && s.fix.lat_deg == r.fix.lat_deg && s.fix.lon_deg == r.fix.lon_deg &&
          s.fix.quality == r.fix.quality) {
        ++same;
        break;
      }
  CHECK(same == sols.size());
  CHECK(rx.lexerStats().nmea_sentences + 1 >= ref_stats.nmea_sentences);
  CHECK(rx.lexerStats().nmea_sentences <= ref_stats.nmea_sentences);
  // host time stamps increase
  for (std::size_t i = 1; i < sols.size(); ++i) CHECK(sols[i].fix.t_ns >= sols[i - 1].fix.t_ns);
}
