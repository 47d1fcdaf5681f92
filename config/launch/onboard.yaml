# The settings onboard.launch.py and `coni-tracker-launch onboard` give the onboard nodes,
# after the params file: the system clock (IMU and relative state from the vehicle).
/**:
  ros__parameters:
    use_sim_time: false

/**/mpc:
  ros__parameters:
    lockstep: false
