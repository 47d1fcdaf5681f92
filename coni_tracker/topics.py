"""Topic names and frame ids of the ROS interface (docs/ros_interface.md), without ROS.

`coni_tracker.nodes.interface` adds the QoS profiles; the ROS-free tools (coni-tracker-analyze,
coni-tracker-thrust-cal) read bags by these names.

What one UAV's stack (onboard nodes, bridge, its simulator's UAV side) publishes and reads
is named relative to the node's namespace: `namespace:=uav1` in the launch files (or
`--ros-args -r __ns:=/uav1`) puts it under /uav1/... (the setpoint at
/uav1/uav/cmd/rate_thrust), and several UAVs share one domain. What is shared stays global: the
UGV's own IMU (/ugv/imu), the simulator's UGV truth and scenario, /clock, /diagnostics. A
deployment renames topics with ROS remapping (`--ros-args -r /ugv/imu:=/my/imu`), not with
parameters. Frames follow REP-103 (ENU world, FLU bodies); the IMU stream follows REP-145
(specific force, rad/s, the sensor's own frame).
"""
from __future__ import annotations

# -- topics -------------------------------------------------------------------------------
UGV_IMU = '/ugv/imu'                                   # sensor_msgs/Imu, raw, frame ugv_imu
MEASURED_IMU = 'ugv/platform/measured/imu'             # sensor_msgs/Imu, omega_G, a_app_G
MEASURED_ACCEL = 'ugv/platform/measured/accel'         # geometry_msgs/AccelStamped, f_imu, alpha
ESTIMATE_TWIST = 'ugv/platform/estimate/twist'         # TwistWithCovarianceStamped, omega_G
ESTIMATE_ACCEL = 'ugv/platform/estimate/accel'         # AccelWithCovarianceStamped, a_app, alpha
PREVIEW_TWIST = 'ugv/platform/preview/twist'           # the N_LA-step preview the MPC uses
PREVIEW_ACCEL = 'ugv/platform/preview/accel'
CONFIDENCE = 'ugv/platform/confidence'                 # std_msgs/Float64, c_ukf (eq. 2.11)
RELATIVE_ODOM = 'uav/relative/odom'                    # nav_msgs/Odometry, UAV in G
REFERENCE = 'uav/reference'                            # geometry_msgs/PoseStamped in G
SETPOINT = 'uav/cmd/rate_thrust'                       # geometry_msgs/TwistStamped, frame uav
ATTITUDE_TARGET = 'uav/cmd/attitude'                   # QuaternionStamped R_A_Ad, frame uav
MPC_PREDICTION = 'uav/mpc/prediction'                  # nav_msgs/Path in G, the MPC's plan
MPC_MARKERS = 'uav/mpc/markers'     # visualization_msgs/MarkerArray in G: reference, UAV, UGV
MPC_TELEMETRY = 'uav/mpc/telemetry'                    # sensor_msgs/JointState per step
MPC_CONFIG = 'uav/mpc/config'                          # std_msgs/String (YAML), latched
SIM_UGV_ODOM = '/sim/ugv/odom'                         # nav_msgs/Odometry truth in world
SIM_UAV_ODOM = 'sim/uav/odom'                          # nav_msgs/Odometry truth in world
SIM_UGV_ACCEL = '/sim/ugv/accel'                       # AccelStamped truth: a_app_G, alpha_G
SIM_SCENARIO = '/sim/scenario'                         # std_msgs/String (YAML), latched
MAVLINK_NS = 'uav/mavlink'                             # the MAVLink bridge's topics, services
MAVLINK_ODOM = 'uav/mavlink/odom'                      # nav_msgs/Odometry, autopilot state ENU
MAVLINK_MODE = 'uav/mavlink/mode'                      # std_msgs/String, latched PX4 mode
MAVLINK_ARMED = 'uav/mavlink/armed'                    # std_msgs/Bool, latched
MAVLINK_ENGAGED = 'uav/mavlink/engaged'                # std_msgs/Bool, latched: OFFBOARD + armed
MAVLINK_LANDED = 'uav/mavlink/landed'                  # std_msgs/Bool, latched (land detector)
MAVLINK_TRUTH = 'uav/mavlink/ground_truth'             # nav_msgs/Odometry, a simulator's truth
CLOCK = '/clock'                                       # rosgraph_msgs/Clock
TF = '/tf'                                             # tf2_msgs/TFMessage (where installed)
TF_STATIC = '/tf_static'
DIAGNOSTICS = '/diagnostics'                           # diagnostic_msgs/DiagnosticArray ~1 Hz


def absolute(name: str, namespace: str = '/') -> str:
    """The full name of topic `name` for a node in `namespace` (what a bag or the ROS graph
    shows): a relative name resolved in the namespace, a global one as it is."""
    if name.startswith('/'):
        return name
    return f'{namespace.rstrip("/")}/{name}'


TELEMETRY_FIELDS = (
    'mode', 'phase', 'compute_ms', 'prepare_ms', 'latency_ms', 'solve_ms', 'iterations',
    'fallback', 'saturated', 'thrust', 'rates_p', 'rates_q', 'rates_r', 'u_G_x', 'u_G_y', 'u_G_z',
    'd_G_x', 'd_G_y', 'd_G_z', 'eta', 'beta_comp', 'q_pos_x', 'q_pos_y', 'q_pos_z', 'r_x', 'r_y',
    'r_z', 'tighten')
"""The per-step MPC telemetry (MPC_TELEMETRY, a sensor_msgs/JointState used as a stamped vector
of named scalars: `name` these fields, `position` their values, `velocity` and `effort` empty;
NaN where a step has none, e.g. no solve while holding). Units: ms, m/s^2, rad/s; `fallback`,
`saturated` 0/1; `mode` and `phase` are indices into MPC_MODES."""

MPC_MODES = ('mpc', 'static_gravity', 'hold', 'idle', 'spool', 'approach', 'track')
"""What a step flew (`mode`: the MPC on the full model, on the static-gravity model, a hold
setpoint, or an engagement phase) and the engagement phase (`phase`)."""


def telemetry_values(msg) -> dict:
    """{field: value} of one MPC_TELEMETRY message, `mode` and `phase` as their names."""
    values = dict(zip(msg.name, (float(v) for v in msg.position), strict=True))
    for key in ('mode', 'phase'):
        code = values.get(key)
        values[key] = (MPC_MODES[int(code)] if code is not None and 0 <= code < len(MPC_MODES)
                       else 'unknown')          # NaN compares False: 'unknown'
    return values


def within(name: str, topic: str) -> str:
    """Relative `topic` (or frame id) under the sub-namespace `name` ('': `topic` itself): a
    fleet's UAV NAME has its simulator topics at NAME/uav/relative/odom, frame NAME/uav."""
    return f'{name}/{topic}' if name else topic


# -- frames (REP-103 / REP-105 style ids) ----------------------------------------------------
WORLD_FRAME = 'world'        # W: ENU, inertial
UGV_FRAME = 'ugv'            # G: the UGV body frame (FLU), origin at the G origin of the paper
UGV_IMU_FRAME = 'ugv_imu'    # the UGV IMU (mounting R_G_IMU, lever arm r_G)
UAV_FRAME = 'uav'            # A: the UAV body frame (FLU)


__all__ = [
    'ATTITUDE_TARGET', 'CLOCK', 'CONFIDENCE', 'DIAGNOSTICS', 'ESTIMATE_ACCEL', 'ESTIMATE_TWIST',
    'MAVLINK_ARMED', 'MAVLINK_ENGAGED', 'MAVLINK_LANDED', 'MAVLINK_MODE', 'MAVLINK_NS',
    'MAVLINK_ODOM', 'MAVLINK_TRUTH', 'MEASURED_ACCEL', 'MEASURED_IMU', 'MPC_CONFIG', 'MPC_MARKERS',
    'MPC_MODES', 'MPC_PREDICTION', 'MPC_TELEMETRY', 'PREVIEW_ACCEL', 'PREVIEW_TWIST', 'REFERENCE',
    'RELATIVE_ODOM', 'SETPOINT', 'SIM_SCENARIO', 'SIM_UAV_ODOM', 'SIM_UGV_ACCEL', 'SIM_UGV_ODOM',
    'TELEMETRY_FIELDS', 'TF', 'TF_STATIC', 'UAV_FRAME', 'UGV_FRAME', 'UGV_IMU', 'UGV_IMU_FRAME',
    'WORLD_FRAME', 'absolute', 'telemetry_values', 'within'
]
