# Low-dynamic profile: "LowDynamic Disturb" row of Table 6 (paper section 5.4.1, ablation of
# the five configurations of Table 5, section 5.2.1).
# The UGV pulls away gently (0.5 m/s^2 to 1 m/s), makes one slow left and one slow right turn
# (yaw rate up to 0.3 rad/s, yaw acceleration 0.3 rad/s^2), and stops; mild terrain roll/pitch.
# Peak non-inertial intensity: |a| ~ 0.5 m/s^2, |omega| ~ 0.3 rad/s.
name: low_dynamic
duration: 20.0
seed: 0
reference:
  position: [0.0, 0.0, 1.5]
  yaw: 0.0
ugv:
  speed: 0.0
  yaw_rate: 0.0
  segments:
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}    # at rest
    - {duration: 2.0, accel: 0.5, yaw_accel: 0.0}    # 0 -> 1.0 m/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.3}    # left turn in: 0 -> 0.3 rad/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: -0.3}   # turn out
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: -0.3}   # right turn in: 0 -> -0.3 rad/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.3}    # turn out
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 2.0, accel: -0.5, yaw_accel: 0.0}   # 1.0 -> 0 m/s, then held at rest
  terrain: {roll: 0.02, pitch: 0.02, frequency: 0.3}
imu:
  lever_arm: [0.3, 0.0, 0.2]
noise:
  gyro: 0.15
  accel: 0.12
  position: 0.02
  velocity: 0.05
  attitude: 0.01
  scale: 1.0
