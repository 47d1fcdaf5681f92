"""coni-tracker-thrust-cal: the hover throttle of a vehicle, from a bag of a MAVLink flight.

    coni-tracker-thrust-cal out/demo_mavlink/bag [--hover-throttle-used 0.5] [--out DIR]

Reads the controller's setpoints (/uav/cmd/rate_thrust: thrust [m/s^2]), the vehicle's state
as the bridge reported it (/uav/mavlink/odom), when the autopilot flew the setpoints
(/uav/mavlink/engaged; the whole bag if it is absent) and the hover throttle the bridge flew
with (its /diagnostics, or --hover-throttle-used), rebuilds the normalized thrust that was sent
and fits `coni_tracker.px4.calibration.fit_hover_throttle` over the engaged time. Prints the
fit and the parameter line to put in the bridge's parameters (or PX4's MPC_THR_HOVER); --out
also writes a plot. Fly a few
seconds of hover with gentle climbs and descents in OFFBOARD (any tracking run will do). Runs
without ROS. The last stdout line is the fit as JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from coni_tracker.frames import GRAVITY, quat_to_rot
from coni_tracker.nodes import conversions as cv
from coni_tracker.px4.calibration import fit_hover_throttle, specific_thrust
from coni_tracker.tools.analyze import read_bag
from coni_tracker.topics import DIAGNOSTICS, MAVLINK_ENGAGED, MAVLINK_ODOM, SETPOINT


def bridge_hover_throttle(diagnostics) -> float | None:
    """The last 'hover throttle' the MAVLink bridge reported in /diagnostics."""
    value = None
    for msg in diagnostics:
        for status in msg.status:
            if 'mavlink_bridge' not in status.name:
                continue
            for kv in status.values:
                if kv.key == 'hover throttle':
                    value = float(kv.value)
    return value


def engaged_windows(engaged, setpoints) -> list[tuple[float, float]] | None:
    """[(t_start, t_end), ...] in stamp time [s] while /uav/mavlink/engaged was true.

    engaged and setpoints are [(log time, message), ...]; the latched Bool carries no stamp, so
    its log times are mapped onto stamp time through the setpoints' (log time, stamp) pairs.
    None if the bag has no engagement record."""
    if not engaged:
        return None
    t_log = np.array([t for t, _ in setpoints])
    t_stamp = np.array([cv.stamp_to_sec(m.header.stamp) for _, m in setpoints])
    order = np.argsort(t_log, kind='stable')
    t_log, t_stamp = t_log[order], t_stamp[order]
    windows, start = [], None
    for t, msg in engaged:
        if msg.data and start is None:
            start = t
        elif not msg.data and start is not None:
            windows.append((start, t))
            start = None
    if start is not None:
        windows.append((start, np.inf))
    return [(float(np.interp(a, t_log, t_stamp)), float(np.interp(b, t_log, t_stamp)))
            for a, b in windows]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--hover-throttle-used', type=float, default=None,
                    help='the bridge\'s hover_throttle during the flight (default: from its '
                         '/diagnostics in the bag)')
    ap.add_argument('--out', type=Path, default=None, help='write thrust_fit.png here')
    args = ap.parse_args(argv)
    try:
        timed = read_bag(args.bag, (SETPOINT, MAVLINK_ODOM, DIAGNOSTICS, MAVLINK_ENGAGED),
                         log_times=True)
    except Exception as exc:          # rosbags raises several unrelated types for bad bags
        print(f'{args.bag}: cannot read the bag: {exc}', file=sys.stderr)
        return 2
    msgs = {topic: [m for _, m in timed[topic]] for topic in (SETPOINT, MAVLINK_ODOM, DIAGNOSTICS)}
    h_used = args.hover_throttle_used or bridge_hover_throttle(msgs[DIAGNOSTICS])
    if h_used is None or not 0.0 < h_used < 1.0:
        print('the hover throttle the bridge used is unknown: no mavlink_bridge diagnostics '
              'in the bag; pass --hover-throttle-used', file=sys.stderr)
        return 2
    for topic in (SETPOINT, MAVLINK_ODOM):
        if not msgs[topic]:
            print(f'{args.bag}: no messages on {topic}', file=sys.stderr)
            return 2
    t_cmd = np.array([cv.stamp_to_sec(m.header.stamp) for m in msgs[SETPOINT]])
    throttle = np.clip(h_used * np.array([m.twist.linear.z for m in msgs[SETPOINT]]) / GRAVITY,
                       0.0, 1.0)
    odom = msgs[MAVLINK_ODOM]
    t = np.array([cv.stamp_to_sec(m.header.stamp) for m in odom])
    R = np.array([quat_to_rot(cv.quat(m.pose.pose.orientation)) for m in odom])
    v = np.einsum('nij,nj->ni', R, np.array([cv.vec(m.twist.twist.linear) for m in odom]))
    order_c, order_o = np.argsort(t_cmd, kind='stable'), np.argsort(t, kind='stable')
    windows = engaged_windows(timed[MAVLINK_ENGAGED], timed[SETPOINT])
    if windows is None:
        print(f'{args.bag}: no {MAVLINK_ENGAGED} record: fitting the whole bag, including any time '
              'the autopilot flew on its own', file=sys.stderr)
    try:
        fit = fit_hover_throttle(t_cmd[order_c], throttle[order_c], t[order_o], v[order_o],
                                 R[order_o], windows)
    except ValueError as exc:
        print(f'{args.bag}: {exc}', file=sys.stderr)
        return 1
    print(f'flown with hover_throttle = {h_used:.3f}; estimated {fit.describe()}')
    print(f'set in the bridge parameters:  hover_throttle: {fit.hover_throttle:.3f}  '
          '(or PX4 MPC_THR_HOVER, with hover_throttle_source: autopilot)')
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = plot_fit(t_cmd[order_c], throttle[order_c], t[order_o], v[order_o], R[order_o],
                        fit, args.out / 'thrust_fit.png')
        print(f'plot: {path}')
    print(json.dumps({**asdict(fit), 'hover_throttle_used': h_used}))
    return 0


def plot_fit(t_cmd, throttle, t, v, R, fit, path: Path) -> Path:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    grid, thrust, _ = specific_thrust(t, v, R)
    x = np.interp(grid - fit.lag, t_cmd, throttle)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(x, thrust, '.', ms=2, alpha=0.4, label='flight data')
    xs = np.linspace(0.0, 1.0, 2)
    ax.plot(xs, fit.gain * xs, 'r-', label=f'T = {fit.gain:.2f} x')
    ax.axhline(GRAVITY, color='k', lw=0.8, ls=':')
    ax.axvline(fit.hover_throttle, color='r', lw=0.8, ls=':',
               label=f'hover {fit.hover_throttle:.3f}')
    ax.set_xlim(0.0, min(1.0, 1.5 * float(np.max(x))))
    ax.set_xlabel('normalized thrust sent')
    ax.set_ylabel('specific force along body z [m/s^2]')
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


if __name__ == '__main__':
    sys.exit(main())
