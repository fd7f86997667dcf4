%YAML:1.0
# furrow rig configuration: EuRoC MAV VI-sensor (unrectified, radial-tangential), values from
# the dataset's mav0/cam{0,1}/sensor.yaml and imu0/sensor.yaml.
# Key reference: runtime/slam/include/furrow/slam/config.hpp. Units: px, m, s, rad.
Camera.type: "PinHole"
Camera1.fx: 458.654
Camera1.fy: 457.296
Camera1.cx: 367.215
Camera1.cy: 248.375
Camera1.k1: -0.28340811
Camera1.k2: 0.07395907
Camera1.p1: 0.00019359
Camera1.p2: 1.76187114e-05
Camera2.fx: 457.587
Camera2.fy: 456.134
Camera2.cx: 379.999
Camera2.cy: 255.238
Camera2.k1: -0.28368365
Camera2.k2: 0.07451284
Camera2.p1: -0.00010473
Camera2.p2: -3.55590700e-05
Camera.width: 752
Camera.height: 480
Camera.fps: 20
Stereo.b: 0.110078
Stereo.ThDepth: 60.0
# right camera -> left camera: inverse(T_BS cam0) * T_BS cam1
Stereo.T_c1_c2: [0.999997256477, -0.002317135723, -0.000343393121, 0.110074137800,
                 0.002312067192, 0.999898048507, -0.014090668453, -0.000156612054,
                 0.000376008102, 0.014089835847, 0.999900662638, 0.000889382785,
                 0.0, 0.0, 0.0, 1.0]
# left camera -> body (IMU): T_BS of cam0
IMU.T_b_c1: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,
             0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,
            -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
             0.0, 0.0, 0.0, 1.0]
IMU.NoiseGyro: 1.6968e-04
IMU.NoiseAcc: 2.0e-3
IMU.GyroWalk: 1.9393e-05
IMU.AccWalk: 3.0e-3
IMU.Frequency: 200
ORBextractor.nFeatures: 1200
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
LocalBA.window: 10
LocalBA.iterations: 10
