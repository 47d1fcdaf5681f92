"""coni-tracker-campaign: a Monte-Carlo campaign of closed-loop runs on Dask distributed.

    coni-tracker-campaign --cases 200 --seed 1 --noise 1,4 --variants full,mpc_only --out out/mc
    coni-tracker-campaign ... --workers 2                      (a LocalCluster of 2 processes)
    coni-tracker-campaign ... --scheduler tcp://HOST:8786      (an existing Dask cluster)

Draws `--cases` random scenarios (`sim_bridge.scenario_sampler`; the same --seed gives the same
cases) and runs each with every variant at every noise level (`noise.scale`), one closed-loop
simulation per run (`sim_bridge.closed_loop`, as `coni-tracker-eval`). Writes under --out:

    cases/<case>.yaml     every case: `coni-tracker-eval OUT/cases/<case>.yaml --variant V
                          --noise-scale S` replays a run exactly
    runs/<key>.json       one result per run, keyed by a hash of the case, the variant, the noise
                          level and the controller config: a second identical call reuses them
                          and runs nothing new (a campaign stopped half-way resumes)
    results.csv           one row per run: metrics and the case's sampled factors
    report.md, *.png      RMSE CDF per variant and noise level, RMSE against the factors, the
                          worst cases (also written as worst/<case>.yaml)

The last stdout line is JSON: cases (runs: scenarios x variants x noise levels), ran, reused,
failed, workers (the Dask workers that ran them), wall_s and summary {variant: {noise: {p50,
p95, max}}} (RMSE in metres). Exit code 1 when a run failed, 2 on bad arguments.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from coni_tracker.config import VARIANTS, load_controller_config
from coni_tracker.params import ConfigError, replace, to_dict
from coni_tracker.tools.progress import progress_bar

METRICS = ('rmse', 'ss_rmse', 'max_error', 'violations', 'u_smoothness')


def run_one(case: dict, variant: str, noise: float, config: str | None = None) -> dict:
    """One closed-loop run of `case` (a scenario mapping) with `variant` at noise scale
    `noise`: the metrics, the worker's address and the wall seconds (on a Dask worker)."""
    from coni_tracker.runtime import limit_blas_threads
    from sim_bridge.closed_loop import run_closed_loop
    from sim_bridge.scenario import from_mapping
    limit_blas_threads()
    wall0 = time.monotonic()
    scenario = replace(from_mapping(case), **{'noise.scale': noise})
    cfg = replace(load_controller_config(config), variant=variant)
    metrics = run_closed_loop(scenario, cfg).metrics
    try:
        from distributed import get_worker
        worker = get_worker().address
    except (ImportError, ValueError):
        worker = 'local'
    return {**{k: float(metrics[k]) for k in METRICS}, 'worker': worker,
            'seconds': time.monotonic() - wall0}


def run_key(case: dict, variant: str, noise: float, config: dict) -> str:
    text = json.dumps([case, variant, float(noise), config], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _list(kind):
    def parse(text: str):
        try:
            items = [kind(x) for x in text.split(',') if x.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r}: not a comma-separated list') from None
        if not items:
            raise argparse.ArgumentTypeError('an empty list')
        return items
    return parse


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'{value}: must be >= 1')
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='coni-tracker-campaign',
                                description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='\n'.join(__doc__.splitlines()[2:]))
    p.add_argument('--cases', type=_positive_int, required=True, help='random scenarios')
    p.add_argument('--seed', type=int, default=0, help='seed of the case generator (default 0)')
    p.add_argument('--noise', type=_list(float), default=[1.0],
                   help='noise levels (noise.scale), comma-separated (default 1)')
    p.add_argument('--variants', type=_list(str), default=['full'],
                   help=f'controller variants, comma-separated (of {", ".join(VARIANTS)}; '
                        'default full)')
    p.add_argument('--duration', type=float, default=20.0, help='seconds per case (default 20)')
    p.add_argument('--config', type=Path, default=None,
                   help='controller config YAML (default: the shipped one)')
    cluster = p.add_mutually_exclusive_group()
    cluster.add_argument('--workers', type=_positive_int, default=None,
                         help='worker processes of a local cluster (default: one per core)')
    cluster.add_argument('--scheduler', default=None, metavar='ADDRESS',
                         help='address of a running Dask scheduler, e.g. tcp://host:8786')
    p.add_argument('--out', type=Path, required=True, help='output directory')
    p.add_argument('--worst', type=_positive_int, default=5,
                   help='worst cases per variant in the report (default 5)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def check_args(args) -> None:
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        raise ConfigError(f'--variants: unknown {", ".join(unknown)} (known: '
                          f'{", ".join(VARIANTS)})')
    if any(not 0.0 <= s <= 100.0 for s in args.noise):
        raise ConfigError('--noise: each level must be in [0, 100]')
    if not 0.1 <= args.duration <= 3600.0:
        raise ConfigError('--duration: must be in [0.1, 3600] s')
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f'--out {args.out}: exists and is not a directory')


def make_cases(n: int, seed: int, duration: float) -> dict[str, dict]:
    """{case id: scenario mapping}: case i of seed s is the same whatever n (each validated as
    a scenario file: `sample_case` builds its scenario)."""
    from sim_bridge.scenario_sampler import sample_case
    names = [f's{seed}_c{i:05d}' for i in range(n)]
    return {name: sample_case(np.random.default_rng([seed, i]), duration, name)
            for i, name in enumerate(names)}


def _client(args):
    from distributed import Client, LocalCluster
    if args.scheduler:
        return Client(args.scheduler, timeout=30), None
    import os
    n = args.workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_args(args)
        config = to_dict(load_controller_config(args.config))
    except ConfigError as exc:
        print(f'coni-tracker-campaign: error: {exc}', file=sys.stderr)
        return 2
    wall0 = time.monotonic()
    out = args.out
    (out / 'cases').mkdir(parents=True, exist_ok=True)
    (out / 'runs').mkdir(exist_ok=True)
    cases = make_cases(args.cases, args.seed, args.duration)
    for name, case in cases.items():
        (out / 'cases' / f'{name}.yaml').write_text(yaml.safe_dump(case, sort_keys=False))
    runs = [(name, v, s, run_key(case, v, s, config)) for name, case in cases.items()
            for v in args.variants for s in args.noise]
    records, todo = {}, []
    for name, v, s, key in runs:
        path = out / 'runs' / f'{key}.json'
        record = json.loads(path.read_text()) if path.exists() else None
        if record is not None and record.get('status') == 'ok':
            records[key] = record
        else:
            todo.append((name, v, s, key))
    reused, failed = len(records), 0
    workers: set[str] = set()
    if todo:
        client, cluster = _client(args)
        try:
            failed = _run(client, todo, cases, args, records, workers)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    from coni_tracker.tools.campaign_report import (
        case_factors,
        summary,
        write_report,
        write_table,
    )
    facs = case_factors(cases)
    ordered = [records[key] for *_, key in runs if key in records]
    write_table(out / 'results.csv', ordered, facs)
    write_report(out, ordered, cases, facs, args.worst)
    result = {'cases': len(runs), 'ran': len(todo) - failed, 'reused': reused,
              'failed': failed, 'workers': len(workers),
              'wall_s': round(time.monotonic() - wall0, 2), 'summary': summary(ordered)}
    print(json.dumps(result))
    return 1 if failed else 0


def _run(client, todo, cases, args, records, workers) -> int:
    from distributed import as_completed
    config = str(args.config) if args.config else None
    futures = {client.submit(run_one, cases[name], v, s, config, key=f'run-{key}', pure=False):
               (name, v, s, key) for name, v, s, key in todo}
    failed = 0
    with progress_bar(total=len(futures), desc='campaign', unit='run',
                      disable=args.quiet) as bar:
        for future in as_completed(futures):
            name, v, s, key = futures[future]
            record = {'key': key, 'case': name, 'variant': v, 'noise': s}
            try:
                record.update(future.result(), status='ok')
                workers.add(record['worker'])
                records[key] = record
            except Exception as exc:          # a run that raised: counted, kept, retried later
                record.update(status='failed', error=f'{type(exc).__name__}: {exc}')
                failed += 1
                print(f'coni-tracker-campaign: {name} [{v}, x{s:g}] failed: '
                      f'{record["error"]}', file=sys.stderr)
            (args.out / 'runs' / f'{key}.json').write_text(json.dumps(record))
            bar.update(1)
    return failed


if __name__ == '__main__':
    sys.exit(main())
