// furrow-gnss-cat: print one JSON line per GNSS fix from a serial receiver or a capture file.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/drivers/gnss/receiver.hpp"
#include "furrow/drivers/io/serial_port.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

int usage() {
  std::fprintf(stderr,
               "usage: furrow-gnss-cat (--device DEV [--baud N] | --file CAPTURE) [--stats]\n"
               "  prints one JSON line per fix; --stats prints lexer counters to stderr at the end\n");
  return 2;
}
}  // namespace

int main(int argc, char** argv) {
  std::string device, file;
  int baud = 115200;
  bool stats = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw furrow::InvalidInput(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--device") device = value();
      else if (a == "--file") file = value();
      else if (a == "--baud") baud = std::stoi(value());
      else if (a == "--stats") stats = true;
      else return usage();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "furrow-gnss-cat: %s\n", e.what());
      return usage();
    }
  }
  if (device.empty() == file.empty()) return usage();
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  try {
    std::unique_ptr<furrow::drivers::io::ByteStream> stream;
    if (!file.empty()) {
      stream = std::make_unique<furrow::drivers::io::FileStream>(file);
    } else {
      furrow::drivers::io::SerialConfig cfg;
      cfg.device = device;
      cfg.baud = baud;
      auto port = furrow::drivers::io::SerialPort::openLater(cfg);
      if (!port.isOpen())
        std::fprintf(stderr, "furrow-gnss-cat: %s: %s; retrying every %d ms\n", device.c_str(),
                     port.lastError().c_str(), cfg.retry_period_ms);
      stream = std::make_unique<furrow::drivers::io::SerialPort>(std::move(port));
    }
    furrow::drivers::gnss::Receiver rx(*stream, [](const furrow::drivers::gnss::Solution& s) {
      std::string line = furrow::drivers::gnss::toJson(s);
      line += '\n';
      std::fwrite(line.data(), 1, line.size(), stdout);
      std::fflush(stdout);
    });
    using S = furrow::drivers::io::ReadResult::Status;
    while (!g_stop) {
      const S st = rx.poll(200);
      if (st == S::kEnd) break;
      if (st == S::kDisconnected) std::fprintf(stderr, "furrow-gnss-cat: %s disconnected, retrying\n", device.c_str());
    }
    rx.flush();
    if (stats) {
      const auto& l = rx.lexerStats();
      const auto& as = rx.assemblerStats();
      std::fprintf(stderr,
                   "{\"bytes\":%llu,\"nmea_sentences\":%llu,\"ubx_frames\":%llu,\"nmea_checksum_failures\":%llu,"
                   "\"ubx_checksum_failures\":%llu,\"oversize\":%llu,\"resyncs\":%llu,\"garbage_bytes\":%llu,"
                   "\"epochs\":%llu,\"parse_failures\":%llu,\"late_messages\":%llu}\n",
                   (unsigned long long)l.bytes, (unsigned long long)l.nmea_sentences,
                   (unsigned long long)l.ubx_frames, (unsigned long long)l.nmea_checksum_failures,
                   (unsigned long long)l.ubx_checksum_failures, (unsigned long long)l.oversize,
                   (unsigned long long)l.resyncs, (unsigned long long)l.garbage_bytes,
                   (unsigned long long)as.epochs, (unsigned long long)as.parse_failures,
                   (unsigned long long)as.late_messages);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "furrow-gnss-cat: %s\n", e.what());
    return 1;
  }
  return 0;
}
