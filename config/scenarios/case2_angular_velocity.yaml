# Case 2, angular velocity variation (paper section 5.2.2; results in 5.4.2: "extreme circular
# motion at omega = 2.0 rad/s ... baseline RMSE 0.55 m, CGS-MPC 0.12 m").
# Constant speed 1.0 m/s on a circle whose yaw rate is raised from 0.5 to 2.0 rad/s, held,
# lowered to 1.0 rad/s and raised to 2.0 rad/s again (ramps at +-1 rad/s^2); flat ground.
# At 2 rad/s the UGV's own centripetal acceleration (a_app_y = v omega) is 2 m/s^2, and the
# Coriolis / centrifugal terms of eq. (1.8) act on every deviation from the reference. The
# reference sits 1 m ahead of the G origin, so the centrifugal term acts at the reference too:
# omega^2 r = 4 m/s^2 at 2 rad/s (on the rotation axis it would vanish there).
name: case2_angular_velocity
duration: 20.0
seed: 0
reference:
  position: [1.0, 0.0, 1.5]
  yaw: 0.0
ugv:
  speed: 1.0
  yaw_rate: 0.5
  segments:
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}    # 0.5 rad/s
    - {duration: 1.5, accel: 0.0, yaw_accel: 1.0}    # -> 2.0 rad/s
    - {duration: 8.0, accel: 0.0, yaw_accel: 0.0}    # 2.0 rad/s (radius 0.5 m)
    - {duration: 1.0, accel: 0.0, yaw_accel: -1.0}   # -> 1.0 rad/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 0.0, yaw_accel: 1.0}    # -> 2.0 rad/s, held to the end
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
