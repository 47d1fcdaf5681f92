"""The hybrid job end to end without PX4: coni-tracker-sitl as the autopilot, the demo flying it.

`coni-tracker-sitl` (one UAV on the ground, disarmed, behind the PX4-like endpoint) runs as a
process; `coni-tracker-demo --mavlink` runs sim_node with uav_link:=external (only the UGV is
simulated), the three controller nodes and mavlink_bridge_node (auto OFFBOARD and arm), takes off
during the prepended rest, flies the start of px4_handover, lands with NAV_LAND and waits for
the disarm. The vehicle hovers at throttle 0.45; the bridge assumes 0.5 (its parameter).

Both run at REALTIME_FACTOR of the wall clock (sim_node's realtime_factor and the stand-in's
--realtime-factor): at 1 the loop latency of five processes on a loaded 2-core machine (tens of
ms: 50 Hz telemetry, three DDS hops, the MPC) is more than the controller's attitude loop takes
and the take-off fails; see docs/px4_endpoint.md.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

pytest.importorskip('rclpy')
pytest.importorskip('pymavlink')

import ros_support
from mavlink_support import free_port

ros_support.isolate()

REALTIME_FACTOR = 0.25
DURATION, TAKEOFF = 6.0, 4.0          # simulated s: 4 s rest + 2 s of the launch; take-off rest
HOVER = 0.45


@pytest.fixture(scope='module')
def hybrid(tmp_path_factory):
    out = tmp_path_factory.mktemp('hybrid')
    port = free_port()
    sitl = subprocess.Popen(
        [sys.executable, '-m', 'sim_bridge.sitl', '--url', f'udpout:127.0.0.1:{port}',
         '--hover-throttle', str(HOVER), '--realtime-factor', str(REALTIME_FACTOR)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, 'PYTHONUNBUFFERED': '1'})
    t0 = time.monotonic()
    try:
        demo = subprocess.run(
            [sys.executable, '-m', 'coni_tracker.tools.demo', '--mavlink',
             f'udpin:127.0.0.1:{port}', '--scenario', 'px4_handover', '--duration',
             str(DURATION), '--takeoff-time', str(TAKEOFF), '--realtime-factor',
             str(REALTIME_FACTOR), '--out', str(out), '--quiet', '--timeout', '200'],
            capture_output=True, text=True, timeout=300)
    finally:
        sitl.send_signal(signal.SIGINT)
        try:
            sitl_out, sitl_err = sitl.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            sitl.kill()
            sitl_out, sitl_err = sitl.communicate()
    wall = time.monotonic() - t0
    print(f'hybrid run: {wall:.1f} s wall\n{sitl_out}\n{demo.stderr[-1500:]}')
    assert demo.returncode == 0, demo.stderr[-3000:]
    assert sitl.returncode == 0, sitl_err
    metrics = json.loads(demo.stdout.strip().splitlines()[-1])
    print(f'metrics: rmse {metrics["rmse"]:.3f} m, ss_rmse {metrics["ss_rmse"]:.3f} m, '
          f'max {metrics["max_error"]:.3f} m, violations {metrics["violations"]:.2f}')
    return out, metrics, sitl_out.splitlines(), demo.stderr


def test_it_takes_off_flies_lands_and_disarms(hybrid):
    _, _, sitl_lines, demo_err = hybrid
    assert 'landed and disarmed' in demo_err
    changes = [ln.split(': ', 1)[1] for ln in sitl_lines[1:-1] if 'armed (z' in ln]
    states = [c.split(' (')[0].split(': ', 1)[1] for c in changes]
    # OFFBOARD first, then armed in it; the end: AUTO.LAND, then disarmed by the land detector
    assert states[:2] == ['OFFBOARD, disarmed', 'OFFBOARD, armed'], sitl_lines
    assert states[-2:] == ['AUTO.LAND, armed', 'AUTO.LAND, disarmed'], sitl_lines
    z_at_land = float(changes[-2].split('(z ')[1].split(' m')[0])
    assert z_at_land > 1.0                       # it was flying when the land came
    assert sitl_lines[-1].endswith('setpoints') and 'disarmed' in sitl_lines[-1]


def test_the_bag_has_the_autopilot_odometry(hybrid):
    out, metrics, _, _ = hybrid
    recorded = json.loads((out / 'recorded.json').read_text())
    counts = recorded['counts']
    wall = recorded['wall_s']
    for topic in ('/uav/mavlink/odom', '/uav/mavlink/mode', '/uav/mavlink/armed',
                  '/sim/uav/odom', '/uav/cmd/rate_thrust'):
        assert counts.get(topic, 0) > 0, topic
    # 50 Hz of the stand-in's clock for most of the run
    assert counts['/uav/mavlink/odom'] > 0.5 * 50 * REALTIME_FACTOR * wall
    from rosbags.highlevel import AnyReader
    with AnyReader([out / 'bag']) as reader:
        assert '/uav/mavlink/odom' in {c.topic for c in reader.connections}
    assert metrics['steps'] >= 0.95 * metrics['steps_expected']


def test_tracking_after_the_take_off(hybrid):
    _, metrics, _, _ = hybrid
    # the whole run includes the take-off from 1.5 m below the reference
    assert metrics['rmse'] < 1.0
    assert metrics['max_error'] <= 1.5 + 0.1
    # the second half: airborne, over the UGV at rest and launching (measured here: 2.7 cm at
    # factor 0.25 with the demo's default latency compensation of 0.05 s; without it ~9 cm)
    assert metrics['ss_rmse'] < 0.2
    # no attitude limit cycle: without the compensation 43 % of the steps had a roll or pitch
    # rate command at its limit, with it ~1 %
    assert metrics['violations'] < 0.2


def test_the_hybrid_job_compensates_loop_latency_by_default(hybrid):
    out, _, _, demo_err = hybrid
    assert 'controller.mpc.latency = 0.05 s' in demo_err
    params = yaml.safe_load((out / 'params.yaml').read_text())
    assert params['mpc']['ros__parameters']['controller']['mpc']['latency'] == 0.05
