"""Topic names, frame ids and QoS profiles of the ROS interface (docs/ros_interface.md).

Topics are absolute names; a deployment renames them with ROS remapping
(`--ros-args -r /ugv/imu:=/my/imu`), not with parameters. Frames follow REP-103 (ENU world,
FLU bodies); the IMU stream follows REP-145 (specific force, rad/s, the sensor's own frame).
"""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# -- topics -------------------------------------------------------------------------------
UGV_IMU = '/ugv/imu'                                   # sensor_msgs/Imu, raw, frame ugv_imu
MEASURED_IMU = '/ugv/platform/measured/imu'            # sensor_msgs/Imu, omega_G, a_app_G
MEASURED_ACCEL = '/ugv/platform/measured/accel'        # geometry_msgs/AccelStamped, a_app, alpha
ESTIMATE_TWIST = '/ugv/platform/estimate/twist'        # TwistWithCovarianceStamped, omega_G
ESTIMATE_ACCEL = '/ugv/platform/estimate/accel'        # AccelWithCovarianceStamped, a_app, alpha
PREVIEW_TWIST = '/ugv/platform/preview/twist'          # the N_LA-step preview the MPC uses
PREVIEW_ACCEL = '/ugv/platform/preview/accel'
CONFIDENCE = '/ugv/platform/confidence'                # std_msgs/Float64, c_ukf (eq. 2.11)
RELATIVE_ODOM = '/uav/relative/odom'                   # nav_msgs/Odometry, UAV in G
REFERENCE = '/uav/reference'                           # geometry_msgs/PoseStamped in G
SETPOINT = '/uav/cmd/rate_thrust'                      # geometry_msgs/TwistStamped, frame uav
MPC_STATUS = '/uav/mpc/status'                         # diagnostic_msgs/DiagnosticArray per step
MPC_CONFIG = '/uav/mpc/config'                         # std_msgs/String (YAML), latched
SIM_UGV_ODOM = '/sim/ugv/odom'                         # nav_msgs/Odometry truth in world
SIM_UAV_ODOM = '/sim/uav/odom'                         # nav_msgs/Odometry truth in world
SIM_UGV_ACCEL = '/sim/ugv/accel'                       # AccelStamped truth: a_app_G, alpha_G
SIM_SCENARIO = '/sim/scenario'                         # std_msgs/String (YAML), latched
MAVLINK_NS = '/uav/mavlink'                            # the MAVLink bridge's topics, services
MAVLINK_ODOM = '/uav/mavlink/odom'                     # nav_msgs/Odometry, autopilot state ENU
MAVLINK_MODE = '/uav/mavlink/mode'                     # std_msgs/String, latched PX4 mode
MAVLINK_ARMED = '/uav/mavlink/armed'                   # std_msgs/Bool, latched
MAVLINK_ENGAGED = '/uav/mavlink/engaged'               # std_msgs/Bool, latched: OFFBOARD + armed
MAVLINK_LANDED = '/uav/mavlink/landed'                 # std_msgs/Bool, latched (land detector)
MAVLINK_TRUTH = '/uav/mavlink/ground_truth'            # nav_msgs/Odometry, a simulator's truth
CLOCK = '/clock'                                       # rosgraph_msgs/Clock
DIAGNOSTICS = '/diagnostics'                           # diagnostic_msgs/DiagnosticArray ~1 Hz

# -- frames (REP-103 / REP-105 style ids) ----------------------------------------------------
WORLD_FRAME = 'world'        # W: ENU, inertial
UGV_FRAME = 'ugv'            # G: the UGV body frame (FLU), origin at the G origin of the paper
UGV_IMU_FRAME = 'ugv_imu'    # the UGV IMU (mounting R_G_IMU, lever arm r_G)
UAV_FRAME = 'uav'            # A: the UAV body frame (FLU)

# -- QoS -------------------------------------------------------------------------------------
SENSOR_QOS = qos_profile_sensor_data
"""High-rate streams (IMU, platform motion, relative state): BEST_EFFORT, KEEP_LAST 5."""

COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
"""Setpoints, references, status and truth: RELIABLE, KEEP_LAST 10 (matches any subscriber)."""

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST)
"""Configuration published once (scenario, controller config): late joiners still get it."""

CLOCK_PUB_QOS = COMMAND_QOS
"""/clock from the simulator: RELIABLE so reliable and best-effort subscribers both match."""

CLOCK_SUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
"""The MPC's own /clock subscription (control ticks): matches any /clock publisher."""
