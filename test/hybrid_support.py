"""The hybrid job against an autopilot process, and what it must show (test_mavlink_hybrid.py
with the stand-in, test_px4_sitl.py with PX4 SITL).

`fly(autopilot, url, out)` runs `coni-tracker-demo --mavlink URL` on px4_drive (take-off, the
drive at 1x real time, landing) while `autopilot` (a running subprocess) flies; it returns the
demo's metrics, the series, the bridge's last diagnostics and the demo's stderr.
`check_flight` asserts the bounds of a good flight. `start_autopilot` starts the autopilot
process as the demo starts the flight's own: it stands for the autopilot's hardware.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

SCENARIO = 'px4_drive'
TAKEOFF = 8.0
SETTLED_RMSE = 0.05      # [m] the second half of the run (after the take-off and hand-over)
SETTLED_MAX = 0.10       # [m] ... at no time above this
RATE_LIMITED = 0.02      # fraction of the steps with a roll or pitch rate at its limit


def start_autopilot(cmd: list[str], **popen) -> subprocess.Popen:
    """`cmd` in its own session at the flight's priority (demo.FLIGHT_NICE), where allowed."""
    from coni_tracker.tools.demo import FLIGHT_NICE
    from coni_tracker.tools.launcher import set_priority
    proc = subprocess.Popen(cmd, start_new_session=True, **popen)
    try:
        set_priority(proc.pid, FLIGHT_NICE, own_session=True)
    except PermissionError:            # not root: the normal priority
        pass
    return proc


def fly(url: str, out: Path, timeout: float = 300.0, setpoint_mode: str = 'rates') -> dict:
    demo = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--mavlink', url, '--scenario',
         SCENARIO, '--takeoff-time', str(TAKEOFF), '--out', str(out), '--quiet',
         '--timeout', str(timeout), '--setpoint-mode', setpoint_mode], capture_output=True,
        text=True, timeout=timeout + 60)
    assert demo.returncode == 0, demo.stderr[-3000:]
    metrics = json.loads(demo.stdout.strip().splitlines()[-1])
    series = dict(np.load(out / 'series.npz'))
    return {'metrics': metrics, 'series': series, 'stderr': demo.stderr,
            'bridge': last_diagnostics(out / 'bag', 'mavlink_bridge')}


def last_diagnostics(bag: Path, node: str) -> dict:
    from rosbags.highlevel import AnyReader
    last = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for c, _, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, c.msgtype).status:
                if status.name.endswith(node):
                    last = {kv.key: kv.value for kv in status.values}
    return last


def check_flight(run: dict, rate_max_rp: float = 3.8) -> dict:
    """Take-off to landing, tracking within the bounds on the full non-inertial model (the
    platform estimate fresh), every tick answered, no watchdog trip; returns the figures."""
    m, s = run['metrics'], run['series']
    assert 'landed and disarmed' in run['stderr']
    half = len(s['t']) // 2
    err = np.linalg.norm(s['p_G_A'] - s['p_ref'], axis=1)
    rates = np.abs(s['rates'][:, :2]).max(axis=1)
    figures = {'ss_rmse': m['ss_rmse'], 'settled_max': float(err[half:].max()),
               'rate_limited': float(np.mean(rates >= 0.999 * rate_max_rp)),
               'ticks': m['steps'] / m['steps_expected'], 'warnings': m['warnings'],
               'static_gravity': m['mode_fraction']['static_gravity'],
               'watchdog_trips': int(run['bridge'].get('watchdog trips', -1))}
    if run['bridge'].get('setpoint mode') == 'attitude':     # the MPC flew on targets
        figures['attitude_targets'] = int(run['bridge']['sent as attitude targets'])
        assert figures['attitude_targets'] >= 0.9 * m['mode_fraction']['mpc'] * m['steps']
    print(f'flight: {figures}')
    assert figures['ss_rmse'] <= SETTLED_RMSE, figures
    assert figures['settled_max'] <= SETTLED_MAX, figures
    if 'attitude_targets' not in figures:       # on attitude targets the rates are not flown
        assert figures['rate_limited'] < RATE_LIMITED, figures
    assert figures['watchdog_trips'] == 0, figures
    assert figures['static_gravity'] <= 0.01, figures   # the platform estimate in every step
    assert m['warnings'] == [], figures          # >= 99 % of the ticks, <= 1 % missed or late
    return figures
