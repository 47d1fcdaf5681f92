# The settings sim.launch.py mode:=realtime and `coni-tracker-launch sim --mode realtime` give
# the nodes, after the params file: the simulator paces simulated time by the wall clock and
# does not wait for the controller.
/**:
  ros__parameters:
    use_sim_time: true

/**/mpc:
  ros__parameters:
    lockstep: false

/**/sim:
  ros__parameters:
    use_sim_time: false               # it publishes /clock
    mode: realtime
