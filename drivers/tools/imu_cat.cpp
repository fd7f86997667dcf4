// furrow-imu-cat: print MPU-9250 samples (one JSON line each) from I2C + a GPIO data-ready line.
#include <csignal>
#include <cstdio>
#include <string>

#include "furrow/drivers/imu/linux_transport.hpp"
#include "furrow/drivers/imu/mpu9250.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }
int usage() {
  std::fprintf(stderr,
               "usage: furrow-imu-cat --i2c /dev/i2c-1 --addr 0x68 --gpio gpiochip0:17 [--rate HZ]\n"
               "  [--gyro-dps 250|500|1000|2000] [--accel-g 2|4|8|16] [--stats]\n");
  return 2;
}
}  // namespace

int main(int argc, char** argv) {
  using namespace furrow::drivers::imu;
  std::string i2c = "/dev/i2c-1", gpio = "gpiochip0:17";
  unsigned addr = 0x68;
  Mpu9250Config cfg;
  bool stats = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw furrow::InvalidInput(a + " needs a value");
        return argv[++i];
      };
      if (a == "--i2c") i2c = value();
      else if (a == "--addr") addr = static_cast<unsigned>(std::stoul(value(), nullptr, 0));
      else if (a == "--gpio") gpio = value();
      else if (a == "--rate") cfg.rate_hz = std::stod(value());
      else if (a == "--gyro-dps") {
        const int v = std::stoi(value());
        cfg.gyro_range = v == 250 ? GyroRange::k250dps : v == 1000 ? GyroRange::k1000dps
                       : v == 2000 ? GyroRange::k2000dps : GyroRange::k500dps;
      } else if (a == "--accel-g") {
        const int v = std::stoi(value());
        cfg.accel_range = v == 2 ? AccelRange::k2g : v == 8 ? AccelRange::k8g : v == 16 ? AccelRange::k16g : AccelRange::k4g;
      } else if (a == "--stats") stats = true;
      else return usage();
    }
    if (addr > 0x7F) throw furrow::InvalidInput("--addr must be a 7-bit address");
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
    LinuxI2cBus bus(i2c, static_cast<std::uint8_t>(addr));
    GpioEdgeSource edges(gpio);
    Mpu9250 imu(bus, edges, cfg);
    imu.init();
    std::vector<ImuSample> samples;
    while (!g_stop) {
      samples.clear();
      imu.poll(100, samples);
      for (const auto& s : samples)
        std::printf("{\"t_ns\":%lld,\"gyro_rad_s\":[%.6f,%.6f,%.6f],\"accel_m_s2\":[%.5f,%.5f,%.5f],\"temp_c\":%.2f,"
                    "\"gyro_sat\":%s,\"accel_sat\":%s}\n",
                    static_cast<long long>(s.t_ns), s.gyro_rad_s.x(), s.gyro_rad_s.y(), s.gyro_rad_s.z(),
                    s.accel_m_s2.x(), s.accel_m_s2.y(), s.accel_m_s2.z(), s.temp_c, s.gyro_saturated ? "true" : "false",
                    s.accel_saturated ? "true" : "false");
      if (!samples.empty()) std::fflush(stdout);
    }
    if (stats) {
      const auto& st = imu.stats();
      std::fprintf(stderr,
                   "{\"samples\":%llu,\"edges\":%llu,\"lost_edges\":%llu,\"fifo_overflows\":%llu,\"bus_errors\":%llu,"
                   "\"config_mismatches\":%llu,\"reinits\":%llu,\"period_s\":%.9f}\n",
                   (unsigned long long)st.samples, (unsigned long long)st.edges, (unsigned long long)st.lost_edges,
                   (unsigned long long)st.fifo_overflows, (unsigned long long)st.bus_errors,
                   (unsigned long long)st.config_mismatches, (unsigned long long)st.reinits, imu.periodEstimateS());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "furrow-imu-cat: %s\n", e.what());
    return 1;
  }
  return 0;
}
