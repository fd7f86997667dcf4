%YAML:1.0
# furrow rig configuration: the Rosario dataset robot (Pire et al. 2019), rectified ZED stereo
# at 672x376 / 15 Hz, IMU at 142 Hz, GNSS antenna lever arm. Key reference:
# runtime/slam/include/furrow/slam/config.hpp. Units: px, m, s, rad.
Camera.type: "PinHole"
Camera1.fx: 347.6564
Camera1.fy: 347.6564
Camera1.cx: 339.3758
Camera1.cy: 198.5897
Camera.width: 672
Camera.height: 376
Camera.fps: 15
Camera.RGB: 0
# baseline from bf = 41.2733 px*m
Camera.bf: 41.2733
Stereo.ThDepth: 40.0
# left camera -> body (IMU), from the dataset's Kalibr calibration
IMU.T_b_c1: !!opencv-matrix
  rows: 4
  cols: 4
  dt: f
  data: [0.00947144, -0.99390817, 0.10980361, -0.03095006,
         0.99845674, 0.00339092, -0.05543136, -0.07713643,
         0.05472135, 0.11015917, 0.99240644, 0.02651249,
         0.0, 0.0, 0.0, 1.0]
# IMU noise densities (near the Rosario IMU's Allan values)
IMU.NoiseGyro: 2.9e-4
IMU.NoiseAcc: 6.4e-4
IMU.GyroWalk: 7.5e-5
IMU.AccWalk: 2.6e-4
IMU.Frequency: 142
IMU.Gravity: 9.81
ORBextractor.nFeatures: 1200
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
GNSS.lever_arm_m: [0.22183, 0.01088, -0.17570]
GNSS.rate_hz: 5
LocalBA.window: 10
LocalBA.iterations: 10
