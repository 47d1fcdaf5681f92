# coni_tracker ROS 2 parameters: the one file to copy and edit.
#   ros2 run coni_tracker mpc_node --ros-args --params-file my_params.yaml
#   ros2 launch coni_tracker onboard.launch.py params_file:=my_params.yaml
#   coni-tracker-launch onboard --params-file my_params.yaml
# Every key is optional (omitted keys keep their defaults); `ros2 param describe` shows each
# parameter's description, unit and range. Numbers must be written as they are typed: floats
# with a decimal point (2.0, not 2), lists all floats.
#
# The controller itself is the typed config of config/controller.yaml: `config_file` loads
# such a file ('' = the built-in defaults, which controller.yaml mirrors), and any of its
# settings can be overridden here as controller.<section>.<field>, e.g.
#   controller: {mpc: {horizon: 40}, scheduling: {kappa_omega: 1.5}}
# A value out of range is refused at start-up (or by set_parameters) naming the parameter.
#
# Not here: use_sim_time, the MPC's `lockstep` and `engagement` and the simulator's `mode`;
# the launch files and coni-tracker-launch set them from config/launch/<deployment>.yaml
# (after this file, so they win), coni-tracker-demo from its options. To run a node by hand,
# add them or pass -p (e.g. -p use_sim_time:=true).
#
# Sections are keyed /**/<node name>: they apply to the node in any namespace (a stack under
# namespace:=uav1 is /uav1/mpc, which a bare `mpc:` key would not match); /uav1/mpc: sets one
# UAV's node only.

/**:
  ros__parameters:
    config_file: ''
    controller:
      variant: full                   # full | no_ukf | no_aw | no_comp | mpc_only (Table 5)
      preprocess:
        lever_arm: [0.3, 0.0, 0.2]    # IMU position r_G in the UGV frame [m]: the vehicle's
        mount_rpy: [0.0, 0.0, 0.0]    # IMU mounting R_G_IMU as roll, pitch, yaw [rad]

/**/imu_preprocessor:
  ros__parameters:
    stale_timeout: 0.05               # [s] IMU older than this is reported stale

/**/ukf:
  ros__parameters:
    stale_timeout: 0.05               # [s]

/**/mpc:
  ros__parameters:
    reference_position: [0.0, 0.0, 1.5]   # hover point p_G_A [m] until /uav/reference arrives
    reference_yaw: 0.0                    # [rad]
    input_wait: 0.004                     # [s] longest wait for a tick's inputs
    lockstep_timeout: 1.0                 # [s] the wait when lockstep is true
    publish_telemetry: true
    controller:
      mpc:
        dt: 0.01                          # control period [s]
        horizon: 60                       # Np [steps]
        control_horizon: 25               # Nc [steps]

/**/sim:
  ros__parameters:
    duration: 0.0                     # [s] 0: the scenario's
    period: 0.01                      # [s] lockstep step: must equal controller.mpc.dt
    realtime_step: 0.005              # [s]
    realtime_factor: 1.0
    truth_rate: 100.0                 # [Hz]
    start_delay: 1.0                  # [s]
    wait_for_subscribers: 1
    lockstep_timeout: 2.0             # [s]
    exit_at_end: true
