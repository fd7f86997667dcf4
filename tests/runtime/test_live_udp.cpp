// JSON lines over UDP on a real socket (127.0.0.1), the health line, percentiles.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>

#include "furrow/common/error.hpp"
#include "furrow/live/udp_publisher.hpp"

using namespace furrow::live;

namespace {
/// A UDP listener on 127.0.0.1 with a kernel-chosen port.
struct Listener {
  int fd = -1;
  int port = 0;
  Listener() {
    fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    REQUIRE(fd >= 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t len = sizeof a;
    REQUIRE(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0);
    port = ntohs(a.sin_port);
  }
  ~Listener() { ::close(fd); }
  std::string receive(int timeout_ms = 2000) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return {};
    char b[65536];
    const ssize_t n = ::recv(fd, b, sizeof b, 0);
    return n > 0 ? std::string(b, static_cast<std::size_t>(n)) : std::string();
  }
};
}  // namespace

TEST_CASE("UdpPublisher sends one newline-terminated datagram per line", "[live][udp]") {
  Listener l;
  UdpPublisher pub("127.0.0.1", l.port);
  CHECK(pub.send(R"({"type":"pose","t_ns":1})"));
  CHECK(pub.send("{\"type\":\"pose\",\"t_ns\":2}\n"));
  CHECK(l.receive() == "{\"type\":\"pose\",\"t_ns\":1}\n");
  CHECK(l.receive() == "{\"type\":\"pose\",\"t_ns\":2}\n");
  CHECK(pub.sent() == 2);
  CHECK(pub.failed() == 0);
}

TEST_CASE("UdpPublisher never throws when nobody listens; refuses bad addresses", "[live][udp]") {
  int port = 0;
  {
    Listener l;  // take a free port, then close it
    port = l.port;
  }
  UdpPublisher pub("127.0.0.1", port);
  for (int i = 0; i < 5; ++i) pub.send("{}");
  CHECK(pub.sent() + pub.failed() == 5);
  CHECK(pub.failed() >= 1);  // ECONNREFUSED comes back on a connected socket after the first
  CHECK_THROWS_AS(UdpPublisher("localhost", 5600), furrow::InvalidInput);
  CHECK_THROWS_AS(UdpPublisher("127.0.0.1", 0), furrow::InvalidInput);
  CHECK_THROWS_AS(UdpPublisher("127.0.0.1", 70000), furrow::InvalidInput);
}

TEST_CASE("percentiles are nearest-rank", "[live][udp]") {
  CHECK(percentiles({}).n == 0);
  std::vector<double> v;
  for (int i = 100; i >= 1; --i) v.push_back(i);
  const Percentiles p = percentiles(v);
  CHECK(p.n == 100);
  CHECK(p.median == 50);
  CHECK(p.p99 == 99);
  CHECK(p.max == 100);
  LatencyWindow w(4);
  for (double x : {1.0, 2.0, 3.0, 4.0, 100.0, 100.0}) w.add(x);  // keeps 3, 4, 100, 100
  CHECK(w.total() == 6);
  CHECK(w.stats().n == 4);
  CHECK(w.stats().median == 4);
  CHECK(w.stats().max == 100);
}

TEST_CASE("health line over UDP", "[live][udp]") {
  Listener l;
  UdpPublisher pub("127.0.0.1", l.port);
  HealthSnapshot h;
  h.t_ns = 123;
  h.mode = "gnss_stereo_inertial";
  h.tracking = "ok";
  h.sensors.push_back({"imu", 142.9, 1000, 0, 12, 4096, 0.004});
  h.sensors.push_back({"gnss", 5.0, 40, 1, 2, 64, 0.1});
  h.latency_ms = percentiles({10, 20, 30});
  h.geo_referenced = true;
  REQUIRE(pub.send(healthJson(h)));
  const std::string got = l.receive();
  CHECK(got.back() == '\n');
  CHECK(got.rfind("{\"type\":\"health\",\"t_ns\":123,\"mode\":\"gnss_stereo_inertial\",\"tracking\":\"ok\"", 0) == 0);
  CHECK(got.find("\"imu\":{\"rate_hz\":142.90,\"total\":1000,\"dropped\":0,\"queue_high_water\":12,\"queue_capacity\":4096") !=
        std::string::npos);
  CHECK(got.find("\"gnss\":{\"rate_hz\":5.00,\"total\":40,\"dropped\":1,") != std::string::npos);
  CHECK(got.find("\"latency_ms\":{\"n\":3,\"median\":20.000,\"p99\":30.000,\"max\":30.000}") != std::string::npos);
  CHECK(got.find("\"geo_referenced\":true") != std::string::npos);
}
