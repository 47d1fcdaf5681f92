"""The MAVLink demo as separate processes: bridge and simulator endpoint over UDP, recorded.

The bridge flies with a wrong hover throttle (0.5 on a vehicle that hovers at 0.45): the
controller's residual-acceleration filter absorbs it, and coni-tracker-thrust-cal recovers the
true value from the bag.
"""
import json
import subprocess
import sys

import pytest

pytest.importorskip('rclpy')

import ros_support

ros_support.isolate()

DURATION = 12.0
HOVER_TRUE, HOVER_ASSUMED = 0.45, 0.5


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo_mavlink')
    proc = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--scenario', 'px4_handover',
         '--duration', str(DURATION), '--uav-link', 'mavlink', '--sim-hover-throttle',
         str(HOVER_TRUE), '--bridge-hover-throttle', str(HOVER_ASSUMED), '--out', str(out),
         '--quiet', '--separate'], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, json.loads(proc.stdout.strip().splitlines()[-1]), \
        json.loads((out / 'recorded.json').read_text())


def test_five_processes_fly_over_mavlink(demo):
    _, metrics, recorded = demo
    assert recorded['exit_codes'] == {'imu_preprocessor': 0, 'ukf': 0, 'mpc': 0,
                                      'mavlink_bridge': 0, 'sim': 0}
    assert metrics['steps'] == metrics['steps_expected'] == round(DURATION / 0.01)
    # whole run, including ~1.4 s of the autopilot's own hold before OFFBOARD (10 cm RMS)
    assert metrics['rmse'] < 0.06 and metrics['ss_rmse'] < 0.03
    counts = recorded['counts']
    for topic in ('/uav/mavlink/odom', '/uav/mavlink/mode', '/uav/mavlink/armed'):
        assert counts.get(topic, 0) > 0, topic
    assert counts['/uav/mavlink/odom'] > 0.9 * 50 * DURATION


def test_thrust_calibration_recovers_the_hover_throttle(demo):
    out, _, _ = demo
    proc = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.thrust_cal',
                           str(out / 'bag'), '--out', str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    fit = json.loads(proc.stdout.strip().splitlines()[-1])
    assert fit['hover_throttle_used'] == pytest.approx(HOVER_ASSUMED)
    assert fit['hover_throttle'] == pytest.approx(HOVER_TRUE, abs=0.01)
    assert (out / 'thrust_fit.png').stat().st_size > 10_000
