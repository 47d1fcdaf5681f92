"""Topic names, frame ids (`coni_tracker.topics`) and QoS profiles of the ROS interface
(docs/ros_interface.md)."""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from coni_tracker.topics import *  # noqa: F403  (the names and frames, re-exported)

# -- QoS -------------------------------------------------------------------------------------
SENSOR_PUB_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
"""Publishers of the high-rate streams (IMU, platform motion, relative state, the autopilot's
odometry): RELIABLE, KEEP_LAST 5, as REP-2003 asks of sensor drivers, so a subscriber of
either reliability gets them (RViz, `ros2 topic echo`, a recorder)."""

SENSOR_SUB_QOS = qos_profile_sensor_data
"""Subscriptions of the high-rate streams: BEST_EFFORT, KEEP_LAST 5 (REP-2003's sensor
consumer: the newest sample, no retransmission of a late one)."""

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
