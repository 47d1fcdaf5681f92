"""Helpers of the ROS tests: an isolated DDS domain, a private rclpy context, spinning until.

Every ROS test module calls `isolate()` at import: a random ROS_DOMAIN_ID (also inherited by
the processes the tests start) and localhost-only discovery, so parallel runs on one machine
do not see each other.
"""
from __future__ import annotations

import contextlib
import os
import random
import time

_DOMAIN = random.SystemRandom().randint(1, 101)


def isolate() -> int:
    os.environ['ROS_DOMAIN_ID'] = str(_DOMAIN)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return _DOMAIN


@contextlib.contextmanager
def ros_context():
    """A fresh rclpy context on the test domain (signal handlers left to pytest)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=isolate(), signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor, condition, timeout: float, step: float = 0.01) -> bool:
    """Spin `executor` until `condition()` is true or `timeout` wall seconds pass."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=step)
    return True
