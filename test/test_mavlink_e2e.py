"""The whole MAVLink path in one executor: simulator behind its PX4-like endpoint <-> UDP <->
mavlink_bridge_node <-> mpc_node and the estimator nodes, in lockstep.

The bridge reads the vehicle's hover throttle (MPC_THR_HOVER, deliberately not 0.5), waits for
a setpoint stream, switches to OFFBOARD (the vehicle is already armed in AUTO.LOITER, airborne
at the trim point) and the controller flies px4_handover. From 1 s after the hand-over to the
end (both paths over the same window: before it the autopilot's own position hold flies, which
holds a world point while the rocking UGV moves the reference by up to 15 cm), the RMSE must
stay within 1.5x of the direct ROS path (`run_closed_loop`, the same scenario).
"""
import time
from collections import defaultdict

import numpy as np
import pytest

pytest.importorskip('rclpy')

import ros_support
from mavlink_support import free_port
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from test_ros_inprocess import collector

from coni_tracker.config import ControllerConfig
from coni_tracker.nodes.composed import build
from coni_tracker.nodes.mavlink_bridge_node import MavlinkBridgeNode
from coni_tracker.tools.analyze import analyze
from sim_bridge.closed_loop import run_closed_loop
from sim_bridge.scenario import load_scenario

ros_support.isolate()

SCENARIO = 'px4_handover'
HOVER_TRUE = 0.43
SETTLE = 1.0     # s after the hand-over before the comparison window


def window_errors(series, t0: float) -> np.ndarray:
    """Tracking error norms at t >= t0 (the reference is the scenario's fixed one)."""
    t = np.asarray(series['t'])
    p_ref = load_scenario(SCENARIO).reference.position
    err = np.linalg.norm(np.asarray(series['p_G_A']) - np.asarray(p_ref), axis=-1)
    return err[t >= t0]


@pytest.fixture(scope='module')
def mavlink_run():
    msgs = defaultdict(list)
    port = free_port()
    sim_time = [Parameter('use_sim_time', value=True)]
    with ros_support.ros_context() as ctx:
        nodes = build(True, context=ctx, overrides={
            'imu_preprocessor': sim_time, 'ukf': sim_time,
            'mpc': [*sim_time, Parameter('lockstep', value=True)],
            'sim': [Parameter('scenario', value=SCENARIO), Parameter('start_delay', value=0.5),
                    Parameter('uav_link', value='mavlink'),
                    Parameter('mavlink_url', value=f'udpout:127.0.0.1:{port}'),
                    Parameter('mavlink_hover_throttle', value=HOVER_TRUE)]})
        bridge = MavlinkBridgeNode(context=ctx, parameter_overrides=[
            *sim_time, Parameter('url', value=f'udpin:127.0.0.1:{port}'),
            Parameter('hover_throttle_source', value='autopilot'),
            Parameter('auto_offboard', value=True), Parameter('auto_arm', value=True)])
        nodes.insert(0, bridge)
        nodes.append(collector(ctx, msgs))
        executor = SingleThreadedExecutor(context=ctx)
        for node in nodes:
            executor.add_node(node)
        sim = nodes[4]
        engaged_at = []
        wall0 = time.monotonic()
        deadline = wall0 + 300.0
        while not sim.finished.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            if not engaged_at and bridge.bridge.engage == 'engaged':
                engaged_at.append(sim.sim.t)
        wall = time.monotonic() - wall0
        assert sim.finished.done(), f'simulation did not finish (t = {sim.sim.t:.2f} s)'
        info = {'engaged_at': engaged_at[0] if engaged_at else None, 'wall': wall,
                'stats': bridge.bridge.stats, 'hover': bridge.bridge.thrust_model.hover_throttle,
                'endpoint': sim.endpoint.status(), 'lockstep_timeouts': sim.lockstep_timeouts}
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    series, metrics, _ = analyze(msgs)
    return series, metrics, info


def test_mavlink_path_flies_like_the_direct_path(mavlink_run):
    series, metrics, info = mavlink_run
    ref = run_closed_loop(load_scenario(SCENARIO), ControllerConfig())
    assert info['engaged_at'] is not None and 1.0 < info['engaged_at'] < 3.5
    t0 = info['engaged_at'] + SETTLE
    e_mav, e_ref = window_errors(series, t0), window_errors(ref.series, t0)
    rmse_mav, rmse_ref = np.sqrt(np.mean(e_mav ** 2)), np.sqrt(np.mean(e_ref ** 2))
    print(f"\nMAVLink path RMSE {100 * rmse_mav:.2f} cm (max {100 * e_mav.max():.2f}), direct "
          f"{100 * rmse_ref:.2f} cm (max {100 * e_ref.max():.2f}) over t >= {t0:.2f} s; "
          f"whole run {100 * metrics['rmse']:.2f} / {100 * ref.metrics['rmse']:.2f} cm; "
          f"OFFBOARD at t = {info['engaged_at']:.2f} s; {info['wall']:.1f} s wall; "
          f"endpoint {info['endpoint']}")
    assert info['hover'] == pytest.approx(HOVER_TRUE)           # read from MPC_THR_HOVER
    assert info['endpoint']['mode'] == 'OFFBOARD' and info['endpoint']['armed']
    assert len(e_mav) == len(e_ref) > 1500
    assert rmse_mav <= 1.5 * rmse_ref
    assert e_mav.max() <= 2.0 * e_ref.max()
    s = info['stats']
    assert s.invalid == 0 and s.foreign == 0 and s.bad_messages == 0
    assert s.forwarded >= 0.99 * len(series['t'])
    assert np.all(np.isfinite(series['thrust'][2:]))
