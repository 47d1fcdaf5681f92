#!/usr/bin/env python
"""How the `full` controller's tracking RMSE scales with sensor noise (the x4 noise case).

Step 1 (scaling): `full` on the six shipped scenarios at noise scales 0 (noise-free), 0.5, 1, 2, 4;
per scale the mean RMSE over seeds, the noise-driven part sqrt(RMSE^2 - RMSE_0^2), its log-log
slope against the scale, and the rise x1 -> x4.
Step 2 (split): at x4, one channel group at a time: the UGV IMU (gyro + accel) at x4 with the
relative state at x1, and the relative state (position + velocity + attitude) at x4 with the IMU
at x1; the relative state is split further into position + velocity and attitude.
Step 3 (tune, optional): `full` with controller overrides at x1 and x4 (oracle retuning).

Besides the tracking RMSE (true p_G_A vs reference) each run records the RMSE of the relative
filter's position estimate (filtered p vs true p, the MPC's input) and of the UKF's a_app.

Runs are cached in a JSON file (--cache), so the tables can be reprinted and extended cheaply.
    nice -n 19 python noise_scaling.py                 # steps 1 and 2, then the tables
    nice -n 19 python noise_scaling.py --steps tune --tune 'relative_filter.q_vel=0.01'
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from coni_tracker.tools.report import loglog_slope, md_table

SCENARIOS = ('low_dynamic', 'high_dynamic', 'extreme_high_v_low_w',
             'case1_linear_accel', 'case2_angular_velocity', 'case3_angular_accel')
CONDITIONS = SCENARIOS[:3]
SCALES = (0.0, 0.5, 1.0, 2.0, 4.0)
IMU = ('gyro', 'accel')
RELATIVE = ('position', 'velocity', 'attitude')
SPLIT_SCENARIOS = ('low_dynamic', 'high_dynamic')
SPLIT_ARMS = (  # label, IMU scale, relative p/v scale, relative attitude scale (None: = p/v)
    ('all x1', 1.0, 1.0, None), ('IMU x4, relative x1', 4.0, 1.0, None),
    ('IMU x1, relative x4', 1.0, 4.0, None), ('p+v x4 only', 1.0, 4.0, 1.0),
    ('attitude x4 only', 1.0, 1.0, 4.0), ('all x4', 4.0, 4.0, None), ('none (x0)', 0.0, 0.0, None))


# --------------------------------------------------------------------------- one run


def _noise_overrides(scenario, imu_scale: float, rel_scale: float,
                     att_scale: float | None = None) -> dict:
    """noise.* overrides: the scenario's stds x imu_scale (gyro, accel), x rel_scale (others).

    att_scale, when given, replaces rel_scale for the relative attitude alone.

    noise.scale multiplies every std in the simulator (sim_bridge/simulator.py); it is set to 1
    and the per-channel stds are scaled instead, so both groups can differ.
    """
    n = scenario.noise
    base = n.scale
    out = {'noise.scale': 1.0}
    for ch in IMU:
        out[f'noise.{ch}'] = getattr(n, ch) * base * imu_scale
    for ch in RELATIVE:
        k = att_scale if (ch == 'attitude' and att_scale is not None) else rel_scale
        out[f'noise.{ch}'] = getattr(n, ch) * base * k
    return out


def run_one(scenario_name: str, seed: int, imu_scale: float, rel_scale: float,
            cfg_overrides: dict | None = None, duration: float | None = None,
            att_scale: float | None = None) -> dict:
    from coni_tracker.config import load_controller_config
    from sim_bridge.closed_loop import run_closed_loop
    from sim_bridge.scenario import load_scenario

    base = load_scenario(scenario_name)
    overrides = {'seed': seed, **_noise_overrides(base, imu_scale, rel_scale, att_scale)}
    if duration is not None:
        overrides['duration'] = duration
    scenario = load_scenario(scenario_name, overrides)
    cfg = load_controller_config(overrides=dict(cfg_overrides or {}))

    t0 = time.perf_counter()
    res = run_closed_loop(scenario, cfg)
    s = res.series
    rec = {'rmse': res.metrics['rmse'], 'ss_rmse': res.metrics['ss_rmse'],
           'max_error': res.metrics['max_error'], 'wall_s': time.perf_counter() - t0}
    e = np.linalg.norm(s['p_est'] - s['p_G_A'], axis=1)   # the relative filter's error
    rec['est_rmse'] = float(np.sqrt(np.nanmean(e ** 2)))
    da = s['a_app_est'] - s['a_app_G']
    ok = np.all(np.isfinite(da), axis=1)
    rec['a_app_err_rms'] = float(np.sqrt(np.mean(np.sum(da[ok] ** 2, axis=1))))
    dw = s['omega_est'] - s['omega_G']
    ok = np.all(np.isfinite(dw), axis=1)
    rec['omega_err_rms'] = float(np.sqrt(np.mean(np.sum(dw[ok] ** 2, axis=1))))
    return rec


# --------------------------------------------------------------------------- cache


class Cache:
    def __init__(self, path: Path):
        self.path = path
        self.data = json.loads(path.read_text()) if path.exists() else {}

    @staticmethod
    def key(scenario, seed, imu, rel, cfg_overrides, duration, att=None) -> str:
        over = ','.join(f'{k}={v!r}' for k, v in sorted((cfg_overrides or {}).items()))
        att = '' if att is None or att == rel else f'|att{att:g}'
        return f'{scenario}|{seed}|{imu:g}|{rel:g}|{over}|{duration}{att}'

    def get(self, scenario, seed, imu, rel, cfg_overrides=None, duration=None, run=True,
            att=None):
        k = self.key(scenario, seed, imu, rel, cfg_overrides, duration, att)
        if k not in self.data:
            if not run:
                return None
            rec = run_one(scenario, seed, imu, rel, cfg_overrides, duration, att)
            self.data[k] = rec
            self.path.write_text(json.dumps(self.data, indent=0))
            print(f'  {scenario} seed {seed} imu x{imu:g} rel x{rel:g} '
                  f'{"" if att is None else f"att x{att:g} "}'
                  f'{k.split("|")[4] or "default"}: RMSE {100 * rec["rmse"]:.2f} cm '
                  f'({rec["wall_s"]:.1f} s)', file=sys.stderr, flush=True)
        return self.data[k]


# --------------------------------------------------------------------------- tables


def _mean(recs, metric):
    vals = [r[metric] for r in recs if r is not None and math.isfinite(r.get(metric, math.nan))]
    return (float(np.mean(vals)), float(np.std(vals, ddof=1)) if len(vals) > 1 else math.nan,
            len(vals)) if vals else (math.nan, math.nan, 0)


def _nz(x):
    return x if math.isfinite(x) else 0.0


def _predictions(r0: float, r1: float) -> list[str]:
    """x4 RMSE if the floor r0 stays and the x1 noise part scales by 4^(3/4) (the Kalman
    r^(3/8) law) or by 4 (linear); and the largest x1 noise part that allows a +50 % rise
    under the r^(3/8) law: n1^2 (16^(3/4) - 2.25) <= 1.25 r0^2."""
    if not (math.isfinite(r0) and math.isfinite(r1)) or r1 < r0:
        return ['', '', '']
    n1 = math.sqrt(r1 ** 2 - r0 ** 2)
    out = []
    for k in (4 ** 0.75, 4.0):
        x4 = math.sqrt(r0 ** 2 + (k * n1) ** 2)
        out.append(f'{100 * x4:.2f} ({100 * (x4 / r1 - 1):+.0f} %)')
    out.append(f'{100 * r0 * math.sqrt(1.25 / (16 ** 0.75 - 2.25)):.2f}')
    return out


def scaling_tables(cache: Cache, scenarios, scales, seeds_for, cfg_overrides=None, duration=None):
    head = ['Scenario', 'seeds', *(f'x{s:g}' for s in scales), 'rise x1→x4',
            'noise part x1', 'noise part x4', 'slope noise part (0.5-4)', 'slope 1→2',
            'slope 2→4', 'slope RMSE (1-4)', 'floor share of x1 RMSE²',
            'x4 if noise part x4^(3/4) (rise)', 'x4 if noise part x4 (rise)',
            'noise part x1 allowed for +50 %']
    rows, est_rows = [], []
    for sc in scenarios:
        seeds = seeds_for(sc)
        m = {s: _mean([cache.get(sc, sd, s, s, cfg_overrides, duration, run=False)
                       for sd in seeds], 'rmse') for s in scales}
        e = {s: _mean([cache.get(sc, sd, s, s, cfg_overrides, duration, run=False)
                       for sd in seeds], 'est_rmse') for s in scales}
        a = {s: _mean([cache.get(sc, sd, s, s, cfg_overrides, duration, run=False)
                       for sd in seeds], 'a_app_err_rms') for s in scales}
        r0 = m[0.0][0] if 0.0 in m else 0.0
        noise = {s: math.sqrt(max(m[s][0] ** 2 - r0 ** 2, 0.0)) for s in scales if s > 0}
        pos = [s for s in scales if s > 0]
        rise = m[4.0][0] / m[1.0][0] - 1.0 if 4.0 in m and 1.0 in m else math.nan

        def loc(a, b, noise=noise):
            return (math.log(noise[b] / noise[a]) / math.log(b / a)
                    if a in noise and b in noise and noise[a] > 0 else math.nan)
        rows.append([sc, len(seeds),
                     *(f'{100 * m[s][0]:.2f} ± {100 * _nz(m[s][1]):.2f}' for s in scales),
                     f'{100 * rise:+.0f} %', f'{100 * noise.get(1.0, math.nan):.2f}',
                     f'{100 * noise.get(4.0, math.nan):.2f}',
                     f'{loglog_slope(pos, noise):.2f}', f'{loc(1.0, 2.0):.2f}',
                     f'{loc(2.0, 4.0):.2f}',
                     f'{loglog_slope([s for s in pos if s >= 1], {s: m[s][0] for s in pos}):.2f}',
                     f'{100 * r0 ** 2 / m[1.0][0] ** 2:.1f} %' if 1.0 in m else '',
                     *_predictions(r0, m[1.0][0] if 1.0 in m else math.nan)])
        est_rows.append([sc, *(f'{100 * e[s][0]:.2f}' for s in scales),
                         f'{loglog_slope(pos, {s: e[s][0] for s in pos}):.2f}',
                         *(f'{a[s][0]:.3f}' for s in scales),
                         f'{loglog_slope(pos, {s: a[s][0] for s in pos}):.2f}'])
    t1 = md_table(head, rows)
    t2 = md_table(['Scenario', *(f'est x{s:g} [cm]' for s in scales), 'slope est',
                   *(f'a_app err x{s:g} [m/s²]' for s in scales), 'slope a_app'], est_rows)
    return t1, t2


def split_table(cache: Cache, scenarios, seeds, cfg_overrides=None, duration=None):
    arms = [(label, imu, rel, att) for label, imu, rel, att in SPLIT_ARMS]
    head = ['Scenario', *(a[0] + ' [cm]' for a in arms), 'IMU share of x4 excess',
            'relative share of x4 excess', 'p+v share', 'attitude share',
            'est. err all x4 / IMU x4 / rel x4 [cm]']
    rows = []
    for sc in scenarios:
        m = {}
        est = {}
        for label, imu, rel, att in arms:
            recs = [cache.get(sc, sd, imu, rel, cfg_overrides, duration, run=False, att=att)
                    for sd in seeds]
            m[label] = _mean(recs, 'rmse')[0]
            est[label] = _mean(recs, 'est_rmse')[0]
        base = m['all x1'] ** 2
        ex_all = m['all x4'] ** 2 - base
        ex_imu = m['IMU x4, relative x1'] ** 2 - base
        ex_rel = m['IMU x1, relative x4'] ** 2 - base
        ex_pv = m['p+v x4 only'] ** 2 - base
        ex_att = m['attitude x4 only'] ** 2 - base
        rows.append([sc, *(f'{100 * m[a[0]]:.2f}' for a in arms),
                     f'{100 * ex_imu / ex_all:.0f} %', f'{100 * ex_rel / ex_all:.0f} %',
                     f'{100 * ex_pv / ex_all:.0f} %', f'{100 * ex_att / ex_all:.0f} %',
                     f'{100 * est["all x4"]:.2f} / {100 * est["IMU x4, relative x1"]:.2f} / '
                     f'{100 * est["IMU x1, relative x4"]:.2f}'])
    note = (f'seeds {list(seeds)}; shares are of the excess mean-square error over x1, '
            '(RMSE_arm² - RMSE_x1²) / (RMSE_all_x4² - RMSE_x1²); they need not add to 100 %.')
    return note + '\n\n' + md_table(head, rows)


# --------------------------------------------------------------------------- CLI


def parse_overrides(text: str) -> dict:
    out = {}
    for item in filter(None, (t.strip() for t in text.split(';'))):
        k, v = item.split('=', 1)
        out[k.strip()] = json.loads(v) if v.strip()[0] in '[{' else _num(v.strip())
    return out


def _num(v: str):
    if v in ('true', 'false'):
        return v == 'true'
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--steps', default='scaling,split', help='scaling, split, tune (comma list)')
    p.add_argument('--scenarios', default=','.join(SCENARIOS))
    p.add_argument('--scales', default=','.join(f'{s:g}' for s in SCALES))
    p.add_argument('--seeds', type=int, default=3, help='seeds of the three conditions')
    p.add_argument('--seeds-cases', type=int, default=3, help='seeds of the three cases')
    p.add_argument('--split-seeds', type=int, default=2)
    p.add_argument('--duration', type=float, default=None, help='default: scenario (20 s)')
    p.add_argument('--cache', type=Path, default=Path('/tmp/noise_scaling_cache.json'))
    p.add_argument('--tune', action='append', default=[],
                   help="step 'tune': controller overrides 'key=value;key=value' (repeatable)")
    p.add_argument('--tune-scenarios', default=','.join(SPLIT_SCENARIOS))
    p.add_argument('--tune-seeds', type=int, default=2)
    p.add_argument('--tune-scales', default='1,4')
    p.add_argument('--print-only', action='store_true', help='no new runs, tables from cache')
    args = p.parse_args(argv)

    from coni_tracker.runtime import limit_blas_threads
    limit_blas_threads()
    steps = set(args.steps.split(','))
    scenarios = args.scenarios.split(',')
    scales = tuple(float(s) for s in args.scales.split(','))
    cache = Cache(args.cache)

    def seeds_for(sc):
        return tuple(range(args.seeds if sc in CONDITIONS else args.seeds_cases))

    if not args.print_only:
        if 'scaling' in steps:
            # seed-major order: a partial run still covers every scenario and scale
            for sd in range(max(args.seeds, args.seeds_cases)):
                for sc in scenarios:
                    if sd in seeds_for(sc):
                        for s in scales:
                            cache.get(sc, sd, s, s, duration=args.duration)
        if 'split' in steps:
            for sc in SPLIT_SCENARIOS:
                for sd in range(args.split_seeds):
                    for _, imu, rel, att in SPLIT_ARMS:
                        cache.get(sc, sd, imu, rel, duration=args.duration, att=att)
        if 'tune' in steps:
            for text in args.tune:
                over = parse_overrides(text)
                for sd in range(args.tune_seeds):
                    for sc in args.tune_scenarios.split(','):
                        for s in (float(x) for x in args.tune_scales.split(',')):
                            cache.get(sc, sd, s, s, over, args.duration)

    if 'scaling' in steps:
        t1, t2 = scaling_tables(cache, scenarios, scales, seeds_for, duration=args.duration)
        print('### RMSE [cm] of `full` per noise scale (mean ± std over seeds)\n')
        print('noise part = sqrt(RMSE_s² - RMSE_0²) [cm], from the seed means; slopes are '
              'd log / d log(scale).\n')
        print(t1)
        print('\n### Estimation errors: relative filter p (MPC input) and UKF a_app\n')
        print(t2)
    if 'split' in steps:
        print('\n### Channel groups at x4 (noise on one group at a time), RMSE [cm]\n')
        print(split_table(cache, SPLIT_SCENARIOS, tuple(range(args.split_seeds)),
                          duration=args.duration))
    if 'tune' in steps and args.tune:
        tsc = args.tune_scenarios.split(',')
        tscales = [float(x) for x in args.tune_scales.split(',')]
        head = ['overrides', *(f'{sc} x{s:g}' for sc in tsc for s in tscales),
                *(f'{sc} rise' for sc in tsc)]
        rows = []
        for text in ['', *args.tune]:
            over = parse_overrides(text)
            vals, rises = [], []
            for sc in tsc:
                m = {s: _mean([cache.get(sc, sd, s, s, over, args.duration, run=False)
                               for sd in range(args.tune_seeds)], 'rmse')[0] for s in tscales}
                vals += [f'{100 * m[s]:.2f}' for s in tscales]
                if 1.0 in m and 4.0 in m:
                    rises.append(f'{100 * (m[4.0] / m[1.0] - 1):+.0f} %')
            rows.append([text or 'default', *vals, *rises])
        print(f'\n### Retuning (RMSE [cm], seeds 0..{args.tune_seeds - 1})\n')
        print(md_table(head, rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
