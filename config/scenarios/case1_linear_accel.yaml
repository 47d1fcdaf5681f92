# Case 1, linear acceleration variation (paper section 5.2.2; results in 5.4.2: "in rapid
# acceleration/deceleration cycles ... converge to within 0.05 m in 0.5 s").
# Straight line, no rotation, flat ground: three cycles of cruise at 0.5 m/s, a 2.5 m/s^2
# step up to 3.0 m/s, cruise, a -2.5 m/s^2 step back down. Only the apparent acceleration
# a_app (eq. 1.7) changes, in steps of 2.5 m/s^2 along x_G.
name: case1_linear_accel
duration: 20.0
seed: 0
reference:
  position: [0.0, 0.0, 1.5]
  yaw: 0.0
ugv:
  speed: 0.5
  yaw_rate: 0.0
  segments:
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}    # cruise 0.5 m/s
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}    # -> 3.0 m/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}    # cruise 3.0 m/s
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}   # -> 0.5 m/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}   # back to 0.5 m/s, held to the end
  terrain: {roll: 0.0, pitch: 0.0, frequency: 0.0}
imu:
  lever_arm: [0.3, 0.0, 0.2]
noise:
  gyro: 0.15
  accel: 0.12
  position: 0.02
  velocity: 0.05
  attitude: 0.01
  scale: 1.0
