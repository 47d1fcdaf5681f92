"""Two UAVs over one UGV (config/scenarios/two_uavs.yaml): `coni-tracker-demo` starts one
onboard stack per UAV under its namespace; each tracks its own reference in lockstep, the bag
holds each stack's topics under /NAME, the last line has each UAV's metrics and the worst."""
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip('rclpy')

import ros_support

from coni_tracker.nodes import interface
from sim_bridge.scenario import load_scenario

ros_support.isolate()

DURATION = 10.0
RMSE_BOUND = 0.05    # m, each UAV (coni-tracker-eval two_uavs --uav NAME: 1.8 and 3.0 cm)


@pytest.fixture(scope='module')
def fleet(tmp_path_factory):
    out = tmp_path_factory.mktemp('fleet')
    proc = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--scenario', 'two_uavs',
         '--duration', str(DURATION), '--out', str(out), '--quiet'],
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads(proc.stdout.strip().splitlines()[-1])
    return out, metrics, json.loads((out / 'recorded.json').read_text())


def test_each_uav_tracks_its_own_reference_within_the_bound(fleet):
    out, metrics, recorded = fleet
    assert recorded['exit_codes'] == {'lead/onboard': 0, 'wing/onboard': 0, 'sim': 0}
    uavs = metrics['uavs']
    assert set(uavs) == {'lead', 'wing'}
    refs = {u.name: u.reference.position for u in load_scenario('two_uavs').uavs}
    for name, m in uavs.items():
        assert m['steps'] == m['steps_expected'] == round(DURATION / 0.01)
        assert m['rmse'] < RMSE_BOUND, name
        assert m['rejected_messages'] == 0
        series = np.load(out / name / 'series.npz')
        np.testing.assert_allclose(series['p_ref'], np.broadcast_to(refs[name], (1000, 3)))
        assert (out / name / 'error.png').stat().st_size > 10_000
    worst = max(uavs, key=lambda n: uavs[n]['rmse'])
    assert metrics['worst_uav'] == worst and metrics['rmse'] == uavs[worst]['rmse']
    assert uavs['lead']['rmse'] != uavs['wing']['rmse']
    apart = float(np.linalg.norm(np.subtract(refs['lead'], refs['wing'])))
    assert abs(metrics['min_separation'] - apart) < 0.3


def test_the_bag_holds_each_stack_under_its_namespace(fleet):
    _, _, recorded = fleet
    topics = {t for t, n in recorded['counts'].items() if n > 0}
    for name in ('lead', 'wing'):
        ns = f'/{name}'
        for topic in (interface.SETPOINT, interface.RELATIVE_ODOM, interface.MPC_TELEMETRY,
                      interface.SIM_UAV_ODOM, interface.ESTIMATE_ACCEL):
            assert interface.absolute(topic, ns) in topics, (name, topic)
    for shared in (interface.UGV_IMU, interface.CLOCK, interface.SIM_UGV_ODOM):
        assert shared in topics
    assert interface.absolute(interface.SETPOINT) not in topics      # no stack without one
    assert (recorded['counts']['/lead/uav/cmd/rate_thrust']
            == recorded['counts']['/wing/uav/cmd/rate_thrust'])


def test_coni_tracker_launch_starts_a_stack_per_uav(tmp_path):
    """`coni-tracker-launch sim --scenario` of two UAVs (what sim.launch.py starts): both stacks
    answer every lockstep period, each with its own reference."""
    import os
    import signal
    import threading
    import time

    import yaml
    from test_ros_namespace import _parameter

    from coni_tracker.params import to_dict
    scenario = tmp_path / 'two_short.yaml'
    scenario.write_text(yaml.safe_dump(to_dict(load_scenario('two_uavs', {'duration': 4.0}))))
    proc = subprocess.Popen([sys.executable, '-m', 'coni_tracker.tools.launcher', 'sim',
                             '--scenario', str(scenario)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    try:
        with ros_support.ros_context() as ctx:
            import rclpy
            node = rclpy.create_node('probe', context=ctx)
            refs = {name: _parameter(node, ctx, f'/{name}/mpc', 'reference_position',
                                     'double_array_value') for name in ('lead', 'wing')}
            node.destroy_node()
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline and not any('simulation finished' in ln
                                                      for ln in lines):
            assert proc.poll() is None, ''.join(lines)
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
    finished = [ln for ln in lines if 'simulation finished' in ln]
    assert finished and '800 setpoints, 0 rejected, 0 lockstep timeouts' in finished[0], lines
    for uav in load_scenario('two_uavs').uavs:
        assert list(refs[uav.name]) == list(uav.reference.position)
