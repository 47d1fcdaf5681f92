"""BagRecorder: every topic of the graph to a rosbag2 (MCAP) bag, the serialized CDR as received.

rosbag2 is not on PyPI; this node does what `ros2 bag record -a` does with `rosbags`' writer
(metadata version 9, MCAP storage: what Jazzy's rosbag2 writes and reads). Topics are found
by polling the graph; each is subscribed with `raw=True` and a QoS adapted to its publishers
(best effort if any publisher is, transient local if all are), and every received message is
written unchanged with its receive time (system clock, as rosbag2 by default).
`counts[topic]` is the number of messages received, which equals what the bag holds.

Every FLUSH_PERIOD of wall time the messages received so far are written to the MCAP file as
a complete chunk and the file is flushed and fsync'd (`flush_chunk`), so a recorder killed
without clean-up leaves all but the last FLUSH_PERIOD on disk; such a bag has no summary,
footer or metadata.yaml, and `coni-tracker-analyze` (coni_tracker.tools.reindex) rebuilds
them.
"""
from __future__ import annotations

import importlib
import os
import time
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

RECORD_DEPTH = 1000
"""Reader history depth: large, so a burst is not lost while the recorder is busy."""
FLUSH_PERIOD = 0.5
"""[s] of wall time between two writes of the received messages to disk (`flush_chunk`)."""


def flush_chunk(writer: Writer) -> None:
    """Write the messages that `writer` (rosbags, MCAP storage) holds in memory to its file as
    a complete chunk, then flush and fsync the file.

    rosbags' MCAP storage keeps the messages in a pending chunk until it exceeds 1 MiB (not
    configurable) or the bag is closed; this closes the pending chunk early with the storage's
    own `close_chunk()`, which is not part of rosbags' documented API (test_bag_repair checks
    that it still does this).
    """
    storage = writer.storage
    if not storage.chunk.msgs:       # no message pending: new channels wait for their first
        return
    storage.close_chunk()
    storage.bio.flush()
    os.fsync(storage.bio.fileno())


def message_class(msgtype: str):
    """'sensor_msgs/msg/Imu' -> the rclpy message class."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _qos_time(duration) -> QosTime:
    ns = int(duration.nanoseconds)
    return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def to_rosbags_qos(q: QoSProfile) -> Qos:
    """rclpy QoSProfile -> rosbags Qos (for the offered_qos_profiles of the metadata)."""
    return Qos(history=QosHistory(int(q.history)), depth=int(q.depth),
               reliability=QosReliability(int(q.reliability)),
               durability=QosDurability(int(q.durability)), deadline=_qos_time(q.deadline),
               lifespan=_qos_time(q.lifespan), liveliness=QosLiveliness(int(q.liveliness)),
               liveliness_lease_duration=_qos_time(q.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def adapted_qos(offered: list[QoSProfile]) -> QoSProfile:
    """A subscription QoS that matches every offered profile (rosbag2's adaptation rule)."""
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class BagRecorder(Node):
    """Subscribes every topic with a publisher and writes it to the bag at `path`."""

    def __init__(self, path, *, exclude=(), poll_period: float = 0.2, **kwargs):
        super().__init__('bag_recorder', **kwargs)
        self.path = Path(path)
        self.exclude = set(exclude)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.counts: dict[str, int] = {}
        self.types: dict[str, str] = {}
        self.skipped: dict[str, str] = {}
        self._subs = {}
        self._closed = False
        self.create_timer(poll_period, self.discover)
        self.create_timer(FLUSH_PERIOD, self.flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    def discover(self) -> None:
        """Subscribe every topic that has a publisher and is not recorded yet."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self.exclude or topic in self.skipped:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue                 # subscribers only: the publisher QoS is not known
            if len(types) != 1:
                self._skip(topic, f'several types {types}')
                continue
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                conn = self.writer.add_connection(
                    topic, msgtype, typestore=self.typestore,
                    offered_qos_profiles=[to_rosbags_qos(i.qos_profile) for i in infos])
            except Exception as exc:  # unknown type (not in the typestore or not installed)
                self._skip(topic, str(exc))
                continue
            self.counts[topic] = 0
            self.types[topic] = msgtype
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, c=conn, name=topic: self._write(c, name, data),
                adapted_qos([i.qos_profile for i in infos]), raw=True)

    def _skip(self, topic: str, why: str) -> None:
        self.skipped[topic] = why
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _write(self, conn, topic: str, data: bytes) -> None:
        if self._closed:
            return
        self.writer.write(conn, time.time_ns(), data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Write the messages received since the last flush to disk (`flush_chunk`)."""
        if not self._closed:
            flush_chunk(self.writer)

    def subscribed(self, topics) -> bool:
        """True once every topic of `topics` is being recorded."""
        return all(t in self._subs for t in topics)

    def close(self) -> None:
        """Stop recording and finalise the bag (metadata.yaml, MCAP summary)."""
        if self._closed:
            return
        self._closed = True
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        self.writer.close()

    def destroy_node(self):
        self.close()
        return super().destroy_node()
