"""Bounded fuzzing of the onboard nodes over DDS: random and mutated serialised messages on
every topic they read, mixed into a valid stream for one second. No node dies or stops
answering its ticks, every setpoint is finite and within the vehicle's limits, the garbage is
dropped and counted, and one second of valid data later the MPC tracks on the full model.

The three nodes run as in separate processes (their topics over DDS, so the intermediate
topics are read from the middleware too), driven period by period on simulated time by the
driver of test_ros_bad_inputs.py (UGV at rest, UAV hovering at the reference).
"""
import numpy as np
import pytest

pytest.importorskip('rclpy')

import ros_support
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import (
    AccelStamped,
    AccelWithCovarianceStamped,
    PoseStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from test_ros_bad_inputs import DT, Driver

from coni_tracker.config import VehicleConfig
from coni_tracker.nodes import conversions as cv
from coni_tracker.nodes import interface
from coni_tracker.nodes.composed import build

ros_support.isolate()

VALID_BEFORE, FUZZ, VALID_AFTER = 1.0, 1.0, 2.0       # [s]
TARGETS = {interface.UGV_IMU: Imu, interface.RELATIVE_ODOM: Odometry,
           interface.REFERENCE: PoseStamped, interface.MEASURED_IMU: Imu,
           interface.MEASURED_ACCEL: AccelStamped,
           interface.PREVIEW_TWIST: TwistWithCovarianceStamped,
           interface.PREVIEW_ACCEL: AccelWithCovarianceStamped, interface.CONFIDENCE: Float64}
"""Every topic the onboard nodes subscribe to (/clock: test_ros_bad_inputs.py)."""


def _garbage(rng: np.random.Generator, valid: bytes) -> bytes:
    """Random bytes, a truncated valid message, or a valid one with bytes overwritten."""
    kind = rng.integers(3)
    if kind == 0:
        return rng.bytes(int(rng.integers(0, 300)))
    if kind == 1:
        return valid[:int(rng.integers(0, len(valid)))]
    out = bytearray(valid)
    for i in rng.integers(4, len(out), size=int(rng.integers(1, 9))):
        out[i] = int(rng.integers(256))
    return bytes(out)


@pytest.fixture(scope='module')
def fuzzed():
    sim_time = [Parameter('use_sim_time', value=True)]
    rng = np.random.default_rng(7)
    with ros_support.ros_context() as ctx:
        nodes = build(False, context=ctx, overrides={'imu_preprocessor': sim_time,
                                                     'ukf': sim_time, 'mpc': sim_time})
        pre, ukf, mpc = nodes
        driver = Driver(ctx)
        raw = {topic: driver.node.create_publisher(typ, topic, interface.COMMAND_QOS)
               for topic, typ in TARGETS.items()}
        executor = SingleThreadedExecutor(context=ctx)
        for node in [*nodes, driver.node]:
            executor.add_node(node)
        assert ros_support.spin_until(executor, lambda: all(
            p.get_subscription_count() >= 1 for p in (*raw.values(), driver.clock)), 20.0)
        valid = {interface.UGV_IMU: serialize_message(driver.imu_msg(0.0)),
                 interface.RELATIVE_ODOM: serialize_message(driver.rel_msg(0.0)),
                 interface.REFERENCE: serialize_message(PoseStamped()),
                 interface.MEASURED_IMU: serialize_message(Imu()),
                 interface.MEASURED_ACCEL: serialize_message(AccelStamped()),
                 interface.PREVIEW_TWIST: serialize_message(TwistWithCovarianceStamped()),
                 interface.PREVIEW_ACCEL: serialize_message(AccelWithCovarianceStamped()),
                 interface.CONFIDENCE: serialize_message(Float64())}
        n_before, n_fuzz = round(VALID_BEFORE / DT), round(FUZZ / DT)
        sent = 0
        for k in range(n_before + n_fuzz + round(VALID_AFTER / DT) + 1):
            if n_before <= k < n_before + n_fuzz:
                for topic in TARGETS:
                    for _ in range(int(rng.integers(0, 4))):
                        try:
                            raw[topic].publish(_garbage(rng, valid[topic]))
                        except RCLError:      # the middleware refuses some (no CDR header)
                            continue
                        sent += 1
            driver.period(k, faults=False)
            ns = round(k * DT * 1e9)
            ros_support.spin_until(executor, lambda ns=ns: ns in driver.setpoint_stamps(), 2.0)
        diag = {n.get_name(): n.diagnostics() for n in nodes}
        counters = {'undecodable': sum(n.undecodable for n in nodes), 'sent': sent,
                    'steps': mpc.steps, 'rejected': pre.pre.rejected_nonfinite
                    + pre.pre.rejected_time + mpc.rel_in.dropped + ukf.meas_in.dropped
                    + mpc.ref_dropped + mpc.plat_in.dropped}
        executor.shutdown()
        for node in [*nodes, driver.node]:
            node.destroy_node()
    return driver.out, diag, counters


def test_every_tick_answered_with_a_finite_setpoint_within_the_limits(fuzzed):
    out = fuzzed[0]
    n = round((VALID_BEFORE + FUZZ + VALID_AFTER) / DT) + 1
    stamps = {cv.stamp_ns(m.header.stamp) for m in out[interface.SETPOINT]}
    assert {round(k * DT * 1e9) for k in range(n)} <= stamps
    v = VehicleConfig()
    for m in out[interface.SETPOINT]:
        sp = cv.setpoint_from_msg(m)
        assert v.admits(sp.thrust, sp.rates_A), sp


def test_the_garbage_is_dropped_and_counted(fuzzed):
    _, _, counters = fuzzed
    assert counters['sent'] > 100
    # what does not decode is counted by the node; what decodes to bad values by its checks
    assert counters['undecodable'] + counters['rejected'] > 0.5 * counters['sent'], counters


def test_tracking_on_the_full_model_again_after_the_attack(fuzzed):
    out, diag, _ = fuzzed
    last = [m for m in out[interface.MPC_TELEMETRY]
            if cv.stamp_to_sec(m.header.stamp) > VALID_BEFORE + FUZZ + 0.5]
    assert last and all(interface.telemetry_values(m)['mode'] == 'mpc' for m in last)
    # the setpoints as before the attack (the driver's UAV does not respond to them: they
    # follow its noise), from 1 s after it on
    sps = [cv.setpoint_from_msg(m) for m in out[interface.SETPOINT]]
    before = [sp for sp in sps if 0.5 <= sp.t < VALID_BEFORE]
    after = [sp for sp in sps if sp.t >= VALID_BEFORE + FUZZ + 1.0]

    def rms_rates(group):
        return float(np.sqrt(np.mean([sp.rates_A @ sp.rates_A for sp in group])))
    assert abs(np.mean([sp.thrust for sp in after]) - np.mean([sp.thrust for sp in before])) < 0.3
    assert rms_rates(after) < 2.0 * rms_rates(before)
    assert diag['mpc'][0] == DiagnosticStatus.OK, diag['mpc'][1]   # mpc on the full model

