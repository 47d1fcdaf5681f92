# Extreme high speed, low yaw rate: "Extreme HighV LowW" row of Table 6 (paper section 5.4.1:
# "extreme centrifugal force conditions (UGV traveling at high speed of 3.0 m/s)").
# The UGV accelerates from rest to 3.0 m/s at 1.5 m/s^2 while its yaw rate builds up to
# 0.2 rad/s, then keeps a wide constant turn (radius 15 m, 0.6 m/s^2 centripetal) for the rest
# of the run; rougher terrain at speed (0.03 rad at 0.8 Hz). The steady-state RMSE of section
# 5.3 (second half) is taken in the constant turn.
name: extreme_high_v_low_w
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
    - {duration: 2.0, accel: 1.5, yaw_accel: 0.1}    # 0 -> 3.0 m/s, 0 -> 0.2 rad/s
  terrain: {roll: 0.03, pitch: 0.03, frequency: 0.8}
imu:
  lever_arm: [0.3, 0.0, 0.2]
noise:
  gyro: 0.15
  accel: 0.12
  position: 0.02
  velocity: 0.05
  attitude: 0.01
  scale: 1.0
