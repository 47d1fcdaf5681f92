# Template of the parameterized performance-boundary sweep (paper sections 5.2.3 and 5.4.3):
# the UGV in constant circular motion. The experiment tool sets, per sweep point,
#   r     -> reference.position = [r, 0, 1.5]  (horizontal distance from the G origin, 0.5-2 m)
#   v     -> ugv.speed                          (0.2-2.0 m/s)
#   omega -> ugv.yaw_rate                       (0.1-2.0 rad/s)
#   alpha -> ugv.segments[*].yaw_accel          (0-0.2 rad/s^2)
# e.g. with sim_bridge.scenario.sweep_scenario(base, r=, v=, omega=, alpha=), which alternates
# +alpha / -alpha every 2 s so that omega stays within [omega, omega + 2 alpha].
# The defaults below are the centre of the sweep: r = 1 m, v = 1 m/s, omega = 0.5 rad/s.
name: sweep_base
duration: 20.0
seed: 0
reference:
  position: [1.0, 0.0, 1.5]
  yaw: 0.0
ugv:
  speed: 1.0
  yaw_rate: 0.5
  segments:
    - {duration: 20.0, accel: 0.0, yaw_accel: 0.0}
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
