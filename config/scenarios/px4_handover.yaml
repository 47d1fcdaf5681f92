# PX4 hand-over: the UGV waits 4 s at rest under the UAV (the window in which the companion
# streams setpoints, switches the autopilot to OFFBOARD and takes over from its position hold),
# then drives the high_dynamic profile (paper sections 5.2.1 and 5.4.1) shortened to 14 s (the
# cruise and steady-turn phases cut; the same 2.5 m/s^2 launches and brakes between rest and
# 3 m/s, turns entered and left at 2 rad/s^2 with yaw rates up to +-1 rad/s, the S-turn, the
# brakes in turns, the hard stop, terrain 0.05 rad at 0.5 Hz) and rests 2 s. Total 20 s.
name: px4_handover
duration: 20.0
seed: 0
reference:
  position: [0.0, 0.0, 1.5]
  yaw: 0.0
ugv:
  speed: 0.0
  yaw_rate: 0.0
  segments:
    - {duration: 4.0, accel: 0.0, yaw_accel: 0.0}    # at rest: hand-over to OFFBOARD
    - {duration: 1.2, accel: 2.5, yaw_accel: 0.0}    # launch: 0 -> 3.0 m/s
    - {duration: 0.8, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # left turn in: 0 -> 1.0 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}    # 3 m/s at 1 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: -2.0}   # S-turn: 1.0 -> -1.0 rad/s
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}   # brake in the right turn: 3.0 -> 0.5 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # turn out: -1.0 -> 0
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}    # 0.5 -> 3.0 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # right turn in: 0 -> -1.0 rad/s
    - {duration: 1.0, accel: -2.5, yaw_accel: 0.0}   # brake in the turn: 3.0 -> 0.5 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # turn out
    - {duration: 1.0, accel: 2.5, yaw_accel: 0.0}    # 0.5 -> 3.0 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # left turn in: 0 -> 1.0 rad/s
    - {duration: 1.3, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # turn out
    - {duration: 1.2, accel: -2.5, yaw_accel: 0.0}   # hard stop: 3.0 -> 0 m/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}    # at rest to the end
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
