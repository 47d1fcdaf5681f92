"""`DiagnosedNode`: the base of the nodes (1 Hz diagnostics, warnings said once, in-process
links, /clock and raw messages decoded by us).
"""
from __future__ import annotations

import functools

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from coni_tracker.nodes import interface
from coni_tracker.nodes.diagnostics import OK, diagnostic_status
from coni_tracker.nodes.links import LocalLinks, ObservedPublisher


@functools.cache
def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def ros_type_name(msg_type) -> str:
    """'pkg/msg/Name' of an rclpy message class (e.g. nav_msgs/msg/Odometry)."""
    return f'{msg_type.__module__.split(".", 1)[0]}/msg/{msg_type.__name__}'


class DiagnosedNode(Node):
    """A Node that publishes `self.diagnostics()` on /diagnostics at 1 Hz of wall time.

    `links` (a `LocalLinks`, composed processes only) carries its channels in-process."""

    DIAGNOSTICS_PERIOD = 1.0

    def __init__(self, name: str, links: LocalLinks | None = None, **kwargs):
        self._links = links
        super().__init__(name, **kwargs)
        self._diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, 10)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(self.DIAGNOSTICS_PERIOD, self._publish_diagnostics,
                                             clock=self._steady)
        self._warned: dict[str, bool] = {}
        self.undecodable = 0                 # fast subscriptions' messages that did not decode
        self.invalid_clock = 0               # /clock messages with an invalid time, dropped

    def create_linked_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """rclpy's publisher of `topic`; when `LocalLinks` carry it in-process (a composed
        process), wrapped so that it publishes only while another process subscribes
        (`ObservedPublisher`)."""
        pub = self.create_publisher(msg_type, topic, qos_profile, **kwargs)
        links = self._links
        return pub if links is None or topic not in links.topics else ObservedPublisher(pub)

    def link_in(self, channel: str, callback) -> bool:
        """Take `channel` (`LocalLinks.CHANNELS`) in-process: True if this node has links
        (then `callback(data)` receives it and its topics need no subscription)."""
        if self._links is None:
            return False
        self._links.consumers[channel].append(callback)
        return True

    def link_out(self, channel: str, data) -> None:
        """Hand `data` to the in-process consumers of `channel` (none without links)."""
        if self._links is not None:
            self._links.send(channel, data)

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """rclpy's, except on /clock (rclpy's own TimeSource under use_sim_time included): there
        the message is decoded by us (`create_decoded_subscription`) and only valid times pass
        (`_valid_clock`); rclpy raises on a negative time or undecodable bytes inside the
        executor, which ends the node."""
        if topic == interface.CLOCK:
            return self.create_decoded_subscription(msg_type, topic, self._valid_clock(callback),
                                                    qos_profile, **kwargs)
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

    def create_decoded_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """A raw rclpy subscription whose messages are decoded with rosbags (`_fast_decoding`)
        and handed to `callback` as objects with the message's fields; an undecodable
        message is dropped and counted."""
        return super().create_subscription(msg_type, topic,
                                           self._fast_decoding(msg_type, topic, callback),
                                           qos_profile, raw=True, **kwargs)

    def _valid_clock(self, callback):
        """`callback` for /clock messages whose time is 0 <= sec, 0 <= nanosec < 1e9, as a
        rosgraph_msgs/Clock (what rclpy's TimeSource takes); others are dropped and counted
        (`invalid_clock`)."""
        def on_clock(msg) -> None:
            c = msg.clock
            if c.sec < 0 or not 0 <= c.nanosec < 1_000_000_000:
                self.invalid_clock += 1
                self.get_logger().warning(f'/clock: invalid time {c.sec} s {c.nanosec} ns '
                                          'dropped', throttle_duration_sec=5.0)
                return
            callback(ClockMsg(clock=TimeMsg(sec=c.sec, nanosec=c.nanosec)))
        return on_clock

    def _fast_decoding(self, msg_type, topic: str, callback):
        """A raw-message callback that decodes the CDR with rosbags' decoder and calls
        `callback` with the result, an object with the message's fields (what the conversions
        read); rclpy builds its message objects 3-4x slower (Odometry 132 vs 29 us, Imu 66 vs
        22 us on a 2-core x86 computer), and on the sensor path that is latency. The decoder
        is generated here, not at the first message (that takes up to 0.1 s, a stall in
        flight). A message that does not decode is dropped and counted (`undecodable`)."""
        store, name = _typestore(), ros_type_name(msg_type)
        store.get_msgdef(name)               # generates and caches the decoder
        deserialize = store.deserialize_cdr

        def on_raw(cdr: bytes) -> None:
            try:
                msg = deserialize(cdr, name)
            except Exception as exc:        # DDS matched the type: corrupt data only
                self.undecodable += 1
                self.get_logger().warning(f'{topic}: undecodable {name} dropped ({exc})',
                                          throttle_duration_sec=5.0)
                return
            callback(msg)
        return on_raw

    def now(self) -> float:
        """Node clock (sim time under use_sim_time) in seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def diagnostics(self) -> tuple[int, str, dict]:
        """(level, message, values) of this node's status; overridden by each node."""
        return OK, 'ok', {}

    def _publish_diagnostics(self) -> None:
        level, message, values = self.diagnostics()
        if self.undecodable:
            values['undecodable messages'] = self.undecodable
        if self.invalid_clock:
            values['invalid /clock messages'] = self.invalid_clock
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [diagnostic_status(self, level, message, values)]
        self._diag_pub.publish(msg)

    def warn_once(self, key: str, active: bool, text: str, recovered: str | None = None) -> None:
        """WARN when condition `key` becomes active, INFO when it clears (edge-triggered)."""
        was = self._warned.get(key, False)
        if active and not was:
            self.get_logger().warning(text)
        elif was and not active and recovered:
            self.get_logger().info(recovered)
        self._warned[key] = active
