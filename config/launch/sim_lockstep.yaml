# The settings sim.launch.py and `coni-tracker-launch sim` give the nodes in lockstep, after
# the params file (so they win): simulated time; the simulator waits for each step's setpoint.
/**:
  ros__parameters:
    use_sim_time: true

/**/mpc:
  ros__parameters:
    lockstep: true

/**/sim:
  ros__parameters:
    use_sim_time: false               # it publishes /clock
    mode: lockstep
