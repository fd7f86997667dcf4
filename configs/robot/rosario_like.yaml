# furrow-run robot configuration: a Rosario-like rig (stereo 672x376 at 15 Hz, IMU ~142 Hz,
# DGPS receiver at 5 Hz), the rig furrow-sim's rosario_like scenarios generate.
# Keys and units: runtime/live/include/furrow/live/robot_config.hpp (every key validated).
# HIL:  furrow-run --config configs/robot/rosario_like.yaml --hil SEQUENCE_DIR --duration 30
name: rosario_like
mode: tight
rig: ../rosario.yaml            # live devices only; --hil uses SEQUENCE_DIR/furrow.yaml
gnss.device: /dev/gnss0
gnss.baud: 115200
gnss.rate_hz: 5
gnss.latency_ms: 50
imu.i2c: /dev/i2c-1
imu.address: 104                # 0x68
imu.gpio: gpiochip0:17
imu.rate_hz: 143                # 1 kHz / 7
imu.gyro_dps: 500
imu.accel_g: 4
camera.left: /dev/video0
camera.right: /dev/video1
camera.width: 672
camera.height: 376
camera.fps: 15
queue.imu: 2000                 # 14 s of IMU
queue.gnss: 64
queue.stereo: 4
publish.nmea: pty               # a pseudo-terminal; its slave path is written to OUT/nmea_pty
publish.nmea_talker: GP
publish.geoid_sep_m: 15.0
publish.udp_address: 127.0.0.1
publish.udp_port: 5600
publish.health_period_s: 1.0
publish.point: antenna          # NMEA and "nav" lines give the GNSS antenna's position (rig GNSS.lever_arm_m)
publish.nmea_rate_hz: 10        # NMEA epochs per second, from the navigator (also without camera)
publish.nav_rate_hz: 50         # IMU-propagated "nav" JSON lines per second over UDP
nav.visual_timeout_s: 0.5       # no tracked frame for this long: GNSS-inertial (or inertial)
nav.gnss_timeout_s: 2.0
nav.max_inertial_s: 5.0         # IMU-only dead reckoning publishes for at most this long
hil.gnss_latency_ms: 50
hil.start_delay_s: 0.5
