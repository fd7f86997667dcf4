# furrow-run robot configuration: the in-house rig of Cremona et al. (2023): ZED stereo camera
# (side-by-side 2x1280x720 at 15 Hz on one V4L2 device), Emlid Reach at 5 Hz over serial,
# MPU-9250 at 200 Hz on I2C with its data-ready line on a GPIO.
# Keys and units: runtime/live/include/furrow/live/robot_config.hpp (every key validated).
name: zed_reach_mpu9250
mode: tight
# rig: zed_reach_rig.yaml       # the SLAM rig (calibration) of the robot; required for live devices
gnss.device: /dev/gnss0         # Emlid Reach (USB serial); udev rules in drivers/README.md
gnss.baud: 115200
gnss.rate_hz: 5
gnss.latency_ms: 60
imu.i2c: /dev/i2c-1
imu.address: 104                # 0x68
imu.gpio: gpiochip0:17
imu.rate_hz: 200
imu.gyro_dps: 500
imu.accel_g: 4
camera.left: /dev/video0        # ZED: one side-by-side device
camera.sbs: true
camera.width: 1280              # per eye
camera.height: 720
camera.fps: 15
queue.imu: 2000                 # 10 s of IMU
queue.gnss: 64
queue.stereo: 4
publish.nmea: pty
publish.nmea_talker: GN
publish.geoid_sep_m: 0.0
publish.udp_address: 127.0.0.1
publish.udp_port: 5600
publish.health_period_s: 1.0
publish.point: antenna          # NMEA and "nav" lines give the GNSS antenna's position (rig GNSS.lever_arm_m)
publish.nmea_rate_hz: 10        # NMEA epochs per second, from the navigator (also without camera)
publish.nav_rate_hz: 50         # IMU-propagated "nav" JSON lines per second over UDP
nav.visual_timeout_s: 0.5       # no tracked frame for this long: GNSS-inertial (or inertial)
nav.gnss_timeout_s: 2.0
nav.max_inertial_s: 5.0         # IMU-only dead reckoning publishes for at most this long
hil.gnss_latency_ms: 60
hil.start_delay_s: 0.5
