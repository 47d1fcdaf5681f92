"""coni-tracker-experiments: the paper's section 5 experiments, in parallel, with tables and plots.

    coni-tracker-experiments all --jobs 2 --out out/experiments
    coni-tracker-experiments cases --quick

Experiments (paper section 5):
  ablation  Table 5 variants (+ Table 6's "compensation only" / "adaptive weights only", as
            config overrides) x the three Table 6 conditions, full at noise x4 (MPC_Noisy),
            and full vs no_aw on the three cases ("what CGS buys")
  cases     the three cases of 5.2.2 x the five variants: peak error, settling, ss-RMSE (5.4.2)
  noise     full and mpc_only at noise x1, x2, x4 on the conditions and the cases
            (--noise-scales 0,0.5,1,2,4: other scales; 0 is noise-free and adds the
            noise-driven part sqrt(RMSE^2 - RMSE_0^2) and its log-log slope)
  sweep     5.2.3 / 5.4.3 envelope grid over v, omega, r, alpha for full and mpc_only
Each run is one job (scenario, variant, seed, noise scale) in a worker process; a job returns
its metrics only (and, for the few case plots, the error series). `all` runs every experiment
once and reuses runs shared between them.

One module for one tool: the experiments' plans, their jobs and the pages they write are
one command's flow (the tables are in `report`, the figures in `report_plots`).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coni_tracker.config import VARIANTS, ControllerConfig, load_controller_config
from coni_tracker.params import ConfigError, replace
from coni_tracker.runtime import limit_blas_threads
from coni_tracker.tools import report, report_plots
from coni_tracker.tools.progress import progress_bar
from coni_tracker.tools.report import CASES, CONDITIONS

EXPERIMENTS = ('ablation', 'cases', 'noise', 'sweep')
TABLE5 = tuple(VARIANTS)            # full, no_ukf, no_aw, no_comp, mpc_only
NOISE_SCALES = (1.0, 2.0, 4.0)
NOISY_SCALE = 4.0                   # Table 6 MPC_Noisy: "standard deviation increased 4 times"
PLOT_VARIANTS = ('full', 'mpc_only')
SWEEP_VARIANTS = ('full', 'mpc_only')
SWEEP_RANGES = {                    # section 5.4.3 (v, omega) and 5.2.3 (r, alpha)
    'v': (0.3, 2.1), 'omega': (0.1, 1.0), 'r': (0.5, 2.0), 'alpha': (0.0, 0.2)}

_ZERO_INTENSITY = {f'scheduling.{k}': 0.0
                   for k in ('kappa_omega', 'kappa_alpha', 'kappa_a', 'kappa_p', 'kappa_d')}
_NO_COMPENSATION = {f'scheduling.{k}': 0.0
                    for k in ('gamma_cori', 'gamma_cent', 'gamma_eul', 'gamma_app')}

EXTRA_VARIANTS = {
    # Table 6 columns that are not among Table 5's five: (base variant, overrides, meaning)
    'comp_only': ('no_ukf', 'zero_intensity',
                  'Table 6 MPC_Comp read as compensation only (UKF x, AW x, Comp ✓): no_ukf '
                  'with every eta gain kappa_* = 0 and eta_offset = -logit(fixed_eta), so that '
                  'eta = sigmoid(0 - eta_offset) = fixed_eta at every step, exactly as no_aw'),
    'aw_only': ('no_ukf', 'no_compensation',
                'Table 6 MPC_AW read as adaptive weights only (UKF x, AW ✓, Comp x): no_ukf '
                'with gamma_cori = gamma_cent = gamma_eul = gamma_app = 0, which leaves the '
                'static-gravity model of the no_comp variants'),
}
ABLATION_VARIANTS = (*TABLE5, *EXTRA_VARIANTS)


def variant_config(cfg: ControllerConfig, label: str) -> ControllerConfig:
    """The controller config of a Table 5 variant or of one of EXTRA_VARIANTS."""
    if label in VARIANTS:
        return replace(cfg, variant=label)
    if label not in EXTRA_VARIANTS:
        raise ConfigError(f'variant: {label!r} is not one of {list(ABLATION_VARIANTS)}')
    base, kind, _ = EXTRA_VARIANTS[label]
    if kind == 'zero_intensity':
        eta = cfg.scheduling.fixed_eta
        if not 0.0 < eta < 1.0:
            raise ConfigError(f'{label}: scheduling.fixed_eta {eta} must be inside (0, 1)')
        changes = {**_ZERO_INTENSITY, 'scheduling.eta_offset': -math.log(eta / (1.0 - eta))}
    else:
        changes = dict(_NO_COMPENSATION)
    return replace(cfg, variant=base, **changes)


# --------------------------------------------------------------------------- jobs


@dataclass(frozen=True)
class Job:
    """One closed-loop run; equal jobs (ignoring `series`) are the same run."""
    scenario: str                       # name of a shipped scenario
    variant: str                        # a Table 5 variant or an EXTRA_VARIANTS label
    seed: int = 0
    noise_scale: float = 1.0
    duration: float | None = None       # None: the scenario's own
    sweep: tuple[tuple[str, float], ...] = ()   # sweep_scenario(r=, v=, omega=, alpha=)
    series: bool = field(default=False, compare=False)  # also return t and |e|(t)

    def describe(self) -> dict:
        return {'scenario': self.scenario, 'variant': self.variant, 'seed': self.seed,
                'noise_scale': self.noise_scale, **dict(self.sweep)}


def build_scenario(job: Job):
    from sim_bridge.scenario import load_scenario, sweep_scenario
    overrides = {'seed': job.seed, 'noise.scale': job.noise_scale}
    if job.duration is not None:
        overrides['duration'] = job.duration
    scenario = load_scenario(job.scenario, overrides)
    return sweep_scenario(scenario, **dict(job.sweep)) if job.sweep else scenario


def flat_metrics(metrics: dict) -> dict:
    """Metrics of run_closed_loop as flat numbers (solve_ms -> solve_ms_median, _p99)."""
    out = {}
    for key, value in metrics.items():
        if key in ('scenario', 'variant', 'seed', 'noise_scale'):
            continue
        if isinstance(value, dict):
            out.update({f'{key}_{k}': v for k, v in value.items()})
        else:
            out[key] = value
    out['controller_variant'] = metrics.get('variant')
    return out


def after_first_step(scenario, series: dict) -> dict:
    """Metrics of the UGV's disturbances without the start-up transient.

    `settle_time` and `max_error` of run_closed_loop count the start of the run (t = 0) as an
    event: the controller's own start-up (filters converging) then dominates them. Here the
    window starts at the first UGV segment change after t = 0: `settle_time_steps` (longest
    time after a change until back within 0.05 m for good), `max_error_steps`, and
    `max_error_startup` before it. NaN when no change falls inside the run.
    """
    from coni_tracker.metrics import tracking_metrics
    from sim_bridge.closed_loop import event_times
    t = np.asarray(series['t'], dtype=float)
    err = np.linalg.norm(series['p_G_A'] - np.asarray(scenario.reference.position), axis=1)
    steps = [e for e in event_times(scenario) if t[0] < e < t[-1]]
    if not steps:
        return {'settle_time_steps': math.nan, 'max_error_steps': math.nan,
                'max_error_startup': float(np.max(err))}
    settle = tracking_metrics(t, series['p_G_A'], np.asarray(scenario.reference.position),
                              series['u_G'], series['violated'], series['compute_ms'],
                              events=steps)['settle_time']
    after = t >= steps[0]
    return {'settle_time_steps': settle, 'max_error_steps': float(np.max(err[after])),
            'max_error_startup': float(np.max(err[~after])) if np.any(~after) else math.nan}


def run_job(job: Job, cfg: ControllerConfig) -> dict:
    """Worker: one run -> its record (metrics, never the big arrays; see Job.series)."""
    from sim_bridge.closed_loop import run_closed_loop
    rec = {**job.describe(), 'duration': job.duration, 'error': ''}
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        scenario = build_scenario(job)
        result = run_closed_loop(scenario, variant_config(cfg, job.variant))
        rec['duration'] = scenario.duration
        rec.update(flat_metrics(result.metrics))
        rec.update(after_first_step(scenario, result.series))
        eta = np.asarray(result.series['eta'], dtype=float)
        rec['eta_mean'] = float(np.nanmean(eta)) if np.any(np.isfinite(eta)) else math.nan
        if job.series:
            err = np.linalg.norm(result.series['p_G_A'] - np.asarray(scenario.reference.position),
                                 axis=1)
            rec['_series'] = (result.series['t'].astype(np.float32), err.astype(np.float32))
    except Exception as exc:  # a failed run is recorded, the experiment goes on
        rec['error'] = f'{type(exc).__name__}: {exc}'
        rec['_traceback'] = traceback.format_exc()
    rec['wall_s'] = time.perf_counter() - t0
    rec['cpu_s'] = time.process_time() - cpu0
    return rec


def _init_worker() -> None:
    limit_blas_threads()


def run_jobs(jobs: list[Job], cfg: ControllerConfig, n_jobs: int, desc: str,
             quiet: bool = False) -> list[dict]:
    """Run `jobs` on `n_jobs` worker processes; records in the order of `jobs`."""
    if not jobs:
        return []
    done: dict[Job, dict] = {}
    failed = 0
    with ProcessPoolExecutor(max_workers=min(n_jobs, len(jobs)),
                             initializer=_init_worker) as pool, \
            progress_bar(total=len(jobs), desc=desc, unit='run', disable=quiet,
                         dynamic_ncols=True) as bar:
        futures = {pool.submit(run_job, job, cfg): job for job in jobs}
        try:
            for fut in as_completed(futures):
                job = futures[fut]
                try:
                    rec = fut.result()
                except Exception as exc:  # the worker died or its result did not come back
                    rec = {**job.describe(), 'duration': job.duration,
                           'error': f'{type(exc).__name__}: {exc}'}
                done[job] = rec
                failed += bool(rec.get('error'))
                bar.set_postfix(failed=failed, refresh=False)
                bar.update()
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [done[job] for job in jobs]


# --------------------------------------------------------------------------- plans


@dataclass(frozen=True)
class Plan:
    """What to run: seeds, durations (None: the scenario's) and the sweep grid sizes."""
    seeds: tuple[int, ...] = (0, 1, 2)
    duration: float | None = None
    sweep_duration: float = 6.0
    sweep_grid: tuple[int, int, int, int] = (5, 5, 5, 4)   # points in v, omega, r, alpha
    noise_scales: tuple[float, ...] = NOISE_SCALES        # of the noise experiment


def sweep_axes(grid) -> dict[str, np.ndarray]:
    """Evenly spaced values over SWEEP_RANGES (one point: the middle of the range)."""
    out = {}
    for (name, (lo, hi)), n in zip(SWEEP_RANGES.items(), grid, strict=True):
        values = np.linspace(lo, hi, n) if n > 1 else np.array([(lo + hi) / 2])
        out[name] = np.round(values, 4)
    return out


def ablation_jobs(plan: Plan) -> list[Job]:
    jobs = [Job(c, v, s, 1.0, plan.duration)
            for c in CONDITIONS for v in ABLATION_VARIANTS for s in plan.seeds]
    jobs += [Job(c, 'full', s, NOISY_SCALE, plan.duration) for c in CONDITIONS for s in plan.seeds]
    jobs += [Job(c, v, s, 1.0, plan.duration)
             for c in CASES for v in ('full', 'no_aw') for s in plan.seeds]
    return jobs


def cases_jobs(plan: Plan) -> list[Job]:
    return [Job(c, v, s, 1.0, plan.duration, series=(s == plan.seeds[0] and v in PLOT_VARIANTS))
            for c in CASES for v in TABLE5 for s in plan.seeds]


def noise_jobs(plan: Plan) -> list[Job]:
    return [Job(sc, v, s, k, plan.duration) for sc in (*CONDITIONS, *CASES)
            for v in ('full', 'mpc_only') for k in plan.noise_scales for s in plan.seeds]


def sweep_jobs(plan: Plan) -> list[Job]:
    axes = sweep_axes(plan.sweep_grid)
    jobs = []
    for variant in SWEEP_VARIANTS:
        for v in axes['v']:
            for w in axes['omega']:
                for r in axes['r']:
                    for a in axes['alpha']:
                        point = (('r', float(r)), ('v', float(v)), ('omega', float(w)),
                                 ('alpha', float(a)))
                        jobs.append(Job('sweep_base', variant, 0, 1.0, plan.sweep_duration,
                                        point))
    return jobs


PLANNERS = {'ablation': ablation_jobs, 'cases': cases_jobs, 'noise': noise_jobs,
            'sweep': sweep_jobs}


# --------------------------------------------------------------------------- outputs


TITLES = {
    'ablation': 'Ablation (paper 5.2.1, 5.4.1, Tables 5 and 6)',
    'cases': 'Typical operating conditions (paper 5.2.2, 5.4.2)',
    'noise': 'Noise robustness (paper 5.4.1, Table 6 MPC_Noisy)',
    'sweep': 'Performance boundary sweep (paper 5.2.3, 5.4.3)',
}


def ablation_notes() -> str:
    lines = ['Notes on reading the paper:',
             '- Table 6 column names do not match Table 5\'s five variants one-to-one. '
             'MPC_Base -> mpc_only, MPC_Full -> full, MPC_Noisy -> full at noise x4. '
             'MPC_Comp and MPC_AW are read as "compensation only" and "adaptive weights only", '
             'which are not among Table 5\'s five; both are expressible as config overrides:']
    lines += [f'  - {label}: {text}.' for label, (_, _, text) in EXTRA_VARIANTS.items()]
    lines += ['- Section 5.2.1 says the ablation runs under the high-dynamic profile only; '
              'Table 6 has three conditions, which is what we run.',
              '- The text of 5.4.1 quotes the extreme condition as 19.68 cm (MPC-Only) -> '
              '9.58 cm (CGS-MPC) "steady-state RMSE", a reduction of "over 30%"; Table 6 has '
              '20.68 / 10.58 cm for the same cells (about -49%). Whether Table 6 is RMSE or '
              'ss-RMSE is not stated: both of ours are shown.']
    return '\n'.join(lines)


def experiment_markdown(name: str, records: list[dict], series: dict, plan: Plan) -> str:
    if name == 'ablation':
        arms = [(v, 1.0) for v in ABLATION_VARIANTS] + [('full', NOISY_SCALE)]
        return '\n\n'.join([
            ablation_notes(),
            report.ablation_tables(records, arms),
            '### What CGS buys: full vs no_aw',
            report.cgs_table(records, (*CONDITIONS, *CASES)),
            '![ablation](ablation_rmse.png)'])
    if name == 'cases':
        return '\n\n'.join([report.cases_tables(records, TABLE5), '![cases](cases_error.png)'])
    if name == 'noise':
        return report.noise_table(records, (*CONDITIONS, *CASES), ('full', 'mpc_only'),
                                  plan.noise_scales)
    axes = sweep_axes(plan.sweep_grid)
    grid = ', '.join(f'{k} ∈ [{a.min():g}, {a.max():g}] ({len(a)} values)' if len(a) > 1
                     else f'{k} = {a[0]:g}' for k, a in axes.items())
    return '\n\n'.join([
        f'Grid: {grid}; {int(np.prod(plan.sweep_grid))} points per variant, '
        f'{plan.sweep_duration:g} s runs (sweep_base, seed 0). Ranges: 5.4.3 for v and omega '
        '(5.2.3 states v ∈ [0.2, 2.0], omega ∈ [0.1, 2.0]), 5.2.3 for r and alpha. '
        'The heat map and surface show the max (worst case) RMSE over r and alpha per '
        '(v, omega); the red contour is 5 cm. RMSE is over the whole run, so it includes the '
        'start-up transient (the UKF converging from its initial covariance); ss-RMSE (second '
        'half) does not: both are shown.',
        report.sweep_tables(records, SWEEP_VARIANTS),
        '![heat map](sweep_heatmap.png)\n\n![surface](sweep_surface.png)\n\n'
        '![ss heat map](sweep_heatmap_ss_rmse.png)\n\n![ss surface](sweep_surface_ss_rmse.png)'])


def write_outputs(name: str, records: list[dict], out: Path, plan: Plan, meta: str) -> str:
    """<name>.csv, <name>.md and the figures; returns the markdown."""
    report.write_csv(records, out / f'{name}.csv')
    series = {(r['scenario'], r['variant']): r['_series'] for r in records if '_series' in r}
    if name == 'ablation':
        arms = [(v, 1.0) for v in ABLATION_VARIANTS] + [('full', NOISY_SCALE)]
        report_plots.plot_ablation(records, arms, out / 'ablation_rmse.png')
    elif name == 'cases':
        report_plots.plot_cases(series, out / 'cases_error.png', CASES, PLOT_VARIANTS)
    elif name == 'sweep':
        for metric in ('rmse', 'ss_rmse'):
            report_plots.plot_sweep(records, out, SWEEP_VARIANTS, how='max', metric=metric)
    failed = [r for r in records if r.get('error')]
    text = f'## {TITLES[name]}\n\n{meta}\n\n' + experiment_markdown(name, records, series, plan)
    if failed:
        text += f'\n\n**Failed runs ({len(failed)}):**\n\n' + '\n'.join(
            f'- {_run_label(r)}: {r["error"]}' for r in failed[:MAX_LISTED])
        if len(failed) > MAX_LISTED:
            text += f'\n- ... and {len(failed) - MAX_LISTED} more (see {name}.csv)'
    (out / f'{name}.md').write_text(text + '\n')
    return text


MAX_LISTED = 20   # failed runs listed in the markdown and on stderr


def _run_label(rec: dict) -> str:
    label = f'{rec["scenario"]} {rec["variant"]} seed {rec["seed"]} x{rec["noise_scale"]:g}'
    if 'v' in rec:
        label += ' (v={v:g}, omega={omega:g}, r={r:g}, alpha={alpha:g})'.format(**rec)
    return label


def write_results(out: Path) -> Path:
    """results.md: every <experiment>.md present in `out`, in the usual order."""
    parts = ['# coni_tracker experiments vs the paper (section 5)', '',
             'Paper numbers are quoted beside ours in every table. Each section says how it '
             'was produced.']
    for name in EXPERIMENTS:
        path = out / f'{name}.md'
        if path.exists():
            parts += ['', path.read_text().rstrip()]
    path = out / 'results.md'
    path.write_text('\n'.join(parts) + '\n')
    return path


# --------------------------------------------------------------------------- CLI


def _grid(text: str) -> tuple[int, int, int, int]:
    try:
        values = tuple(int(x) for x in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: expected four integers NV,NW,NR,NA') from None
    if len(values) != 4 or min(values) < 1:
        raise argparse.ArgumentTypeError(f'{text!r}: expected four positive integers NV,NW,NR,NA')
    return values


def _scales(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: expected numbers S1,S2,...') from None
    if not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise argparse.ArgumentTypeError(f'{text!r}: noise scales must be finite and >= 0')
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f'{text!r}: repeated noise scale')
    return tuple(sorted(values))


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: expected an integer') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text!r}: must be at least 1')
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='coni-tracker-experiments', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('experiment', choices=[*EXPERIMENTS, 'all'])
    p.add_argument('--jobs', type=_positive_int, default=os.cpu_count() or 1,
                   help='worker processes (default: all cores, %(default)s)')
    p.add_argument('--out', type=Path, default=Path('out/experiments'),
                   help='output folder (default: %(default)s)')
    p.add_argument('--seeds', type=_positive_int, default=None,
                   help='seeds per configuration (default 3; 1 with --quick)')
    p.add_argument('--quick', action='store_true',
                   help='smoke test: 1 seed, 3 s runs, 2 s sweep runs on a 2x2x1x1 grid')
    p.add_argument('--duration', type=float, default=None,
                   help='run length [s] of the non-sweep runs (default: the scenario\'s, 20 s)')
    p.add_argument('--sweep-duration', type=float, default=None,
                   help='run length [s] of each sweep point (default 6)')
    p.add_argument('--sweep-grid', type=_grid, default=None, metavar='NV,NW,NR,NA',
                   help='sweep points in v, omega, r, alpha (default 5,5,5,4 = 500 per variant)')
    p.add_argument('--noise-scales', type=_scales, default=None, metavar='S1,S2,...',
                   help='noise scales of the noise experiment (default 1,2,4; rises are '
                        'relative to 1 when present; 0 = noise-free floor)')
    p.add_argument('--config', help='controller YAML (default: built-in defaults)')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    return p


def make_plan(args) -> Plan:
    quick = args.quick
    seeds = args.seeds or (1 if quick else 3)
    return Plan(seeds=tuple(range(seeds)),
                duration=args.duration if args.duration is not None else (3.0 if quick else None),
                sweep_duration=(args.sweep_duration if args.sweep_duration is not None
                                else (2.0 if quick else 6.0)),
                sweep_grid=args.sweep_grid or ((2, 2, 1, 1) if quick else (5, 5, 5, 4)),
                noise_scales=args.noise_scales or NOISE_SCALES)


def check_inputs(plan: Plan, names) -> None:
    """Fail early (ConfigError) on a missing scenario, an invalid duration or noise scale."""
    from sim_bridge.scenario import load_scenario
    scenarios = set()
    for name in names:
        scenarios |= {(j.scenario, j.duration, j.noise_scale) for j in PLANNERS[name](plan)}
    for scenario, duration, scale in sorted(scenarios, key=str):
        load_scenario(scenario, {'noise.scale': scale,
                                 **({} if duration is None else {'duration': duration})})


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    limit_blas_threads()
    names = list(EXPERIMENTS) if args.experiment == 'all' else [args.experiment]
    plan = make_plan(args)
    try:
        cfg = load_controller_config(args.config)
        for label in ABLATION_VARIANTS:
            variant_config(cfg, label)
        check_inputs(plan, names)
    except ConfigError as exc:
        print(f'coni-tracker-experiments: error: {exc}', file=sys.stderr)
        return 2
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    plans = {name: PLANNERS[name](plan) for name in names}
    # a run some experiment plots carries its series whichever experiment runs it first
    plotted = {j for jobs in plans.values() for j in jobs if j.series}
    done: dict[Job, dict] = {}
    summaries, failures = [], []
    try:
        for name, jobs in plans.items():
            todo = [dataclasses.replace(j, series=j in plotted)
                    for j in dict.fromkeys(jobs) if j not in done]
            t0 = time.perf_counter()
            for job, rec in zip(todo, run_jobs(todo, cfg, args.jobs, name, args.quiet),
                                strict=True):
                done[job] = rec
            wall = time.perf_counter() - t0
            cpu = sum(done[j].get('cpu_s', 0.0) for j in todo)
            records = [done[j] for j in jobs]
            bad = [r for r in records if r.get('error')]
            failures += [(name, done[j]) for j in todo if done[j].get('error')]
            reused = len(set(jobs)) - len(todo)
            seeds = 'seed 0' if name == 'sweep' else f'seeds {len(plan.seeds)}'
            meta = (f'_{len(records)} runs '
                    f'({len(bad)} failed), {seeds}, duration '
                    f'{_duration_label(plan, name)}; wall time {wall:.1f} s with --jobs '
                    f'{args.jobs} on {os.cpu_count()} cores, {cpu:.0f} s CPU in the runs'
                    + (f' ({reused} runs reused from earlier experiments)' if reused else '')
                    + '._')
            print(f'{name}: {len(todo)} runs in {wall:.1f} s wall with --jobs {args.jobs}, '
                  f'{cpu:.0f} s CPU ({len(bad)} failed)', file=sys.stderr)
            summaries.append(write_outputs(name, records, out, plan, meta))
    except KeyboardInterrupt:
        print('coni-tracker-experiments: interrupted', file=sys.stderr)
        return 130
    results = write_results(out)
    print('\n\n'.join(summaries))
    print(f'\nwrote {results} and the CSV/MD/PNG files beside it', file=sys.stderr)
    if failures:
        print(f'coni-tracker-experiments: {len(failures)} run(s) failed:', file=sys.stderr)
        for name, rec in failures[:MAX_LISTED]:
            print(f'  [{name}] {_run_label(rec)}: {rec["error"]}', file=sys.stderr)
        if len(failures) > MAX_LISTED:
            print(f'  ... and {len(failures) - MAX_LISTED} more (see the CSV files)',
                  file=sys.stderr)
        first = next((r['_traceback'] for _, r in failures if r.get('_traceback')), None)
        if first:
            print(f'first traceback:\n{first}', file=sys.stderr)
        return 1
    return 0


def _duration_label(plan: Plan, name: str) -> str:
    if name == 'sweep':
        return f'{plan.sweep_duration:g} s'
    return 'scenario default (20 s)' if plan.duration is None else f'{plan.duration:g} s'


if __name__ == '__main__':
    sys.exit(main())
