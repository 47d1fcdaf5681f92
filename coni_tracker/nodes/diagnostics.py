"""Diagnostic messages of the nodes: {key: value} as KeyValues and a node's status."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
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
