"""In-process hand-over between the onboard nodes of one process (`LocalLinks`), and the
publisher that goes on DDS only while another process subscribes.
"""
from __future__ import annotations

import math
import time
import typing

from coni_tracker.nodes import interface


class LocalLinks:
    """In-process hand-over between the nodes of one process (`composed_node`), what rclcpp's
    intra-process communication does and rclpy lacks, one step further: the data itself (a
    `PlatformMeasurement`, a `PlatformEstimate`) goes from the producing node's callback to the
    consuming one's, with no message built, serialised or converted back.

    Each channel is what a set of topics carries (CHANNELS). A node built with these links
    that takes a channel (`DiagnosedNode.link_in`) does not subscribe its topics; the producer
    publishes them on DDS only while a subscriber in another process (an observer, a recorder)
    matches (`ObservedPublisher`). Messages published on those topics by other processes are
    not received in this process.
    """

    CHANNELS: typing.ClassVar[dict[str, tuple[str, ...]]] = {
        'measurement': (interface.MEASURED_IMU, interface.MEASURED_ACCEL),
        'preview': (interface.PREVIEW_TWIST, interface.PREVIEW_ACCEL, interface.CONFIDENCE),
    }

    def __init__(self):
        self.topics = frozenset(t for topics in self.CHANNELS.values() for t in topics)
        self.consumers: dict[str, list] = {name: [] for name in self.CHANNELS}
        self.delivered = dict.fromkeys(self.CHANNELS, 0)

    def send(self, channel: str, data) -> None:
        """Hand `data` to every consumer of `channel`, in the order they linked in."""
        for callback in self.consumers[channel]:
            callback(data)
        self.delivered[channel] += 1


def subscribed(*publishers) -> bool:
    """True if any of `publishers` has a subscriber (for work done only to publish)."""
    return any(p.get_subscription_count() for p in publishers)


class ObservedPublisher:
    """A publisher on a `LocalLinks` topic: publishes on DDS only while it is observed."""

    RECOUNT_S = 0.25
    """How often the DDS subscriber count is read again [s] (a matched subscriber is served
    at most this late; reading it costs about as much as building the message)."""

    def __init__(self, publisher):
        self._dds = publisher
        self._count, self._counted_at = 0, -math.inf

    def get_subscription_count(self) -> int:
        """The DDS subscriber count, read at most every RECOUNT_S."""
        now = time.monotonic()
        if now - self._counted_at >= self.RECOUNT_S:
            self._count, self._counted_at = self._dds.get_subscription_count(), now
        return self._count

    def publish(self, msg) -> None:
        if self.get_subscription_count():
            self._dds.publish(msg)

    def __getattr__(self, name):
        return getattr(self._dds, name)
