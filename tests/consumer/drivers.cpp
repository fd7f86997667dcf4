// Uses the installed furrow::drivers (package component `drivers`): the NMEA parser of the pure
// layer on a GGA sentence, and the GPIO line spec parser of the Linux layer (whose object file
// also calls libgpiod, so the link proves the exported dependencies are complete).
// Prints one line per check and "furrow-consumer-drivers: OK" when both hold; exits 1 otherwise.
#include <cmath>
#include <cstdio>
#include <string>

#include "furrow/drivers/gnss/nmea.hpp"
#include "furrow/drivers/imu/linux_transport.hpp"

int main() {
  namespace nmea = furrow::drivers::gnss::nmea;
  const auto gga = nmea::parseGga("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
  const bool gga_ok = gga && gga->lat_deg && gga->lon_deg && gga->quality == 1 &&
                      std::abs(*gga->lat_deg - (48.0 + 7.038 / 60.0)) < 1e-9 &&
                      std::abs(*gga->lon_deg - (11.0 + 31.0 / 60.0)) < 1e-9;
  std::printf("nmea: GGA lat %.6f lon %.6f quality %d  %s\n", gga && gga->lat_deg ? *gga->lat_deg : NAN,
              gga && gga->lon_deg ? *gga->lon_deg : NAN, gga ? gga->quality : -1, gga_ok ? "ok" : "FAILED");

  std::string chip;
  unsigned offset = 0;
  furrow::drivers::imu::GpioEdgeSource::parseSpec("gpiochip0:17", chip, offset);
  const bool spec_ok = chip == "gpiochip0" && offset == 17;
  std::printf("gpio: spec gpiochip0:17 -> %s line %u  %s\n", chip.c_str(), offset, spec_ok ? "ok" : "FAILED");

  const bool ok = gga_ok && spec_ok;
  std::printf("furrow-consumer-drivers: %s\n", ok ? "OK" : "FAILED");
  return ok ? 0 : 1;
}
