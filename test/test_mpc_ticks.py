"""The MPC node's control ticks on the system clock: a setpoint for each k dt once, in order,
at any epoch, whatever the timer's jitter; a firing a period late or more skips (and counts)
the ticks in between. The node's clock is replaced by a scripted one, its timer callback is
called directly and its setpoints are read off the publisher."""
import numpy as np
import pytest

pytest.importorskip('rclpy')

import ros_support
from hypothesis import given, settings
from hypothesis import strategies as st

from coni_tracker.nodes.mpc_node import TIMER_SLACK, MpcNode

ros_support.isolate()
DT = 0.01


@pytest.fixture(scope='module')
def node():
    with ros_support.ros_context() as ctx:
        n = MpcNode(context=ctx)
        yield n
        n.destroy_node()


def fire(node, times) -> list[int]:
    """Call the timer callback at each wall time in `times`; returns the ticks of the
    setpoints published (their stamps over dt)."""
    node._restart('test')
    published, clock = [], {'now': 0.0}
    node.now = lambda: clock['now']
    node.pub_setpoint.publish = lambda msg: published.append(
        round((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec) / DT))
    try:
        for t in times:
            clock['now'] = t
            node._on_timer()
    finally:
        del node.now, node.pub_setpoint.publish
    return published


@settings(max_examples=40, deadline=None)
@given(epoch=st.sampled_from([0.0, 1000.0, 1797592698.9009876, 1.8e9 + 0.0049]),
       seed=st.integers(0, 2 ** 16))
def test_every_tick_is_taken_once_in_order_whatever_the_jitter(node, epoch, seed):
    rng = np.random.default_rng(seed)
    k0 = int(np.ceil(epoch / DT)) + 1
    due = (k0 + np.arange(600)) * DT
    times = due + rng.uniform(-0.4, 0.85, due.size) * DT           # late, never a period
    times[0] = due[0] + 1e-4                                       # the first one: on time
    early = due[7::7] - 0.6 * DT                                   # spurious early firings
    stepped = fire(node, np.sort(np.concatenate([times, early])))
    assert stepped == list(range(k0, k0 + 600))
    assert node.missed == 0


def test_a_firing_a_period_late_skips_and_counts_the_ticks_between(node):
    epoch = 1797592698.9009876
    k0 = int(np.ceil(epoch / DT)) + 1
    times = [(k0 + i) * DT for i in range(5)]
    times.append((k0 + 5) * DT + (TIMER_SLACK + 1.5) * DT)         # tick k0 + 5 is 2.4 dt late
    times += [(k0 + i) * DT + 1e-4 for i in range(8, 11)]
    stepped = fire(node, times)
    assert stepped == [k0 + i for i in range(5)] + [k0 + 7, k0 + 8, k0 + 9, k0 + 10]
    assert node.missed == 2
