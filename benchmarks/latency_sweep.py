"""Benchmark: tracking versus loop latency, in closed loop against the simulator.

    python benchmarks/latency_sweep.py [--scenario high_dynamic px4_handover]
        [--latency-ms 0 10 20 30 40 60] [--split 0.5] [--compensate [--extra-ms E]]
        [--relative-rate HZ] [--set KEY=VALUE]

A total latency L is split between the relative-state delivery (`relative.latency` = split L)
and the actuation (`uav.command_latency` = (1 - split) L), both modelled in world truth by the
simulator. The controller measures the relative state's age from its stamps at every step;
`--compensate` tells it the actuation part (`mpc.latency` = (1 - split) L), plus `--extra-ms`;
`--relative-rate` sets the relative-state sample rate (PX4 telemetry: ~50 Hz).
Prints one row per scenario and latency: RMSE, max error, violation fraction (clipped
setpoints, solver fallbacks, tilt beyond the limit) and the fraction of steps whose roll or
pitch rate command sits at the rate limit (bang-bang attitude control when it is large).
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from coni_tracker.runtime import limit_blas_threads


def run_point(job):
    """One closed-loop run -> (scenario, latency_ms, metrics dict with rate_sat)."""
    scenario_name, latency_ms, split, compensate, extra_ms, relative_rate, overrides = job
    limit_blas_threads()
    from coni_tracker.config import load_controller_config
    from sim_bridge.closed_loop import run_closed_loop
    from sim_bridge.scenario import load_scenario

    L = 1e-3 * latency_ms
    sc_over = {'relative.latency': split * L, 'uav.command_latency': (1.0 - split) * L}
    if relative_rate is not None:
        sc_over['relative.rate'] = relative_rate
    scenario = load_scenario(scenario_name, sc_over)
    over = dict(overrides)
    if compensate:
        over['mpc.latency'] = max((1.0 - split) * L + 1e-3 * extra_ms, 0.0)
    cfg = load_controller_config(overrides=over)
    r = run_closed_loop(scenario, cfg)
    rates = np.abs(r.series['rates'][:, :2])
    m = dict(r.metrics)
    m['rate_sat'] = float(np.mean(np.any(rates >= cfg.vehicle.rate_max_rp * (1 - 1e-9), axis=1)))
    return scenario_name, latency_ms, m


def main() -> None:
    import yaml
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', nargs='+', default=['high_dynamic', 'px4_handover'])
    p.add_argument('--latency-ms', nargs='+', type=float, default=[0, 10, 20, 30, 40, 60])
    p.add_argument('--split', type=float, default=0.5,
                   help='fraction of the latency on the measurement side (rest: actuation)')
    p.add_argument('--compensate', action='store_true',
                   help='set the controller\'s mpc.latency to the true actuation delay')
    p.add_argument('--extra-ms', type=float, default=0.0,
                   help='with --compensate: add this to mpc.latency [ms]')
    p.add_argument('--relative-rate', type=float,
                   help='relative-state sample rate [Hz] (default: the scenario\'s)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='controller override (repeatable)')
    p.add_argument('--jobs', type=int, default=2)
    args = p.parse_args()
    overrides = []
    for item in args.set:
        key, _, value = item.partition('=')
        overrides.append((key.strip(), yaml.safe_load(value)))
    jobs = [(s, lat, args.split, args.compensate, args.extra_ms, args.relative_rate,
             tuple(overrides))
            for s in args.scenario for lat in args.latency_ms]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run_point, jobs))
    label = ' '.join(args.set) or 'default config'
    print(f'# {label}; split {args.split:g} measurement / {1 - args.split:g} actuation; '
          f'compensated: {args.compensate} (+{args.extra_ms:g} ms); relative rate: '
          f'{args.relative_rate or "scenario"}')
    print(f'{"scenario":<14} {"L [ms]":>6} {"RMSE [cm]":>9} {"max [cm]":>8} '
          f'{"viol":>6} {"rate sat":>8}')
    for name, lat, m in results:
        print(f'{name:<14} {lat:>6g} {100 * m["rmse"]:>9.2f} {100 * m["max_error"]:>8.2f} '
              f'{m["violations"]:>6.3f} {m["rate_sat"]:>8.3f}')


if __name__ == '__main__':
    main()
