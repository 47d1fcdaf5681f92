"""Topic names, frame ids (`coni_tracker.topics`) and QoS profiles of the ROS interface
(docs/ros_interface.md)."""
from __future__ import annotations

import copy

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.qos_overriding_options import QoSOverridingOptions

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

OVERRIDABLE = QoSOverridingOptions.with_default_policies()
"""The QoS of the endpoints a deployment meets other software on (the UGV IMU and relative-state
subscriptions, the setpoint publisher and subscription, the simulator's sensor publishers): set
by the read-only parameters `qos_overrides.<topic>.<publisher|subscription>.<reliability|
durability|history|depth>` (rclpy's QoS overriding), e.g. in a params file
`qos_overrides./ugv/imu.subscription.reliability: reliable`. Pass such an endpoint its own
profile (`own`)."""


def own(profile: QoSProfile) -> QoSProfile:
    """A copy of `profile` for an endpoint created with OVERRIDABLE: rclpy writes the overridden
    policies into the profile it is given, and a shared one would carry them to every other
    endpoint of the process."""
    return copy.copy(profile)

CLOCK_PUB_QOS = COMMAND_QOS
"""/clock from the simulator: RELIABLE so reliable and best-effort subscribers both match."""

CLOCK_SUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
"""The MPC's own /clock subscription (control ticks): matches any /clock publisher."""
