# mavlink_bridge_node parameters (defaults of coni_tracker.px4.config.BridgeConfig).
#   ros2 run coni_tracker mavlink_bridge_node --ros-args --params-file my_bridge.yaml
# Real vehicle over serial: url: /dev/ttyACM0,921600 (or a telemetry radio's /dev/ttyUSB0,57600).
# Keep auto_offboard and auto_arm false on a real vehicle: switch to OFFBOARD from the RC or
# the ground station once the bridge reports a live setpoint stream.
# Calibrate hover_throttle with `coni-tracker-thrust-cal BAG` (README, "Thrust model and calibration").
# Every key is optional; `ros2 param describe` shows descriptions, units and ranges.

/**/mavlink_bridge:
  ros__parameters:
    url: 'udpin:127.0.0.1:14540'              # pymavlink syntax; PX4 SITL's offboard link
    source_system: 1                          # our MAVLink system id
    source_component: 191                     # our component id
    target_system: 1                          # the autopilot's system id
    target_component: 1                       # the autopilot's component id
    allowed_systems: [1]                      # source system ids whose messages are read
    signing_key_file: ''                      # MAVLink 2 signing key file (32 raw bytes or 64 hex digits)
    signing_passphrase: false                 # the key file holds a passphrase (SHA-256 = key)
    signing_allow_unsigned: false             # with a key: also accept unsigned messages
    heartbeat_period: 1.0                     # our HEARTBEAT period [s]
    link_timeout: 3.0                         # [s] no autopilot HEARTBEAT: link lost
    hover_throttle: 0.5                       # PX4 MPC_THR_HOVER of the vehicle
    hover_throttle_source: parameter          # parameter | autopilot (read MPC_THR_HOVER)
    throttle_min: 0.0                         # lowest normalized thrust sent
    throttle_max: 1.0                         # highest normalized thrust sent
    setpoint_mode: rates                      # rates | attitude (the autopilot's attitude loop)
    attitude_max_age: 0.1                     # [s] attitude mode: older autopilot attitude: rates
    rate_limit: 10.0                          # [rad/s] beyond: setpoint dropped
    thrust_limit: 60.0                        # [m/s^2] outside [0, this]: dropped
    setpoint_timeout: 0.1                     # [s] then the watchdog acts
    watchdog_action: stop                     # stop (PX4 failsafe acts) | descend
    descend_duration: 2.0                     # watchdog descend: how long [s]
    descend_throttle_factor: 0.85             # watchdog descend: thrust as a fraction of hover
    descend_level_gain: 3.0                   # [1/s] levelling rate per rad of tilt
    descend_rate_max: 1.0                     # watchdog descend: rate limit [rad/s]
    auto_offboard: false                      # request OFFBOARD after offboard_stream_time
    auto_arm: false                           # arm once the autopilot reports OFFBOARD
    offboard_stream_time: 1.2                 # setpoint stream before the OFFBOARD request [s]
    command_timeout: 1.0                      # wait for a COMMAND_ACK [s]
    confirm_timeout: 2.5                      # [s] ACCEPTED -> HEARTBEAT showing it
    command_retries: 3                        # resends of a command that times out or is refused
    # telemetry asked for (MAV_CMD_SET_MESSAGE_INTERVAL) as NAME:HZ; 0 turns a stream off
    stream_rates: ['ODOMETRY:100', 'EXTENDED_SYS_STATE:5', 'ATTITUDE:0', 'ATTITUDE_QUATERNION:0',
                   'LOCAL_POSITION_NED:0', 'GLOBAL_POSITION_INT:0', 'HIGHRES_IMU:0', 'ALTITUDE:0',
                   'VFR_HUD:0', 'ATTITUDE_TARGET:0', 'POSITION_TARGET_LOCAL_NED:0']
