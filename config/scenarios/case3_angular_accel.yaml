# Case 3, angular acceleration variation (paper section 5.2.2; results in 5.4.2: "the
# 2 rad/s^2 angular acceleration step impulse from sharp turns ... peak drift 0.65 m vs 0.25 m").
# Constant speed 1.5 m/s; sharp turns entered and left with yaw-acceleration steps of
# +-2 rad/s^2 (0.5 s each, yaw rate 0 <-> +-1 rad/s), alternating left and right with straight
# runs in between; flat ground. alpha_G jumps by 2-4 rad/s^2 at every segment boundary; the
# IMU lever arm turns it into tangential specific force alpha x r (Fig. 2). The reference sits
# 1 m ahead of the G origin, so each step puts an Euler impulse -alpha x p of 2 m/s^2 on the
# reference itself (on the rotation axis it would act on deviations only).
name: case3_angular_accel
duration: 20.0
seed: 0
reference:
  position: [1.0, 0.0, 1.5]
  yaw: 0.0
ugv:
  speed: 1.5
  yaw_rate: 0.0
  segments:
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}    # straight
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # sharp left: 0 -> 1 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # out: 1 -> 0
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # sharp right: 0 -> -1 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # out
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # chicane: 0 -> 1 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: -2.0}   # 1 -> -1 rad/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # -1 -> 0
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: -2.0}   # sharp right
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: 2.0}    # out, straight to the end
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
