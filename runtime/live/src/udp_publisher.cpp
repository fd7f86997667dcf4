#include "furrow/live/udp_publisher.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "furrow/common/error.hpp"

namespace furrow::live {

UdpPublisher::UdpPublisher(const std::string& address, int port) {
  if (port < 1 || port > 65535) throw InvalidInput("udp port " + std::to_string(port) + " is outside [1, 65535]");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, address.c_str(), &a.sin_addr) != 1)
    throw InvalidInput("udp address '" + address + "' is not a numeric IPv4 address");
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw Error(std::string("udp socket: ") + std::strerror(errno));
  if (::connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw Error("udp connect " + address + ":" + std::to_string(port) + ": " + std::strerror(e));
  }
}

UdpPublisher::~UdpPublisher() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpPublisher::send(const std::string& line) {
  std::string s = line;
  if (s.empty() || s.back() != '\n') s += '\n';
  const ssize_t n = ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL);
  if (n == static_cast<ssize_t>(s.size())) {
    ++sent_;
    return true;
  }
  ++failed_;
  return false;
}

Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  p.n = v.size();
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  auto rank = [&](double q) {
    // nearest rank: the smallest value with at least q of the samples at or below it
    const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::clamp<std::size_t>(k, 1, v.size()) - 1];
  };
  p.median = rank(0.5);
  p.p99 = rank(0.99);
  p.max = v.back();
  return p;
}

namespace {
std::string num(double v, int decimals = 3) {
  if (!std::isfinite(v)) return "null";
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}
}  // namespace

std::string percentilesJson(const Percentiles& p) {
  return "{\"n\":" + std::to_string(p.n) + ",\"median\":" + num(p.median) + ",\"p99\":" + num(p.p99) +
         ",\"max\":" + num(p.max) + "}";
}

std::string healthJson(const HealthSnapshot& h) {
  std::string s = "{\"type\":\"health\",\"t_ns\":" + std::to_string(h.t_ns) + ",\"mode\":\"" + h.mode +
                  "\",\"tracking\":\"" + h.tracking + "\",\"sensors\":{";
  for (std::size_t i = 0; i < h.sensors.size(); ++i) {
    const SensorHealth& x = h.sensors[i];
    if (i) s += ",";
    s += "\"" + x.name + "\":{\"rate_hz\":" + num(x.rate_hz, 2) + ",\"total\":" + std::to_string(x.total) +
         ",\"dropped\":" + std::to_string(x.dropped) + ",\"queue_high_water\":" + std::to_string(x.queue_high_water) +
         ",\"queue_capacity\":" + std::to_string(x.queue_capacity) + ",\"silent_s\":" + num(x.silent_s, 3) + "}";
  }
  s += "},\"frames\":" + std::to_string(h.frames) + ",\"keyframes\":" + std::to_string(h.keyframes) +
       ",\"map_resets\":" + std::to_string(h.map_resets) + ",\"gnss\":{\"fixes\":" + std::to_string(h.gnss_fixes) +
       ",\"rejected\":" + std::to_string(h.gnss_rejected) + ",\"attached\":" + std::to_string(h.gnss_attached) +
       ",\"factor_uses\":" + std::to_string(h.gnss_factor_uses) + ",\"geo_referenced\":" +
       (h.geo_referenced ? "true" : "false") + "},\"latency_ms\":" + percentilesJson(h.latency_ms) +
       ",\"nav_lag_ms\":" + percentilesJson(h.nav_lag_ms) + ",\"slam_backlog\":" + std::to_string(h.slam_backlog) + ",\"poses_published\":" + std::to_string(h.poses_published) +
       ",\"nmea_sentences\":" + std::to_string(h.nmea_sentences) + ",\"udp_failed\":" + std::to_string(h.udp_failed) +
       ",\"cpu_s\":" + num(h.cpu_s, 2);
  if (!h.record_json.empty()) s += ",\"record\":" + h.record_json;
  s += "}";
  return s;
}

double processCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

}  // namespace furrow::live
