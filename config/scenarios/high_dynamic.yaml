# High-dynamic profile: "HighDynamic Disturb" row of Table 6 (paper sections 5.2.1 and 5.4.1),
# the profile of the ablation study (Table 5): "severe acceleration/deceleration and high
# angular velocity rotation".
# Hard 2.5 m/s^2 launches and brakes between rest and 3 m/s, turns entered and left at
# 2 rad/s^2 with yaw rates up to +-1 rad/s (at 3 m/s: 3 m/s^2 lateral), reversing S-turns, and
# terrain roll/pitch of 0.05 rad at 0.5 Hz.
name: high_dynamic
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
    - {duration: 1.2, accel: 2.5, yaw_accel: 0.0}    # launch: 0 -> 3.0 m/s
    - {duration: 0.8, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # left turn in: 0 -> 1.0 rad/s
    - {duration: 1.5, accel: 0.0, yaw_accel: 0.0}    # 3 m/s at 1 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: -2.0}   # S-turn: 1.0 -> -1.0 rad/s
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}   # brake in the right turn: 3.0 -> 0.5 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # turn out: -1.0 -> 0
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}    # 0.5 -> 3.0 m/s
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # right turn in: 0 -> -1.0 rad/s
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}   # brake in the turn: 3.0 -> 0.5 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # turn out
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}    # 0.5 -> 3.0 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # left turn in: 0 -> 1.0 rad/s
    - {duration: 1.5, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # turn out
    - {duration: 1.2, accel: -2.5, yaw_accel: 0.0}   # hard stop: 3.0 -> 0 m/s
    - {duration: 2.8, accel: 0.0, yaw_accel: 0.0}    # at rest to the end
  terrain: {roll: 0.05, pitch: 0.05, frequency: 0.5}
imu:
  lever_arm: [0.3, 0.0, 0.2]
noise:
  gyro: 0.15
  accel: 0.12
  position: 0.02
  velocity: 0.05
  attitude: 0.01
  scale: 1.0
