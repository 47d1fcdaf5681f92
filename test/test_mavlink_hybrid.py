"""The hybrid job end to end at 1x real time against the PX4 SITL stand-in.

`coni-tracker-sitl` (PX4 SITL's SIH quadrotor as measured: px4_drive's uav section; on the
ground, disarmed, behind the PX4-like endpoint with PX4's streams, its ground truth included)
runs as a process; `coni-tracker-demo --mavlink` runs sim_node with uav_link:=external (only
the UGV is simulated, on the system clock), the onboard process (engagement: autopilot, the
actuation delay estimated online) and mavlink_bridge_node (auto OFFBOARD and arm). It takes
off, flies px4_drive (the UGV accelerating to 2 m/s, turning, braking), lands with NAV_LAND
and waits for the disarm. The vehicle hovers at throttle 0.49; the bridge assumes 0.5 (its
parameter). On body rates; on attitude targets too (the stand-in closes the attitude loop as
PX4 does) in the slow run (`pytest -m slow`). test_px4_sitl.py flies the same job against PX4
SITL itself (opt-in).
"""
import os
import signal
import subprocess
import sys

import pytest

pytest.importorskip('rclpy')
pytest.importorskip('pymavlink')

import ros_support
from hybrid_support import check_flight, fly, start_autopilot
from mavlink_support import free_port

ros_support.isolate()
HOVER = 0.49


@pytest.fixture(scope='module',
                params=['rates', pytest.param('attitude', marks=pytest.mark.slow)])
def hybrid(request, tmp_path_factory):
    out = tmp_path_factory.mktemp('hybrid')
    port = free_port()
    sitl = start_autopilot(
        [sys.executable, '-m', 'sim_bridge.sitl', '--url', f'udpout:127.0.0.1:{port}',
         '--hover-throttle', str(HOVER)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env={**os.environ, 'PYTHONUNBUFFERED': '1'})
    try:
        run = fly(f'udpin:127.0.0.1:{port}', out, setpoint_mode=request.param)
    finally:
        sitl.send_signal(signal.SIGINT)
        try:
            sitl_out, sitl_err = sitl.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            sitl.kill()
            sitl_out, sitl_err = sitl.communicate()
    assert sitl.returncode == 0, sitl_err
    run.update(out=out, sitl=sitl_out.splitlines())
    return run


def test_it_takes_off_flies_lands_and_disarms(hybrid):
    changes = [ln.split(': ', 1)[1] for ln in hybrid['sitl'][1:-1] if 'armed (z' in ln]
    states = [c.split(' (')[0].split(': ', 1)[1] for c in changes]
    # OFFBOARD first, then armed in it; the end: AUTO.LAND, then disarmed by the land detector
    assert states[:2] == ['OFFBOARD, disarmed', 'OFFBOARD, armed'], hybrid['sitl']
    assert states[-2:] == ['AUTO.LAND, armed', 'AUTO.LAND, disarmed'], hybrid['sitl']
    z_at_land = float(changes[-2].split('(z ')[1].split(' m')[0])
    assert z_at_land > 1.5                       # it was flying when the land came


def test_it_tracks_within_the_bounds_at_real_time(hybrid):
    check_flight(hybrid)


def test_the_relative_sensor_sees_the_ground_truth_and_the_delay_is_measured(hybrid):
    assert 'controller config' in hybrid['stderr'] and 'px4.yaml' in hybrid['stderr']
    log = (hybrid['out'] / 'logs' / 'sim.log').read_text()
    assert "autopilot simulator's ground truth" in log
    mpc = __import__('hybrid_support').last_diagnostics(hybrid['out'] / 'bag', 'mpc')
    # the stand-in's rate loop: 10 ms and a second-order response of mean delay 72 ms
    assert 70.0 < float(mpc['actuation delay ms']) < 130.0
