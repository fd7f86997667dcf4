#include "tty.hpp"

#include <fcntl.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "furrow/common/error.hpp"
#include "furrow/drivers/io/serial_port.hpp"

namespace furrow::live::detail {
namespace {

std::string sysError(const std::string& device, const char* call) {
  const int e = errno;  // before any allocation below can change it
  return device + ": " + call + ": " + std::strerror(e);
}

}  // namespace

void setRawTty(int fd, const std::string& device, int baud) {
  termios t{};
  if (tcgetattr(fd, &t) != 0) throw Error(sysError(device, "tcgetattr"));
  cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB);
  if (baud > 0) {
    const speed_t sp = drivers::io::termiosSpeed(baud, device);
    if (cfsetispeed(&t, sp) != 0 || cfsetospeed(&t, sp) != 0) throw Error(sysError(device, "cfsetspeed"));
  }
  if (tcsetattr(fd, TCSANOW, &t) != 0) throw Error(sysError(device, "tcsetattr"));
  // tcsetattr succeeds when any one change took: check that the speed and raw mode did
  if (const std::string m = drivers::io::termiosMismatch(fd, t); !m.empty())
    throw Error(device + ": tcsetattr did not take: " + m);
}

void setNonBlocking(int fd, const std::string& device) {
  const int fl = fcntl(fd, F_GETFL);
  if (fl < 0) throw Error(sysError(device, "fcntl(F_GETFL)"));
  if (fcntl(fd, F_SETFL, fl | O_NONBLOCK) != 0) throw Error(sysError(device, "fcntl(F_SETFL, O_NONBLOCK)"));
}

RawPty openRawPty() {
  // posix_openpt and open rather than openpty: both sides close-on-exec from the start (glibc
  // passes the flags through to open), so no child started meanwhile inherits them
  RawPty p;
  p.master_fd = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (p.master_fd < 0) throw Error(sysError("pty", "posix_openpt"));
  int slave = -1;
  try {
    char name[256] = {};
    if (grantpt(p.master_fd) != 0) throw Error(sysError("pty", "grantpt"));
    if (unlockpt(p.master_fd) != 0) throw Error(sysError("pty", "unlockpt"));
    if (ptsname_r(p.master_fd, name, sizeof name) != 0) throw Error(sysError("pty", "ptsname_r"));
    p.slave_path = name;
    slave = ::open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (slave < 0) throw Error(sysError(p.slave_path, "open"));
    setRawTty(slave, p.slave_path, 0);
    setNonBlocking(p.master_fd, p.slave_path + " (master)");
  } catch (...) {
    if (slave >= 0) ::close(slave);
    ::close(p.master_fd);
    throw;
  }
  ::close(slave);  // the consumer opens it by name, as a device
  return p;
}

}  // namespace furrow::live::detail
