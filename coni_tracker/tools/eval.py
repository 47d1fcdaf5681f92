"""coni-tracker-eval: run one closed-loop scenario headless and print its metrics as JSON.

    coni-tracker-eval high_dynamic --variant no_aw --out out/hd
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from coni_tracker.config import VARIANTS, load_controller_config
from coni_tracker.params import ConfigError, replace, to_dict
from coni_tracker.runtime import limit_blas_threads
from coni_tracker.tools.progress import progress_bar


def parse_set(items: list[str]) -> dict:
    """--set key=value (value parsed as YAML) -> {dotted.key: value}."""
    import yaml
    out = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep:
            raise ConfigError(f'--set {item!r}: expected key=value')
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ConfigError(f'--set {item!r}: the value is not valid YAML') from None
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='coni-tracker-eval', description=__doc__.splitlines()[0])
    p.add_argument('scenario', help='scenario YAML, or the name of a shipped one')
    p.add_argument('--variant', choices=list(VARIANTS), default=None,
                   help='ablation configuration (paper Table 5); default: the config\'s (full)')
    p.add_argument('--seed', type=int, help='override the scenario seed')
    p.add_argument('--noise-scale', type=float, help='override noise.scale')
    p.add_argument('--uav', metavar='NAME',
                   help='a scenario of several UAVs (uavs:): evaluate UAV NAME alone')
    p.add_argument('--config', help='controller YAML (default: built-in defaults)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='controller override, e.g. --set mpc.horizon=40 (repeatable)')
    p.add_argument('--scenario-set', action='append', default=[], metavar='KEY=VALUE',
                   help='scenario override, e.g. --scenario-set noise.gyro=0.6 (repeatable)')
    p.add_argument('--out', type=Path, help='write metrics.json, series.npz and PNG plots here')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    limit_blas_threads()
    from sim_bridge.closed_loop import run_closed_loop
    from sim_bridge.scenario import load_scenario, one_uav
    try:
        overrides = parse_set(args.scenario_set)
        if args.seed is not None:
            overrides['seed'] = args.seed
        if args.noise_scale is not None:
            overrides['noise.scale'] = args.noise_scale
        scenario = load_scenario(args.scenario, overrides)
        if args.uav:
            scenario = one_uav(scenario, args.uav)
        elif scenario.uavs:
            raise ConfigError(f'scenario {scenario.name} flies {len(scenario.uavs)} UAVs ('
                              f'{", ".join(u.name for u in scenario.uavs)}): pick one with '
                              '--uav NAME (coni-tracker-demo flies them all)')
        cfg = load_controller_config(args.config, parse_set(args.set))
        if args.out is not None and args.out.exists() and not args.out.is_dir():
            raise ConfigError(f'--out {args.out}: exists and is not a directory')
        if args.variant:
            cfg = replace(cfg, variant=args.variant)
    except ConfigError as exc:
        print(f'coni-tracker-eval: error: {exc}', file=sys.stderr)
        return 2
    with progress_bar(total=100, desc=f'{scenario.name} [{cfg.variant}]', unit='%',
                      disable=args.quiet, leave=False) as bar:
        def progress(frac):
            bar.update(round(100 * frac) - bar.n)
        result = run_closed_loop(scenario, cfg, progress)
    if args.out:
        from coni_tracker.tools.plots import plot_run
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'metrics.json').write_text(json.dumps(result.metrics, indent=2))
        np.savez_compressed(args.out / 'series.npz',
                            **{k: v for k, v in result.series.items() if v.dtype != object})
        (args.out / 'config.json').write_text(json.dumps(
            {'controller': to_dict(cfg), 'scenario': to_dict(scenario)}, indent=2))
        plot_run(result.series, scenario.reference.position, args.out,
                 f'{scenario.name} [{cfg.variant}]')
    print(json.dumps(result.metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())
