// The Linux IMU transports without hardware: clear errors, argument parsing.
#include <catch2/catch.hpp>

#include "furrow/drivers/imu/linux_transport.hpp"

using namespace furrow::drivers::imu;

TEST_CASE("I2C: a missing adapter and a non-I2C file give clear errors", "[imu][linux]") {
  CHECK_THROWS_WITH(LinuxI2cBus("/dev/i2c-furrow-missing", 0x68), Catch::Contains("cannot open /dev/i2c-furrow-missing"));
  CHECK_THROWS_WITH(LinuxI2cBus("/dev/null", 0x68), Catch::Contains("does not support plain I2C"));
  CHECK_THROWS_AS(LinuxI2cBus("/dev/null", 0x80), furrow::InvalidInput);
}

TEST_CASE("GPIO: line specifications and a missing chip", "[imu][linux]") {
  std::string chip;
  unsigned off = 0;
  GpioEdgeSource::parseSpec("gpiochip0:17", chip, off);
  CHECK(chip == "gpiochip0");
  CHECK(off == 17);
  GpioEdgeSource::parseSpec("/dev/gpiochip4:3", chip, off);
  CHECK(chip == "/dev/gpiochip4");
  CHECK(off == 3);
  CHECK_THROWS_AS(GpioEdgeSource::parseSpec("gpiochip0", chip, off), furrow::InvalidInput);
  CHECK_THROWS_AS(GpioEdgeSource::parseSpec("gpiochip0:x", chip, off), furrow::InvalidInput);
  CHECK_THROWS_AS(GpioEdgeSource::parseSpec(":4", chip, off), furrow::InvalidInput);
  CHECK_THROWS_WITH(GpioEdgeSource("gpiochip-furrow-missing:17"), Catch::Contains("cannot open chip"));
}
