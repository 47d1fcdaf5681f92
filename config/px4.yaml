# Controller settings for flying a PX4 autopilot over MAVLink (coni-tracker-demo --mavlink,
# launch/px4.launch.py). Every other key keeps coni_tracker's defaults
# (coni-tracker-config dump lists them).
vehicle:
  rate_max_rp: 3.8        # [rad/s] PX4 MC_ROLLRATE_MAX / MC_PITCHRATE_MAX (220 deg/s) clip above
  rate_max_yaw: 3.4       # [rad/s] PX4 MC_YAWRATE_MAX (200 deg/s)
mpc:
  latency: 0.1            # [s] setpoint-to-actuation delay until the online estimate has one
  latency_estimate: true  # estimate it from the commanded and the measured body rates
