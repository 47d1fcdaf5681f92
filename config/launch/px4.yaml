# The settings px4.launch.py and `coni-tracker-launch px4` give the onboard nodes, after the
# params file: the system clock, and the MPC flies only while the autopilot flies its
# setpoints (the bridge's OFFBOARD / armed state, /uav/mavlink/engaged).
/**:
  ros__parameters:
    use_sim_time: false

/**/mpc:
  ros__parameters:
    lockstep: false
    engagement: autopilot
