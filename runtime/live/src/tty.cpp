#include "tty.hpp"

#include <fcntl.h>
#include <pty.h>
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
}

void setNonBlocking(int fd, const std::string& device) {
  const int fl = fcntl(fd, F_GETFL);
  if (fl < 0) throw Error(sysError(device, "fcntl(F_GETFL)"));
  if (fcntl(fd, F_SETFL, fl | O_NONBLOCK) != 0) throw Error(sysError(device, "fcntl(F_SETFL, O_NONBLOCK)"));
}

RawPty openRawPty() {
  RawPty p;
  int slave = -1;
  char name[256] = {};
  if (openpty(&p.master_fd, &slave, name, nullptr, nullptr) != 0) throw Error(sysError("pty", "openpty"));
  p.slave_path = name;
  try {
    setRawTty(slave, p.slave_path, 0);
    setNonBlocking(p.master_fd, p.slave_path + " (master)");
  } catch (...) {
    ::close(slave);
    ::close(p.master_fd);
    throw;
  }
  ::close(slave);  // the consumer opens it by name, as a device
  return p;
}

}  // namespace furrow::live::detail
