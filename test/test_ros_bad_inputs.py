"""Bad and missing inputs: the nodes keep running, publish no NaN, say so, and recover.

A driver node plays a UGV at rest (200 Hz IMU) and a UAV hovering at the reference (100 Hz
relative state) on simulated time, one control period at a time, and injects: NaN/inf fields,
timestamps going backwards, a burst, a 0.5 s IMU blackout and a 0.5 s relative-state dropout;
then it restarts its clock at 0 (a restarted simulator).
"""
import dataclasses
import math
from collections import defaultdict

import numpy as np
import pytest

pytest.importorskip('rclpy')

import ros_support
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import (
    AccelStamped,
    AccelWithCovarianceStamped,
    PoseStamped,
    TwistStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from coni_tracker.frames import GRAVITY
from coni_tracker.nodes import conversions as cv
from coni_tracker.nodes import interface
from coni_tracker.nodes.composed import build
from coni_tracker.types import ImuSample, RelativeState

ros_support.isolate()

DT, END = 0.01, 4.5
FAULTS = {'nonfinite': 1.0, 'backwards': 1.2, 'burst': 1.5, 'imu_blackout': (2.0, 2.5),
          'relative_dropout': (3.0, 3.5)}
P_REF = np.array([0.0, 0.0, 1.5])


class Driver:
    """Publishes the inputs of one control period and records every output."""

    def __init__(self, ctx):
        self.node = n = Node('fault_driver', context=ctx)
        self.rng = np.random.default_rng(0)
        self.imu = n.create_publisher(Imu, interface.UGV_IMU, interface.SENSOR_PUB_QOS)
        self.rel = n.create_publisher(Odometry, interface.RELATIVE_ODOM,
                                        interface.SENSOR_PUB_QOS)
        self.ref = n.create_publisher(PoseStamped, interface.REFERENCE, interface.COMMAND_QOS)
        self.clock = n.create_publisher(Clock, interface.CLOCK, interface.CLOCK_PUB_QOS)
        self.out = defaultdict(list)
        big = QoSProfile(depth=1000)
        for topic, typ, qos in (
                (interface.SETPOINT, TwistStamped, big),
                (interface.MPC_TELEMETRY, JointState, big),
                (interface.DIAGNOSTICS, DiagnosticArray, big),
                ('/rosout', Log, big),
                (interface.MEASURED_IMU, Imu, interface.SENSOR_SUB_QOS),
                (interface.MEASURED_ACCEL, AccelStamped, interface.SENSOR_SUB_QOS),
                (interface.PREVIEW_TWIST, TwistWithCovarianceStamped, interface.SENSOR_SUB_QOS),
                (interface.PREVIEW_ACCEL, AccelWithCovarianceStamped, interface.SENSOR_SUB_QOS)):
            n.create_subscription(typ, topic, lambda m, topic=topic: self.out[topic].append(m),
                                  qos)
        self.held = []

    def imu_msg(self, t, gyro=None, accel=None):
        g = np.zeros(3) if gyro is None else gyro
        a = np.array([0.0, 0.0, GRAVITY]) if accel is None else accel
        s = ImuSample(t, g + 0.01 * self.rng.standard_normal(3),
                      a + 0.02 * self.rng.standard_normal(3))
        return cv.imu_sample_to_msg(s, 'ugv_imu')

    def rel_msg(self, t, p=None, q=None):
        rs = RelativeState(t, P_REF + 0.005 * self.rng.standard_normal(3) if p is None else p,
                           0.01 * self.rng.standard_normal(3), np.array([1.0, 0, 0, 0]))
        m = cv.relative_state_to_odom(rs, 'ugv', 'uav')
        if q is not None:
            cv.set_quat(m.pose.pose.orientation, q)
        return m

    def period(self, k: int, faults: bool = True) -> None:
        t = k * DT
        imu_times = (t - DT / 2, t) if k > 0 else (0.0,)
        if not faults:
            for ti in imu_times:
                self.imu.publish(self.imu_msg(ti))
            self.rel.publish(self.rel_msg(t))
            self.clock.publish(Clock(clock=cv.sec_to_stamp(t)))
            return
        blackout = FAULTS['imu_blackout'][0] < t <= FAULTS['imu_blackout'][1]
        dropout = FAULTS['relative_dropout'][0] < t <= FAULTS['relative_dropout'][1]
        for ti in imu_times:
            if blackout:
                continue
            if abs(ti - FAULTS['nonfinite']) < 1e-9:
                self.imu.publish(self.imu_msg(ti, gyro=np.array([math.nan, 0.0, 0.0])))
            elif abs(ti - (FAULTS['nonfinite'] - DT / 2)) < 1e-9:
                self.imu.publish(self.imu_msg(ti, accel=np.array([0.0, math.inf, GRAVITY])))
            elif FAULTS['burst'] - 0.1 < ti < FAULTS['burst'] - 1e-9:
                self.held.append(self.imu_msg(ti))          # delayed, sent as one burst
            else:
                for m in self.held:
                    self.imu.publish(m)
                self.held = []
                self.imu.publish(self.imu_msg(ti))
        if abs(t - FAULTS['backwards']) < 1e-9:
            self.imu.publish(self.imu_msg(t - 0.5))
        if not dropout:
            if abs(t - FAULTS['nonfinite']) < 1e-9:
                self.rel.publish(self.rel_msg(t, p=np.array([0.0, math.nan, 1.5])))
                ref = PoseStamped()
                ref.header.frame_id = 'ugv'
                cv.set_vec(ref.pose.position, [math.nan, 0.0, 1.5])
                self.ref.publish(ref)
            elif abs(t - FAULTS['nonfinite'] - DT) < 1e-9:
                self.rel.publish(self.rel_msg(t, q=[0.0, 0.0, 0.0, 0.0]))
                ref = PoseStamped()
                ref.header.frame_id = 'world'                # wrong frame
                cv.set_vec(ref.pose.position, [0.0, 0.0, 3.0])
                self.ref.publish(ref)
            else:
                self.rel.publish(self.rel_msg(t))
            if abs(t - FAULTS['backwards']) < 1e-9:
                self.rel.publish(self.rel_msg(t - 0.5))
        self.clock.publish(Clock(clock=cv.sec_to_stamp(t)))

    def setpoint_stamps(self):
        return {cv.stamp_ns(m.header.stamp) for m in self.out[interface.SETPOINT]}


@pytest.fixture(scope='module')
def faulted_run():
    sim_time = [Parameter('use_sim_time', value=True)]
    with ros_support.ros_context() as ctx:
        nodes = build(False, context=ctx, overrides={'imu_preprocessor': sim_time,
                                                     'ukf': sim_time, 'mpc': sim_time})
        pre, ukf, mpc = nodes
        driver = Driver(ctx)
        executor = SingleThreadedExecutor(context=ctx)
        for node in [*nodes, driver.node]:
            executor.add_node(node)
        links = (driver.imu, driver.rel, driver.clock, pre.pub_imu, pre.pub_accel,
                 ukf.pub_prev_twist, ukf.pub_prev_accel, ukf.pub_conf, mpc.pub_setpoint,
                 mpc.pub_telemetry)
        wanted = (1, 1, 3, 2, 2, 2, 2, 1, 1, 1)      # the driver also listens to the outputs
        assert ros_support.spin_until(executor, lambda: all(
            p.get_subscription_count() >= n for p, n in zip(links, wanted, strict=True)), 20.0)
        diag = {}
        for k in range(round(END / DT) + 1):
            driver.period(k)
            ns = round(k * DT * 1e9)
            ros_support.spin_until(executor, lambda ns=ns: ns in driver.setpoint_stamps(), 2.0)
            t = k * DT
            for name, at in (('blackout', 2.4), ('dropout', 3.4), ('recovered', 4.4)):
                if abs(t - at) < 1e-9:
                    diag[name] = {n.get_name(): n.diagnostics() for n in nodes}
        counters = {'pre_nonfinite': pre.pre.rejected_nonfinite, 'pre_time': pre.pre.rejected_time,
                    'rel_dropped': mpc.rel_in.dropped, 'ref_dropped': mpc.ref_dropped,
                    'ukf_dropped': ukf.meas_in.dropped, 'steps': mpc.steps}
        first = list(driver.out[interface.MPC_TELEMETRY])
        # the source restarts its clock (a restarted simulator): 1.5 s from t = 0 again
        sp_from = len(driver.out[interface.SETPOINT])
        for k in range(151):
            driver.period(k, faults=False)
            ns = round(k * DT * 1e9)
            ros_support.spin_until(executor, lambda ns=ns: ns in {
                cv.stamp_ns(m.header.stamp) for m in driver.out[interface.SETPOINT][sp_from:]},
                2.0)
        diag['restart'] = {n.get_name(): n.diagnostics() for n in nodes}
        diag['restart_status'] = [m for m in driver.out[interface.MPC_TELEMETRY][len(first):]
                                  if cv.stamp_to_sec(m.header.stamp) <= 1.5 + 1e-9]
        diag['first_status'] = first
        names = {'coni_tracker: imu_preprocessor', 'coni_tracker: ukf', 'coni_tracker: mpc'}
        ros_support.spin_until(executor, lambda: names <= {
            st.name for m in driver.out[interface.DIAGNOSTICS] for st in m.status}, 5.0)
        executor.shutdown()
        for node in [*nodes, driver.node]:
            node.destroy_node()
    return driver.out, diag, counters


def modes_by_time(diag):
    """{t: mode} of the faulted run (before the clock restart)."""
    return {round(cv.stamp_to_sec(m.header.stamp), 3): interface.telemetry_values(m)['mode']
            for m in diag['first_status']}


def test_setpoints_keep_coming_and_are_finite(faulted_run):
    out, _, _ = faulted_run
    sps = out[interface.SETPOINT]
    assert len(sps) >= 0.95 * (END / DT)
    for m in sps:
        sp = cv.setpoint_from_msg(m)
        assert np.all(np.isfinite(sp.rates_A)) and math.isfinite(sp.thrust)
        assert 2.0 <= sp.thrust <= 20.0
        assert m.header.frame_id == 'uav' and m.twist.linear.x == m.twist.linear.y == 0.0


def test_no_nan_is_propagated(faulted_run):
    out, _, _ = faulted_run
    for m in out[interface.MEASURED_IMU]:
        assert np.all(np.isfinite(cv.vec(m.angular_velocity)))
        assert np.all(np.isfinite(cv.vec(m.linear_acceleration)))
    for m in out[interface.MEASURED_ACCEL]:
        assert np.all(np.isfinite(cv.vec(m.accel.angular)))
    for m in out[interface.PREVIEW_ACCEL]:
        assert np.all(np.isfinite(np.asarray(m.accel.covariance)))
        assert np.all(np.isfinite(cv.vec(m.accel.accel.linear)))
    assert len(out[interface.PREVIEW_TWIST]) > 300


def test_invalid_messages_are_dropped_and_counted(faulted_run):
    _, diag, counters = faulted_run
    assert counters['pre_nonfinite'] == 2          # NaN gyro, inf accel
    assert counters['pre_time'] >= 1               # a sample 0.5 s in the past
    assert counters['rel_dropped'] == 3            # NaN position, zero quaternion, backwards
    assert counters['ref_dropped'] == 2            # NaN position, wrong frame
    _, _, values = diag['recovered']['imu_preprocessor']
    assert values['rejected non-finite'] == 2 and values['rejected out-of-order'] >= 1
    _, _, values = diag['recovered']['mpc']
    assert values['rejected relative states'] == 3
    assert values['references accepted / ignored'] == '0 / 2'


def test_imu_blackout_degrades_to_static_gravity_and_recovers(faulted_run):
    _, diag, _ = faulted_run
    modes = modes_by_time(diag)
    assert all(modes[round(t, 3)] == 'mpc' for t in np.arange(0.1, 2.0, DT))
    assert all(modes[round(t, 3)] == 'static_gravity' for t in np.arange(2.3, 2.5, DT))
    assert all(modes[round(t, 3)] == 'mpc' for t in np.arange(2.6, 3.0, DT))
    level, message, _ = diag['blackout']['mpc']
    assert level == DiagnosticStatus.WARN and 'static-gravity' in message
    level, message, _ = diag['blackout']['imu_preprocessor']
    assert level == DiagnosticStatus.WARN and 'stale' in message
    level, message, _ = diag['blackout']['ukf']
    assert level == DiagnosticStatus.WARN


def test_relative_dropout_holds_with_a_warning_and_recovers(faulted_run):
    out, diag, _ = faulted_run
    modes = modes_by_time(diag)
    assert all(modes[round(t, 3)] == 'hold' for t in np.arange(3.15, 3.5, DT))
    assert all(modes[round(t, 3)] == 'mpc' for t in np.arange(3.6, END, DT))
    hold = [cv.setpoint_from_msg(m) for m in out[interface.SETPOINT]
            if 3.15 <= cv.stamp_to_sec(m.header.stamp) <= 3.5]
    assert all(np.all(sp.rates_A == 0.0) for sp in hold)           # hover thrust, zero rates
    assert all(abs(sp.thrust - GRAVITY) < 0.5 for sp in hold)
    level, message, _ = diag['dropout']['mpc']
    assert level == DiagnosticStatus.WARN and 'no relative state' in message
    logs = [m for m in out['/rosout'] if m.name == 'mpc']
    assert any(m.level == Log.WARN and 'hold setpoint' in m.msg for m in logs)
    assert any(m.level == Log.WARN and 'static-gravity' in m.msg for m in logs)
    assert diag['recovered']['mpc'][0] == DiagnosticStatus.OK


def test_every_node_publishes_diagnostics(faulted_run):
    out, _, _ = faulted_run
    names = {st.name for m in out[interface.DIAGNOSTICS] for st in m.status}
    assert {'coni_tracker: imu_preprocessor', 'coni_tracker: ukf', 'coni_tracker: mpc'} <= names


def test_sim_node_refuses_a_nan_setpoint():
    from sim_bridge.sim_node import SimNode
    with ros_support.ros_context() as ctx:
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter('wait_for_subscribers', value=0), Parameter('start_delay', value=0.0),
            Parameter('duration', value=1.0)])
        pub_node = Node('setpoint_source', context=ctx)
        pub = pub_node.create_publisher(TwistStamped, interface.SETPOINT, interface.COMMAND_QOS)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(sim)
        executor.add_node(pub_node)
        assert ros_support.spin_until(executor, lambda: sim.state == 'running'
                                      and pub.get_subscription_count() >= 1, 10.0)
        bad = TwistStamped()
        bad.twist.linear.z = math.nan
        pub.publish(bad)
        assert ros_support.spin_until(executor, lambda: sim.rejected == 1, 5.0)
        assert sim.sim.t == 0.0
        good = TwistStamped()
        good.twist.linear.z = GRAVITY
        pub.publish(good)
        assert ros_support.spin_until(executor, lambda: sim.sim.t > 0.0, 5.0)
        assert sim.sim.t == pytest.approx(0.01)
        executor.shutdown()
        sim.destroy_node()
        pub_node.destroy_node()


def test_a_restarted_clock_restarts_the_nodes(faulted_run):
    """Stamps going back for good (a restarted simulator) restart each node's core object."""
    _, diag, _ = faulted_run
    tail = [m for m in diag['restart_status'] if cv.stamp_to_sec(m.header.stamp) >= 1.0]
    assert len(tail) >= 40 and all(interface.telemetry_values(m)['mode'] == 'mpc' for m in tail)
    for node in ('imu_preprocessor', 'ukf', 'mpc'):
        assert diag['restart'][node][2]['time-base restarts'] >= 1, node


def test_ukf_node_restarts_on_a_non_finite_filter_output(monkeypatch):
    """A NaN out of the filter is not handed on: the node restarts the filter, then recovers."""
    from coni_tracker.nodes.ukf_node import UkfNode
    from coni_tracker.preprocessing import ImuPreprocessor
    with ros_support.ros_context() as ctx:
        ukf = UkfNode(context=ctx)
        handed = []
        monkeypatch.setattr(ukf, 'link_out', lambda channel, est: handed.append(est))
        pre = ImuPreprocessor(ukf.cfg.preprocess)
        rng = np.random.default_rng(1)

        def feed(t0: float, seconds: float) -> None:
            for i in range(round(seconds / (DT / 2))):
                accel = np.array([0.0, 0.0, GRAVITY]) + 0.02 * rng.standard_normal(3)
                meas = pre.update(ImuSample(t0 + i * DT / 2, 0.01 * rng.standard_normal(3),
                                            accel))
                if meas is not None:
                    ukf._on_measurement(meas)

        feed(0.0, 0.5)
        first = ukf.pipeline
        assert first.ukf.initialised and handed
        good = first.estimate

        def poisoned():
            return dataclasses.replace(good(), a_app_G=np.full(3, math.nan))
        monkeypatch.setattr(first, 'estimate', poisoned)
        n = len(handed)
        feed(0.5, DT / 2)                           # the sample that closes the tick at 0.5 s
        assert ukf.pipeline is not first            # restarted at the first bad output
        assert len(handed) == n                     # and nothing handed on from it
        feed(0.505, 0.5)
        assert len(handed) > n + 40                 # a preview per tick again
        assert all(np.all(np.isfinite(e.a_app_G)) for e in handed)
        ukf.destroy_node()


@pytest.mark.parametrize('node_class', ['ImuPreprocessorNode', 'UkfNode', 'MpcNode'])
def test_a_negative_or_garbage_clock_is_dropped_not_fatal(node_class):
    """Under use_sim_time, rclpy's own clock subscription raises on a negative time or on
    bytes that do not decode, inside the executor; the nodes drop and count those."""
    import importlib
    module = {'ImuPreprocessorNode': 'imu_preprocessor_node', 'UkfNode': 'ukf_node',
              'MpcNode': 'mpc_node'}[node_class]
    cls = getattr(importlib.import_module(f'coni_tracker.nodes.{module}'), node_class)
    with ros_support.ros_context() as ctx:
        node = cls(context=ctx, parameter_overrides=[Parameter('use_sim_time', value=True)])
        src = Node('clock_source', context=ctx)
        pub = src.create_publisher(Clock, interface.CLOCK, interface.CLOCK_PUB_QOS)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        executor.add_node(src)
        assert ros_support.spin_until(executor, lambda: pub.get_subscription_count() >= 1, 10.0)
        bad = Clock()
        bad.clock.sec = -5
        good = Clock()
        good.clock.sec = 7
        try:                               # one at a time: rclpy's clock queue holds one
            pub.publish(bad)
            assert ros_support.spin_until(executor, lambda: node.invalid_clock >= 1, 5.0)
            pub.publish(b'\x00\x01\x00\x00\xff')           # not a Clock
            assert ros_support.spin_until(executor, lambda: node.undecodable >= 1, 5.0)
            pub.publish(good)
            assert ros_support.spin_until(executor, lambda: node.now() == 7.0, 5.0)
        finally:
            executor.shutdown()
            node.destroy_node()
            src.destroy_node()
