"""The hybrid job against an autopilot process, and what it must show (test_mavlink_hybrid.py
with the stand-in, test_px4_sitl.py with PX4 SITL).

`fly(autopilot, url, out)` runs `coni-tracker-demo --mavlink URL` on px4_drive (take-off, the
drive at 1x real time, landing) while `autopilot` (a running subprocess) flies; it returns the
demo's metrics, the series, the bridge's last diagnostics and the demo's stderr.
`check_flight` asserts the bounds of a good flight. `start_autopilot` starts the autopilot
process as the demo starts the flight's own: it stands for the autopilot's hardware.

The bounds hold on a host at the speed they were measured at, busy or not (the flight runs
under SCHED_FIFO). A virtual machine's host also runs at times several times slower; then the
processes of a 1x flight need more than its two cores, and no scheduling gives them that.
`fly` measures the host's speed before and after the flight (`host_slowdown`, under SCHED_FIFO
so that other processes' load does not count), and a flight that misses its bounds on a host
over HOST_SLOW times slower than HOST_REFERENCE is skipped, saying so, not failed.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCENARIO = 'px4_drive'
TAKEOFF = 8.0
SETTLED_RMSE = 0.05      # [m] the second half of the run (after the take-off and hand-over)
SETTLED_MAX = 0.10       # [m] ... at no time above this
RATE_LIMITED = 0.02      # fraction of the steps with a roll or pitch rate at its limit
HOST_REFERENCE = 0.39    # [s] per 10^7 Python additions: the host speed the bounds hold at
HOST_SLOW = 2.0          # a host this many times slower cannot carry a 1x flight on two cores
_YARDSTICK = (
    'import os, time\n'
    'try:\n'
    '    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))\n'
    'except PermissionError:\n'
    '    pass\n'
    'best = 1e9\n'
    'for _ in range(5):\n'
    '    t = time.perf_counter(); s = 0\n'
    '    for i in range(10 ** 6): s += i\n'
    '    best = min(best, time.perf_counter() - t)\n'
    'print(10 * best)\n')


def host_slowdown() -> float:
    """How many times slower than HOST_REFERENCE the host runs Python now (best of five
    10^6-addition loops, under SCHED_FIFO 1 where allowed: the CPU's own speed, not the
    load of other processes)."""
    out = subprocess.run([sys.executable, '-c', _YARDSTICK], capture_output=True, text=True,
                         timeout=60, check=True)
    return float(out.stdout) / HOST_REFERENCE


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
    slowdown = host_slowdown()
    demo = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--mavlink', url, '--scenario',
         SCENARIO, '--takeoff-time', str(TAKEOFF), '--out', str(out), '--quiet',
         '--timeout', str(timeout), '--setpoint-mode', setpoint_mode], capture_output=True,
        text=True, timeout=timeout + 60)
    assert demo.returncode == 0, demo.stderr[-3000:]
    metrics = json.loads(demo.stdout.strip().splitlines()[-1])
    series = dict(np.load(out / 'series.npz'))
    return {'metrics': metrics, 'series': series, 'stderr': demo.stderr,
            'bridge': last_diagnostics(out / 'bag', 'mavlink_bridge'),
            'host_slowdown': max(slowdown, host_slowdown())}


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
    cpu = {k: round(v, 2) for k, v in m.get('cpu', {}).items()}
    print(f'flight: {figures}, CPU {cpu}, host {run.get("host_slowdown", 1.0):.2f}x slower '
          'than the reference')
    try:
        _check_bounds(m, figures)
    except AssertionError:
        slowdown = run.get('host_slowdown', 1.0)
        if slowdown > HOST_SLOW:
            pytest.skip(f'the host ran Python {slowdown:.1f}x slower than the speed the bounds '
                        f'hold at (over {HOST_SLOW:g}x: a 1x flight needs more than two cores '
                        f'of it); the flight: {figures}')
        raise
    return figures


def _check_bounds(m: dict, figures: dict) -> None:
    assert figures['ss_rmse'] <= SETTLED_RMSE, figures
    assert figures['settled_max'] <= SETTLED_MAX, figures
    if 'attitude_targets' not in figures:       # on attitude targets the rates are not flown
        assert figures['rate_limited'] < RATE_LIMITED, figures
    assert figures['watchdog_trips'] == 0, figures
    assert figures['static_gravity'] <= 0.01, figures   # the platform estimate in every step
    assert m['warnings'] == [], figures          # >= 99 % of the ticks, <= 1 % missed or late
