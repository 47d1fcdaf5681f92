# PX4 SITL drive: the UGV waits 3 s, accelerates at 1 m/s^2 to 2 m/s, turns left (yaw
# acceleration 0.5 rad/s^2 in and out, 0.5 rad/s for 4 s), drives on, brakes at 1 m/s^2 and
# rests; terrain 0.02 rad at 0.5 Hz; the UAV holds 2 m above G. The uav section is PX4 SITL's
# SIH quadrotor (airframe 10040) as measured on its offboard link (docs/px4_endpoint.md): a
# second-order rate loop per axis, 10 ms from setpoint to actuation, motor lag 42 ms, linear
# drag 1/s, hover throttle 0.49 of 20 m/s^2, rate setpoints clipped at 220 deg/s.
name: px4_drive
duration: 25.0
seed: 1
reference:
  position: [0.0, 0.0, 2.0]
  yaw: 0.0
ugv:
  speed: 0.0
  yaw_rate: 0.0
  segments:
    - {duration: 3.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 2.0, accel: 1.0, yaw_accel: 0.0}     # 0 -> 2 m/s
    - {duration: 3.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.5}     # turn in: 0 -> 0.5 rad/s
    - {duration: 4.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: -0.5}    # turn out
    - {duration: 3.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 2.0, accel: -1.0, yaw_accel: 0.0}    # brake: 2 -> 0 m/s
    - {duration: 6.0, accel: 0.0, yaw_accel: 0.0}
  terrain: {roll: 0.02, pitch: 0.02, frequency: 0.5}
imu:
  lever_arm: [0.3, 0.0, 0.2]
uav:
  tau_thrust: 0.042
  rate_wn: [18.0, 18.0, 5.0]
  rate_zeta: [0.65, 0.65, 0.95]
  command_latency: 0.01
  drag: 1.0
  thrust_max: 20.0
  rate_max: 3.84
noise:
  gyro: 0.15
  accel: 0.12
  position: 0.02
  velocity: 0.05
  attitude: 0.01
  scale: 1.0
