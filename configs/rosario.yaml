%YAML:1.0
# furrow rig configuration: the Rosario dataset robot (Pire et al. 2019), rectified ZED stereo
# at 672x376 / 15 Hz, IMU at 142 Hz, GNSS antenna lever arm. Key reference:
# runtime/slam/include/furrow/slam/config.hpp. Units: px, m, s, rad.
#
# The dataset's ROS1 bags are read directly (furrow::slam::BagSource, topics
# /stereo/left/image_raw, /stereo/right/image_raw (bgr8), /imu, /gps/fix). Their images are
# UNRECTIFIED, while this file describes a rectified rig (no distortion, no Stereo.T_c1_c2).
# For the raw images, the keys below must be added with the values of the dataset's own
# calibration file (furrow does not ship them: copy them, do not estimate them):
#
#   Camera1.fx/fy/cx/cy      the left camera's raw intrinsics [px] (replace the rectified ones
#                            above); in a Kalibr camchain: cam0 `intrinsics: [fu, fv, pu, pv]`
#   Camera1.k1/k2/p1/p2      the left camera's radial-tangential distortion; Kalibr: cam0
#                            `distortion_model: radtan`, `distortion_coeffs: [k1, k2, r1, r2]`
#                            (add Camera1.k3 only if the calibration has a fifth coefficient)
#   Camera2.fx/fy/cx/cy      the same for the right camera (Kalibr: cam1); without them the
#   Camera2.k1/k2/p1/p2      right camera gets Camera1's intrinsics and no distortion
#   Stereo.T_c1_c2           right camera -> left camera, 4x4 row-major [m]: p_c1 = T_c1_c2 p_c2.
#                            Kalibr's cam1 `T_cn_cnm1` maps cam0 to cam1 (p_c2 = T p_c1), so
#                            Stereo.T_c1_c2 is its INVERSE
#   Stereo.b                 the baseline [m] = norm of the translation of Stereo.T_c1_c2
#                            (use it instead of Camera.bf, which is the rectified fx * b)
#   IMU.T_b_c1               left camera -> body (IMU): p_b = T_b_c1 p_c1; Kalibr's cam0
#                            `T_cam_imu` maps IMU to camera, so IMU.T_b_c1 is its inverse. For
#                            raw images it must be the pose of the raw left camera, as the
#                            calibration gives it (the SLAM derives the rectified camera's pose
#                            from it: T_B_Crect = T_B_C1 * R1^T of the rectification)
#
# Matrices are written like IMU.T_b_c1 below (!!opencv-matrix, rows: 4, cols: 4, data: [...]).
# With distortion or Stereo.T_c1_c2 present the rig is unrectified, and the SLAM rectifies the
# images itself before the front end.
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
