#include "tty.hpp"

#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "furrow/common/error.hpp"

namespace furrow::live::detail {
namespace {

std::string sysError(const std::string& device, const char* call) {
  const int e = errno;  // before any allocation below can change it
  return device + ": " + call + ": " + std::strerror(e);
}

speed_t baudConstant(int baud, const std::string& device) {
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
    default: throw Error(device + ": unsupported baud rate " + std::to_string(baud));
  }
}

}  // namespace

void setRawTty(int fd, const std::string& device, int baud) {
  termios t{};
  if (tcgetattr(fd, &t) != 0) throw Error(sysError(device, "tcgetattr"));
  cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB);
  if (baud > 0) {
    const speed_t sp = baudConstant(baud, device);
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
