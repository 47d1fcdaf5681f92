"""Tables and the paper's reference numbers for `coni-tracker-experiments` (its figures:
`report_plots`).

Everything here works on *records*: flat dicts, one per closed-loop run, with the job's keys
(scenario, variant, seed, noise_scale, duration, and v, omega, r, alpha for sweep points), the
run's metrics (rmse, ss_rmse, max_error, u_smoothness, violations, settle_time, ...) in SI
units and `error` (empty when the run succeeded). Failed runs are skipped by every table and
counted in its `n` column.
"""
from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

CONDITIONS = ('low_dynamic', 'high_dynamic', 'extreme_high_v_low_w')
CASES = ('case1_linear_accel', 'case2_angular_velocity', 'case3_angular_accel')

CONDITION_LABELS = {
    'low_dynamic': 'LowDynamic Disturb',
    'high_dynamic': 'HighDynamic Disturb',
    'extreme_high_v_low_w': 'Extreme HighV LowW',
}

PAPER_TABLE6 = {
    # paper Table 6 (section 5.4.1), cm; the paper does not say whether RMSE or ss-RMSE
    'low_dynamic': {'MPC_Base': 15.1, 'MPC_Comp': 14.45, 'MPC_AW': 8.37, 'MPC_Full': 8.55,
                    'MPC_Noisy': 9.10},
    'high_dynamic': {'MPC_Base': 15.46, 'MPC_Comp': 10.98, 'MPC_AW': 18.25, 'MPC_Full': 13.80,
                     'MPC_Noisy': 12.8},
    'extreme_high_v_low_w': {'MPC_Base': 20.68, 'MPC_Comp': 18.72, 'MPC_AW': 10.32,
                             'MPC_Full': 10.58, 'MPC_Noisy': 10.53},
}

TABLE6_ARMS = {
    # Table 6 column -> (our variant label, noise scale)
    'MPC_Base': ('mpc_only', 1.0),
    'MPC_Comp': ('comp_only', 1.0),
    'MPC_AW': ('aw_only', 1.0),
    'MPC_Full': ('full', 1.0),
    'MPC_Noisy': ('full', 4.0),
}

PAPER_CASES = [
    # (case, variant, metric, paper value [SI], how the paper states it) -- section 5.4.2
    ('case1_linear_accel', 'full', 'settle_time_steps', 0.5,
     'CGS-MPC back within 0.05 m in 0.5 s'),
    ('case1_linear_accel', 'no_comp', 'max_error_steps', 0.6,
     'uncompensated scheme: peak up to 0.6 m'),
    ('case1_linear_accel', 'mpc_only', 'max_error_steps', 0.6,
     'uncompensated scheme: peak up to 0.6 m'),
    ('case1_linear_accel', 'no_comp', 'settle_time_steps', 3.5,
     'uncompensated scheme: convergence 3-4 s'),
    ('case1_linear_accel', 'mpc_only', 'settle_time_steps', 3.5,
     'uncompensated scheme: convergence 3-4 s'),
    ('case2_angular_velocity', 'mpc_only', 'rmse', 0.55, 'baseline MPC at 2 rad/s: RMSE 0.55 m'),
    ('case2_angular_velocity', 'full', 'ss_rmse', 0.12, 'CGS-MPC: steady-state RMSE 0.12 m'),
    ('case3_angular_accel', 'no_ukf', 'max_error_steps', 0.65,
     'raw-differential scheme: peak drift 0.65 m'),
    ('case3_angular_accel', 'full', 'max_error_steps', 0.25,
     'CGS-MPC (UKF preview): peak 0.25 m'),
]

PAPER_NOISE = {cond: (row['MPC_Full'], row['MPC_Noisy']) for cond, row in PAPER_TABLE6.items()}
"""Table 6: full at noise x1 and x4, cm."""

METRIC_UNITS = {'rmse': 'm', 'ss_rmse': 'm', 'max_error': 'm', 'settle_time': 's',
                'u_smoothness': 'm/s^2', 'violations': '%', 'max_error_steps': 'm',
                'settle_time_steps': 's', 'max_error_startup': 'm'}


# --------------------------------------------------------------------------- records


def ok(records: Iterable[dict]) -> list[dict]:
    """The records of runs that succeeded."""
    return [r for r in records if not r.get('error')]


def select(records: Iterable[dict], **where) -> list[dict]:
    """Successful records whose fields equal `where` (floats compared with a tolerance)."""
    out = []
    for rec in ok(records):
        if all(_equal(rec.get(k), v) for k, v in where.items()):
            out.append(rec)
    return out


def _equal(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def stats(records: Sequence[dict], metric: str) -> tuple[float, float, int]:
    """Mean, sample std (0 for one value) and count of `metric` over `records` (NaN if none)."""
    vals = np.array([r[metric] for r in records if _finite(r.get(metric))], dtype=float)
    if len(vals) == 0:
        return math.nan, math.nan, 0
    std = float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0
    return float(np.mean(vals)), std, len(vals)


def mean_of(records, metric: str, **where) -> float:
    return stats(select(records, **where), metric)[0]


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def arm_label(variant: str, noise_scale: float) -> str:
    """'full', or 'full@x4' for a run at noise scale 4."""
    return variant if noise_scale == 1.0 else f'{variant}@x{noise_scale:g}'


def delta_pct(new: float, ref: float) -> float:
    """Relative change of `new` against `ref` in %."""
    if not (_finite(new) and _finite(ref)) or ref == 0.0:
        return math.nan
    return 100.0 * (new - ref) / ref


# --------------------------------------------------------------------------- formatting


def num(x, digits: int = 2, scale: float = 1.0) -> str:
    """A number for a table; 'n/a' for missing or non-finite values."""
    if not _finite(x):
        return 'n/a'
    return f'{x * scale:.{digits}f}'


def pm(mean: float, std: float, n: int, digits: int = 2, scale: float = 1.0) -> str:
    """'mean ± std' (std over seeds; omitted for a single seed)."""
    if n == 0:
        return 'n/a'
    if n == 1:
        return num(mean, digits, scale)
    return f'{num(mean, digits, scale)} ± {num(std, digits, scale)}'


def signed(x, digits: int = 1) -> str:
    return 'n/a' if not _finite(x) else f'{x:+.{digits}f}'


def md_table(headers: Sequence[str], rows: Iterable[Sequence]) -> str:
    """A GitHub-flavoured markdown table; the first column left-aligned, the others right."""
    rows = [[str(c) for c in row] for row in rows]
    align = [':---'] + ['---:'] * (len(headers) - 1)
    lines = ['| ' + ' | '.join(headers) + ' |', '| ' + ' | '.join(align) + ' |']
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return '\n'.join(lines)


def write_csv(records: Sequence[dict], path: Path) -> Path:
    """All records, one row each; keys starting with '_' (series, tracebacks) are left out."""
    keys: list[str] = []
    for rec in records:
        keys += [k for k in rec if not k.startswith('_') and k not in keys]
    with open(path, 'w', newline='') as fh:
        writer = csv.DictWriter(fh, fieldnames=keys, extrasaction='ignore')
        writer.writeheader()
        for rec in records:
            writer.writerow({k: rec.get(k, '') for k in keys})
    return path


# --------------------------------------------------------------------------- ablation


def ablation_tables(records: Sequence[dict], arms: Sequence[tuple[str, float]],
                    conditions: Sequence[str] = CONDITIONS, unavailable: dict | None = None
                    ) -> str:
    """Table 6 side by side with ours, and all metrics per condition and arm (markdown).

    `arms` are (variant label, noise scale); `unavailable` maps a variant label to the reason
    it was not run (its cells read 'n/a').
    """
    unavailable = unavailable or {}
    head = ['Condition', 'row', *TABLE6_ARMS]
    rows = []
    for cond in conditions:
        label = CONDITION_LABELS.get(cond, cond)
        paper = PAPER_TABLE6.get(cond, {})
        rows.append([label, 'paper Table 6', *(num(paper.get(c)) for c in TABLE6_ARMS)])
        for metric, name in (('rmse', 'ours RMSE'), ('ss_rmse', 'ours ss-RMSE')):
            cells = []
            for variant, scale in TABLE6_ARMS.values():
                recs = select(records, scenario=cond, variant=variant, noise_scale=scale)
                cells.append('n/a' if variant in unavailable
                             else pm(*stats(recs, metric), scale=100.0))
            rows.append(['', name, *cells])
    parts = ['RMSE in cm, mean ± std over seeds. Table 6 columns read as: '
             + ', '.join(f'{c} = {arm_label(*a)}' for c, a in TABLE6_ARMS.items()) + '.',
             '', md_table(head, rows), '']

    head = ['Condition', 'variant', 'RMSE [cm]', 'ss-RMSE [cm]', 'max err [cm]',
            'u smooth [m/s²/step]', 'violations [%]', 'settle [s]', 'mean eta', 'n']
    rows = []
    for cond in conditions:
        for variant, scale in arms:
            recs = select(records, scenario=cond, variant=variant, noise_scale=scale)
            n = stats(recs, 'rmse')[2]
            total = len([r for r in records if r.get('scenario') == cond
                         and r.get('variant') == variant
                         and _equal(r.get('noise_scale'), scale)])
            rows.append([CONDITION_LABELS.get(cond, cond), arm_label(variant, scale),
                         pm(*stats(recs, 'rmse'), scale=100.0),
                         pm(*stats(recs, 'ss_rmse'), scale=100.0),
                         pm(*stats(recs, 'max_error'), scale=100.0),
                         pm(*stats(recs, 'u_smoothness'), digits=3),
                         pm(*stats(recs, 'violations'), digits=1, scale=100.0),
                         pm(*stats(recs, 'settle_time')),
                         num(stats(recs, 'eta_mean')[0]),
                         f'{n}/{total}' if total else 'n/a'])
    parts += ['All metrics (section 5.3), mean ± std over seeds; violations = share of control '
              'steps with a solver fallback, actuator saturation or tilt beyond the limit; '
              'settle = longest time after a UGV segment change until the error stays '
              'within 5 cm.', '', md_table(head, rows)]
    for label, reason in unavailable.items():
        parts += ['', f'- {label}: n/a ({reason})']
    return '\n'.join(parts)


def cgs_table(records: Sequence[dict], scenarios: Sequence[str]) -> str:
    """What CGS buys: full vs no_aw (fixed eta) per scenario; delta = (full - no_aw) / no_aw."""
    head = ['Scenario', 'RMSE full [cm]', 'RMSE no_aw [cm]', 'Δ RMSE [%]',
            'u smooth full', 'u smooth no_aw', 'Δ smooth [%]',
            'viol. full [%]', 'viol. no_aw [%]', 'Δ viol. [pp]']
    rows = []
    for sc in scenarios:
        f = {m: mean_of(records, m, scenario=sc, variant='full', noise_scale=1.0)
             for m in ('rmse', 'u_smoothness', 'violations')}
        a = {m: mean_of(records, m, scenario=sc, variant='no_aw', noise_scale=1.0)
             for m in ('rmse', 'u_smoothness', 'violations')}
        dviol = (100.0 * (f['violations'] - a['violations'])
                 if _finite(f['violations']) and _finite(a['violations']) else math.nan)
        rows.append([CONDITION_LABELS.get(sc, sc),
                     num(f['rmse'], scale=100.0), num(a['rmse'], scale=100.0),
                     signed(delta_pct(f['rmse'], a['rmse'])),
                     num(f['u_smoothness'], 3), num(a['u_smoothness'], 3),
                     signed(delta_pct(f['u_smoothness'], a['u_smoothness'])),
                     num(f['violations'], 1, 100.0), num(a['violations'], 1, 100.0),
                     signed(dviol)])
    return ('full = CGS (adaptive eta, eq. 3.7); no_aw = the same controller at the fixed eta '
            'of `scheduling.fixed_eta`. Means over seeds; negative Δ = CGS better.\n\n'
            + md_table(head, rows))


# --------------------------------------------------------------------------- cases


def cases_tables(records: Sequence[dict], variants: Sequence[str],
                 cases: Sequence[str] = CASES) -> str:
    """Peak error, settling, ss-RMSE per case and variant; then the 5.4.2 claims vs ours."""
    head = ['Case', 'variant', 'peak err [m]', 'settle [s]', 'peak after 1st step [m]',
            'settle after steps [s]', 'start-up peak [m]', 'ss-RMSE [m]', 'RMSE [m]',
            'violations [%]', 'n']
    rows = []
    for case in cases:
        for variant in variants:
            recs = select(records, scenario=case, variant=variant, noise_scale=1.0)
            rows.append([case, variant, pm(*stats(recs, 'max_error'), digits=3),
                         pm(*stats(recs, 'settle_time')),
                         pm(*stats(recs, 'max_error_steps'), digits=3),
                         pm(*stats(recs, 'settle_time_steps')),
                         pm(*stats(recs, 'max_error_startup'), digits=3),
                         pm(*stats(recs, 'ss_rmse'), digits=3),
                         pm(*stats(recs, 'rmse'), digits=3),
                         pm(*stats(recs, 'violations'), digits=1, scale=100.0),
                         stats(recs, 'rmse')[2]])
    parts = ['Mean ± std over seeds (noise scale 1). peak err and settle are over the whole run '
             '(the start at t = 0 counts as an event, so the controller\'s own start-up is in '
             'them); "after 1st step" / "after steps" start at the first UGV segment change '
             '(settle = longest time after a change until the error is back within 0.05 m for '
             'good, measured inside each segment, so never longer than the segment); '
             'start-up peak = before that change.', '', md_table(head, rows),
             '', '**Section 5.4.2 claims vs ours** (means over seeds):', '']
    head = ['Case', 'paper statement', 'variant', 'metric', 'paper', 'ours']
    rows = []
    for case, variant, metric, value, text in PAPER_CASES:
        if case not in cases:
            continue
        ours = mean_of(records, metric, scenario=case, variant=variant, noise_scale=1.0)
        paper = '3-4' if text.endswith('3-4 s') else num(value)
        rows.append([case, text, variant, f'{metric} [{METRIC_UNITS[metric]}]', paper,
                     num(ours, 3)])
    if 'case2_angular_velocity' in cases:
        c2 = 'case2_angular_velocity'
        ratio = (mean_of(records, 'rmse', scenario=c2, variant='mpc_only', noise_scale=1.0)
                 / mean_of(records, 'ss_rmse', scenario=c2, variant='full', noise_scale=1.0))
        rows.append([c2, 'baseline RMSE / CGS-MPC ss-RMSE ≈ 4.6', 'mpc_only / full', 'ratio',
                     '4.6', num(ratio)])
    if 'case3_angular_accel' in cases:
        c3 = 'case3_angular_accel'
        red = -delta_pct(mean_of(records, 'max_error_steps', scenario=c3, variant='full',
                                 noise_scale=1.0),
                         mean_of(records, 'max_error_steps', scenario=c3, variant='no_ukf',
                                 noise_scale=1.0))
        rows.append([c3, 'peak error reduced by 62%', 'full vs no_ukf', 'reduction [%]',
                     '62', num(red, 1)])
    parts += [md_table(head, rows), '',
              '"Uncompensated" is read as no_comp (and mpc_only); the "raw-differential '
              'scheme" of case 3 as no_ukf, whose alpha is the preprocessor\'s low-passed gyro '
              'derivative (not a raw difference).']
    return '\n'.join(parts)


# --------------------------------------------------------------------------- noise


def noise_table(records: Sequence[dict], scenarios: Sequence[str], variants: Sequence[str],
                scales: Sequence[float]) -> str:
    """RMSE [cm] at each noise scale and its rise [%] over scale 1, with Table 6 for full.

    Rises are relative to scale 1 when it is among `scales` (else the smallest scale). With
    scale 0 (noise-free) and 1 present, two columns more: the noise-driven part at x1,
    sqrt(RMSE_1^2 - RMSE_0^2), and the log-log slope of the noise-driven part
    sqrt(RMSE_s^2 - RMSE_0^2) over the positive scales (least squares on the seed means).
    """
    scales = tuple(scales)
    base = 1.0 if 1.0 in scales else scales[0]
    above = [s for s in scales if s > base]
    positive = [s for s in scales if s > 0.0]
    floor = 0.0 in scales and base == 1.0 and len(positive) >= 2
    head = ['Scenario', 'variant', *(f'RMSE x{s:g} [cm]' for s in scales),
            *(f'rise x{s:g} [%]' for s in above)]
    if floor:
        head += ['noise part x1 [cm]', 'slope of noise part']
    head.append('paper x1 → x4 [cm] (rise)')
    rows = []
    for sc in scenarios:
        for variant in variants:
            st = {s: stats(select(records, scenario=sc, variant=variant, noise_scale=s), 'rmse')
                  for s in scales}
            paper = ''
            if variant == 'full' and sc in PAPER_NOISE:
                a, b = PAPER_NOISE[sc]
                paper = f'{a:g} → {b:g} ({signed(delta_pct(b, a))}%)'
            row = [CONDITION_LABELS.get(sc, sc), variant,
                   *(pm(*st[s], scale=100.0) for s in scales),
                   *(signed(delta_pct(st[s][0], st[base][0])) for s in above)]
            if floor:
                part = {s: noise_part(st[s][0], st[0.0][0]) for s in positive}
                row += [num(part[1.0], scale=100.0), num(loglog_slope(positive, part), 2)]
            rows.append([*row, paper])
    text = ('Noise scale multiplies every sensor noise std of the scenario (UGV IMU, relative '
            'state); the controller\'s noise settings are not retuned. Same seeds at every '
            'scale.')
    if floor:
        text += (' Noise part: sqrt(RMSE_s² - RMSE_0²) of the seed means; slope: d log(noise '
                 'part) / d log(scale), least squares over the positive scales.')
    return text + '\n\n' + md_table(head, rows)


def noise_part(rmse: float, rmse_0: float) -> float:
    """sqrt(rmse^2 - rmse_0^2): the part of an RMSE above the noise-free floor (NaN if below)."""
    if not (_finite(rmse) and _finite(rmse_0)) or rmse < rmse_0:
        return math.nan
    return math.sqrt(rmse ** 2 - rmse_0 ** 2)


def loglog_slope(scales: Sequence[float], values: dict) -> float:
    """Least-squares slope of log(values[s]) over log(s) (positive, finite values only)."""
    pts = [(math.log(s), math.log(values[s])) for s in scales
           if s > 0.0 and _finite(values[s]) and values[s] > 0.0]
    if len(pts) < 2:
        return math.nan
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


# --------------------------------------------------------------------------- sweep


def sweep_grid(records: Sequence[dict], variant: str, metric: str = 'rmse', how: str = 'max'):
    """(v values, omega values, Z[omega, v]) of `metric` aggregated over r and alpha."""
    recs = select(records, variant=variant)
    vs = sorted({r['v'] for r in recs})
    ws = sorted({r['omega'] for r in recs})
    agg = {'max': np.max, 'mean': np.mean}[how]
    Z = np.full((len(ws), len(vs)), np.nan)
    for i, w in enumerate(ws):
        for j, v in enumerate(vs):
            vals = [r[metric] for r in recs if _equal(r['v'], v) and _equal(r['omega'], w)
                    and _finite(r.get(metric))]
            if vals:
                Z[i, j] = agg(vals)
    return np.array(vs), np.array(ws), Z


def sweep_summary(records: Sequence[dict], variant: str, threshold: float = 0.05,
                  metric: str = 'rmse') -> dict:
    """Share of sweep points with `metric` below `threshold`, its max and where it is."""
    recs = [r for r in select(records, variant=variant) if _finite(r.get(metric))]
    if not recs:
        return {'n': 0, 'fraction_below': math.nan, 'max': math.nan, 'argmax': None,
                'fraction_below_10cm': math.nan, 'median': math.nan}
    rmse = np.array([r[metric] for r in recs])
    worst = recs[int(np.argmax(rmse))]
    return {'n': len(recs), 'fraction_below': float(np.mean(rmse < threshold)),
            'fraction_below_10cm': float(np.mean(rmse < 0.10)), 'max': float(rmse.max()),
            'median': float(np.median(rmse)),
            'argmax': {k: worst[k] for k in ('v', 'omega', 'r', 'alpha')}}


def sweep_tables(records: Sequence[dict], variants: Sequence[str] = ('full', 'mpc_only')) -> str:
    """Envelope summary per variant and the (v, omega) grids of max and mean RMSE [cm]."""
    head = ['variant', 'metric', 'points', '< 5 cm [%]', '< 10 cm [%]', 'median [cm]',
            'max [cm]', 'worst point (v, omega, r, alpha)']
    rows = []
    for variant in variants:
        for metric in ('rmse', 'ss_rmse'):
            s = sweep_summary(records, variant, metric=metric)
            where = ('n/a' if s['argmax'] is None else
                     '({v:g}, {omega:g}, {r:g}, {alpha:g})'.format(**s['argmax']))
            rows.append([variant, SWEEP_METRICS[metric], s['n'],
                         num(s['fraction_below'], 1, 100.0),
                         num(s['fraction_below_10cm'], 1, 100.0), num(s['median'], 2, 100.0),
                         num(s['max'], 2, 100.0), where])
    parts = ['Paper 5.4.3: CGS-MPC below 10 cm over the whole envelope; error peak at '
             'omega > 0.8 rad/s with v ≈ 1.5 m/s; best at omega < 0.4 rad/s, v > 0.8 m/s. '
             'Shares are over all grid points (v, omega, r, alpha).', '',
             md_table(head, rows)]
    for variant in variants:
        for metric, how in (('rmse', 'max'), ('rmse', 'mean'), ('ss_rmse', 'max')):
            vs, ws, Z = sweep_grid(records, variant, metric=metric, how=how)
            if not len(vs):
                continue
            head = ['omega \\ v [m/s]', *(f'{v:g}' for v in vs)]
            rows = [[f'{w:g} rad/s', *(num(z, 1, 100.0) for z in Z[i])] for i, w in enumerate(ws)]
            parts += ['', f'**{variant}: {how} {SWEEP_METRICS[metric]} [cm] over r and alpha**',
                      '', md_table(head, rows)]
    return '\n'.join(parts)


SWEEP_METRICS = {'rmse': 'RMSE', 'ss_rmse': 'ss-RMSE'}
