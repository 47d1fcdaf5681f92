"""The stand-in's UAV (px4_drive's uav section) against PX4 SITL's recorded responses.

    python benchmarks/px4_fit.py [--out docs/figures/px4_fit.png]

test/data/px4_sih_responses.npz holds PX4 SITL's (SIH quadrotor, airframe 10040) measured
body rates for rate doublets on each axis and its specific force along the body z axis (its
IMU, noisy: 1.4 m/s^2 std) for throttle steps, with the commands sent, on one clock. Each
command series is replayed through `UavModel` with the scenario's uav section; the script
prints R^2 per response and plots both side by side.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from coni_tracker.frames import GRAVITY
from sim_bridge.scenario import load_scenario
from sim_bridge.uav import UavModel

DATA = Path(__file__).resolve().parents[1] / 'test' / 'data' / 'px4_sih_responses.npz'
HOVER_THROTTLE = 0.49
"""PX4 SITL's SIH quadrotor hovers at this throttle (of 20 m/s^2)."""


def replay(axis: str, data, cfg, step: float = 0.001):
    """The model's response to a recorded command series: (times, values) at the recorded
    measurement times (rates [rad/s] for roll/pitch/yaw, the realised thrust [m/s^2])."""
    t_cmd, cmd = data[f'{axis}_cmd_t'], data[f'{axis}_cmd']
    model = UavModel(cfg, [0.0, 0.0, 10.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                     [0.0, 0.0, 0.0], GRAVITY)
    ts = np.arange(float(t_cmd[0]), float(t_cmd[-1]), step)
    out = []
    i = {'roll': 0, 'pitch': 1, 'yaw': 2}.get(axis)
    lag = cfg.command_latency
    for t in ts:
        k = int(np.searchsorted(t_cmd, t - lag, side='right')) - 1
        value = float(cmd[max(k, 0)])
        if axis == 'thrust':
            model.set_command(GRAVITY * value / HOVER_THROTTLE, [0.0, 0.0, 0.0])
        else:
            rates = [0.0, 0.0, 0.0]
            rates[i] = value                     # an axis alone: the FRD sign is the same
            model.set_command(GRAVITY, rates)
        model.step(step)
        truth = model.truth()
        out.append(truth.thrust if axis == 'thrust' else truth.omega_A[i])
    t_meas = data[f'{axis}_meas_t']
    return t_meas, np.interp(t_meas, ts + step, out)


def fit(cfg=None) -> dict:
    """{axis: (R^2, t, measured, model)} for roll, pitch, yaw rates and thrust."""
    cfg = cfg or load_scenario('px4_drive').uav
    data = np.load(DATA)
    out = {}
    for axis in ('roll', 'pitch', 'yaw', 'thrust'):
        t, model = replay(axis, data, cfg)
        measured = (data['thrust_specific_force'] if axis == 'thrust'
                    else data[f'{axis}_meas'])
        r2 = 1.0 - np.mean((model - measured) ** 2) / np.var(measured)
        out[axis] = (float(r2), t, measured, model)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--out', type=Path, help='write the figure here (PNG)')
    args = p.parse_args(argv)
    result = fit()
    for axis, (r2, *_) in result.items():
        print(f'{axis:7s} R^2 {r2:.3f}')
    if args.out:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(2, 2, figsize=(11, 7))
        for ax, (axis, (r2, t, measured, model)) in zip(axes.ravel(), result.items(),
                                                       strict=True):
            ax.plot(t, measured, '.', ms=3, label='PX4 SITL (SIH), measured')
            ax.plot(t, model, '-', label='stand-in model')
            unit = ('specific force along body z [m/s^2]' if axis == 'thrust'
                    else f'{axis} rate [rad/s]')
            ax.set(title=f'{axis}: R^2 {r2:.3f}', xlabel='t [s]', ylabel=unit)
            ax.grid(True)
            ax.legend(fontsize=8)
        fig.tight_layout()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out, dpi=110)
        print(f'figure: {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
