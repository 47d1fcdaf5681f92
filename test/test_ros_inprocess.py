"""All four nodes in one executor, the simulator in lockstep: the same flight as in-process.

The ROS graph (messages, QoS, pairing by stamp, the MPC's tick logic) must not change the
closed loop: against `run_closed_loop` on the same scenario the RMSE agrees within 10 %. Both
with DDS between the onboard nodes and with their in-process links (`LocalLinks`, what
composed_node uses); the collector here also observes the linked preview topics over DDS.
"""
import time
from collections import defaultdict

import numpy as np
import pytest

pytest.importorskip('rclpy')

import ros_support
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import (
    AccelStamped,
    AccelWithCovarianceStamped,
    PoseStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from coni_tracker.config import ControllerConfig
from coni_tracker.nodes import interface
from coni_tracker.nodes.composed import build
from coni_tracker.nodes.process import make_executor
from coni_tracker.tools.analyze import TOPICS, analyze
from sim_bridge.closed_loop import run_closed_loop
from sim_bridge.scenario import SCENARIO_DIR, load_scenario

ros_support.isolate()

SCENARIO, DURATION = 'high_dynamic', 6.0
TYPES = {'ugv': Odometry, 'uav': Odometry, 'ugv_accel': AccelStamped, 'status': JointState,
         'scenario': String, 'config': String, 'preview_twist': TwistWithCovarianceStamped,
         'preview_accel': AccelWithCovarianceStamped, 'relative': Odometry,
         'reference': PoseStamped, 'diagnostics': DiagnosticArray}


def collector(ctx, msgs):
    """A node that keeps every message of the analysed topics (coni_tracker.tools.analyze)."""
    node = Node('collector', context=ctx)
    for key, topic in TOPICS.items():
        if key in ('preview_twist', 'preview_accel', 'relative'):
            qos = interface.SENSOR_SUB_QOS
        elif key in ('scenario', 'config'):
            qos = interface.LATCHED_QOS
        else:
            qos = QoSProfile(depth=1000)
        node.create_subscription(TYPES[key], topic,
                                 lambda m, topic=topic: msgs[topic].append(m), qos)
    node.create_subscription(Path, interface.MPC_PREDICTION,
                             lambda m: msgs[interface.MPC_PREDICTION].append(m),
                             QoSProfile(depth=1000))
    node.create_subscription(MarkerArray, interface.MPC_MARKERS,
                             lambda m: msgs[interface.MPC_MARKERS].append(m),
                             QoSProfile(depth=1000))
    for msg_type, topic in ((Imu, interface.UGV_IMU), (Odometry, interface.RELATIVE_ODOM)):
        node.create_subscription(msg_type, topic,    # a default (reliable) subscriber: REP-2003
                                 lambda m, topic=topic: msgs[f'reliable {topic}'].append(m),
                                 QoSProfile(depth=1000))
    return node


@pytest.fixture(scope='module', params=[False, True], ids=['dds', 'intra_process'])
def ros_run(request):
    """The scenario flown by the composed graph; (series, metrics, wall seconds, counters)."""
    return fly(SCENARIO, DURATION, request.param)


def fly(scenario: str, duration: float, intra_process: bool, imu_latency: float = 0.0):
    """`scenario` (a name or file; its imu.latency `imu_latency`) flown by the composed graph
    in lockstep for `duration` s: (series, metrics, wall seconds, counters, message
    counts)."""
    msgs = defaultdict(list)
    sim_time = [Parameter('use_sim_time', value=True)]
    with ros_support.ros_context() as ctx:
        nodes = build(True, context=ctx, overrides={
            'imu_preprocessor': sim_time, 'ukf': sim_time,
            'mpc': [*sim_time, Parameter('lockstep', value=True)],
            'sim': [Parameter('scenario', value=scenario), Parameter('duration', value=duration),
                    Parameter('start_delay', value=0.5)]}, intra_process=intra_process)
        nodes.append(collector(ctx, msgs))
        executor = make_executor(context=ctx)      # the nodes' default (run())
        for node in nodes:
            executor.add_node(node)
        sim = nodes[3]
        wall0 = time.monotonic()
        deadline = wall0 + 240.0
        while not sim.finished.done() and time.monotonic() < deadline:
            executor.spin_until_future_complete(sim.finished, timeout_sec=0.25)
        wall = time.monotonic() - wall0
        assert sim.finished.done(), f'simulation did not finish (t = {sim.sim.t:.2f} s)'
        counters = {'lockstep_timeouts': sim.lockstep_timeouts, 'mpc_late': nodes[2].late,
                    'mpc_wait_timeouts': nodes[2].wait_timeouts}
        links = nodes[0]._links
        if intra_process:   # every measurement and preview went through the links
            assert links.delivered['measurement'] == nodes[0].published > 150 * duration
            assert links.delivered['preview'] >= round((duration - imu_latency) / 0.01)
            preview = msgs[TOPICS['preview_twist']]     # as the collector keys them
            assert len(preview) > 0.9 * round((duration - imu_latency) / 0.01)
        else:
            assert links is None
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    series, metrics, _ = analyze(msgs)
    counts = {k: len(v) for k, v in msgs.items()}
    counts['paths'] = msgs[interface.MPC_PREDICTION]
    counts['markers'] = msgs[interface.MPC_MARKERS]
    return series, metrics, wall, counters, counts


def test_lockstep_graph_tracks_like_run_closed_loop(ros_run):
    series, metrics, wall, counters, _ = ros_run
    ref = run_closed_loop(load_scenario(SCENARIO, {'duration': DURATION}), ControllerConfig())
    n = round(DURATION / 0.01)
    assert metrics['steps'] == n == len(ref.series['t'])
    assert np.allclose(series['t'], ref.series['t'], atol=1e-9)
    assert metrics['rmse'] == pytest.approx(ref.metrics['rmse'], rel=0.10)
    assert metrics['max_error'] == pytest.approx(ref.metrics['max_error'], rel=0.25)
    assert metrics['mode_fraction']['mpc'] >= 0.99
    assert counters == {'lockstep_timeouts': 0, 'mpc_late': 0, 'mpc_wait_timeouts': 0}
    print(f"\nROS lockstep RMSE {metrics['rmse']:.4f} m vs run_closed_loop "
          f"{ref.metrics['rmse']:.4f} m ({wall:.1f} s wall for {DURATION:g} s)")


def test_a_late_imu_stream_is_not_waited_for(tmp_path):
    """The UGV IMU delivered 50 ms after its stamps (imu.latency): the MPC does not wait in
    lockstep for a preview that comes only after its setpoint (the simulator's time stands
    at the tick meanwhile); the graph flies like run_closed_loop on the same scenario."""
    path = tmp_path / 'late_imu.yaml'
    text = (SCENARIO_DIR / f'{SCENARIO}.yaml').read_text()
    assert '\nimu:\n' in text
    path.write_text(text.replace('\nimu:\n', '\nimu:\n  latency: 0.05\n'))
    duration = 3.0
    _, metrics, _, counters, _ = fly(str(path), duration, True, imu_latency=0.05)
    ref = run_closed_loop(load_scenario(str(path), {'duration': duration}), ControllerConfig())
    assert counters == {'lockstep_timeouts': 0, 'mpc_late': 0, 'mpc_wait_timeouts': 0}
    assert metrics['steps'] == round(duration / 0.01)
    assert metrics['rmse'] == pytest.approx(ref.metrics['rmse'], rel=0.10)


def test_a_reliable_subscriber_gets_the_sensor_streams(ros_run):
    counts = ros_run[4]
    assert counts[f'reliable {interface.UGV_IMU}'] > 0.9 * 200 * DURATION
    assert counts[f'reliable {interface.RELATIVE_ODOM}'] > 0.9 * 100 * DURATION


def _errors_from_truth(series, stamped_positions) -> list[float]:
    """|p - p_G_A(t)| of each (stamp msg, geometry_msgs/Point) whose stamp is a truth sample."""
    truth = {round(t, 4): p for t, p in zip(series['t'], series['p_G_A'], strict=True)}
    errors = []
    for stamp, p in stamped_positions:
        t = round(stamp.sec + stamp.nanosec * 1e-9, 4)
        if t in truth:
            errors.append(np.linalg.norm(np.array([p.x, p.y, p.z]) - truth[t]))
    return errors


def test_the_predicted_path_is_published_at_10_hz_and_starts_at_the_next_state(ros_run):
    series, paths = ros_run[0], ros_run[4]['paths']
    assert len(paths) == pytest.approx(DURATION / 0.1, abs=2)
    for path in paths[5:]:
        assert path.header.frame_id == interface.UGV_FRAME and len(path.poses) == 60
    # one control period ahead: where the UAV then was
    errors = _errors_from_truth(series, [(path.poses[0].header.stamp,
                                          path.poses[0].pose.position) for path in paths[5:]])
    assert len(errors) > 0.8 * (len(paths) - 5) and np.median(errors) < 0.05


def test_the_scene_markers_show_the_reference_the_uav_where_it_is_and_the_ugv(ros_run):
    series, arrays = ros_run[0], ros_run[4]['markers']
    assert len(arrays) == pytest.approx(DURATION / 0.1, abs=2)
    p_ref = series['p_ref'][-1]
    for array in arrays[5:]:
        ref, uav, ugv = array.markers
        assert [m.id for m in array.markers] == [0, 1, 2]
        assert {m.header.frame_id for m in array.markers} == {interface.UGV_FRAME}
        assert (ref.type, uav.type, ugv.type) == (Marker.SPHERE, Marker.ARROW, Marker.CUBE)
        assert uav.action == Marker.ADD
        p = ref.pose.position
        assert np.allclose([p.x, p.y, p.z], p_ref, atol=1e-9)
    # the UAV at the relative state's stamp: where the UAV then was
    errors = _errors_from_truth(series, [(a.markers[1].header.stamp, a.markers[1].pose.position)
                                         for a in arrays[5:]])
    assert len(errors) > 0.8 * (len(arrays) - 5) and np.median(errors) < 0.05


def test_the_graph_publishes_finite_setpoints_and_estimates(ros_run):
    series, _, _, _, _ = ros_run
    for key in ('thrust', 'rates', 'u_G', 'omega_est', 'a_app_est'):
        assert np.all(np.isfinite(series[key][2:])), key
    # the platform preview follows the truth (the UKF runs behind the graph)
    err = np.abs(series['omega_est'][50:, 2] - series['omega_G'][50:, 2])
    assert np.median(err) < 0.15
