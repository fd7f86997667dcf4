#pragma once
// The driver tests' emulated MPU-9250: the emulator of the drivers
// (furrow/drivers/imu/mpu9250_emulator.hpp) on its simulated clock, under the tests' old names.
#include "furrow/drivers/imu/mpu9250_emulator.hpp"

namespace fakeimu {

using namespace furrow::drivers::imu;
using Truth = EmulatorTruth;
using FakeMpu9250 = Mpu9250Emulator;

}  // namespace fakeimu
