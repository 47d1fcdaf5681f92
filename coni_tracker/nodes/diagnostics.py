"""Diagnostic messages of the nodes: {key: value} as KeyValues, a node's status, and the
per-step status message refilled for every publication.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def key_values(values: dict) -> list[KeyValue]:
    """{key: value} -> KeyValue list (floats with 6 significant digits)."""
    out = []
    for k, v in values.items():
        if isinstance(v, float):
            v = f'{v:.6g}'
        out.append(KeyValue(key=str(k), value=str(v)))
    return out


def diagnostic_status(node: Node, level, message: str, values: dict,
                      name: str | None = None) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name=name or f'coni_tracker: {node.get_name()}',
                            message=message, hardware_id=node.get_fully_qualified_name(),
                            values=key_values(values))


class StepStatus:
    """A DiagnosticArray of one status that is refilled for every publication: its message and
    KeyValue objects are kept (per key) and only their values change, half the cost of
    building them anew (the MPC's per-step status: about 65 instead of 130 us)."""

    def __init__(self, node: Node, name: str, frame_id: str):
        self.msg = DiagnosticArray()
        self.msg.header.frame_id = frame_id
        self._status = DiagnosticStatus(name=name, hardware_id=node.get_fully_qualified_name())
        self.msg.status = [self._status]
        self._kv: dict[str, KeyValue] = {}

    def fill(self, stamp, level, message: str, values: dict) -> DiagnosticArray:
        """The message with header stamp `stamp`, `level`, `message` and `values` (floats
        with 6 significant digits, as `key_values`)."""
        kv, out = self._kv, []
        for k, v in values.items():
            item = kv.get(k)
            if item is None:
                item = kv[k] = KeyValue(key=k)
            item.value = f'{v:.6g}' if isinstance(v, float) else str(v)
            out.append(item)
        st = self._status
        st.level, st.message, st.values = level, message, out
        self.msg.header.stamp = stamp
        return self.msg
