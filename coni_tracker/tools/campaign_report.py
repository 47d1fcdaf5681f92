"""The figures, table and report of a campaign (`coni-tracker-campaign`)."""
from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from sim_bridge.scenario_sampler import factors

_COLUMNS = ('case', 'variant', 'noise', 'rmse', 'ss_rmse', 'max_error', 'violations',
            'u_smoothness', 'seconds', 'worker')


def _groups(records: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    """{variant: {noise label: RMSEs}}."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        out[r['variant']][f'{r["noise"]:g}'].append(r['rmse'])
    return {v: {s: np.asarray(x) for s, x in by.items()} for v, by in out.items()}


def summary(records: list[dict]) -> dict:
    """{variant: {noise: {p50, p95, max}}}: RMSE [m] over the cases."""
    return {v: {s: {'p50': float(np.percentile(x, 50)), 'p95': float(np.percentile(x, 95)),
                    'max': float(x.max())} for s, x in by.items()}
            for v, by in _groups(records).items()}


def case_factors(cases: dict[str, dict]) -> dict[str, dict]:
    """{case: its sampled factors}, computed once per case for the table and the report."""
    return {name: factors(case) for name, case in cases.items()}


def write_table(path: Path, records: list[dict], facs: dict[str, dict]) -> None:
    names = list(next(iter(facs.values()))) if facs else []
    with path.open('w', newline='') as f:
        w = csv.writer(f)
        w.writerow([*_COLUMNS, *names])
        for r in records:
            w.writerow([r[c] for c in _COLUMNS] + [facs[r['case']][n] for n in names])


def _better(records: list[dict], a: str, b: str) -> dict[str, tuple[int, int]]:
    """{noise: (cases where a's RMSE < b's, cases with both)}."""
    by = defaultdict(dict)
    for r in records:
        by[(r['case'], f'{r["noise"]:g}')][r['variant']] = r['rmse']
    out = defaultdict(lambda: [0, 0])
    for (_, s), rmse in by.items():
        if a in rmse and b in rmse:
            out[s][0] += rmse[a] < rmse[b]
            out[s][1] += 1
    return {s: tuple(n) for s, n in out.items()}


def _plots(out: Path, records: list[dict], facs: dict[str, dict]) -> list[str]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    groups = _groups(records)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for v, by in groups.items():
        for s, x in sorted(by.items(), key=lambda kv: float(kv[0])):
            xs = np.sort(x) * 100
            ax.step(xs, np.arange(1, len(xs) + 1) / len(xs), where='post', label=f'{v} x{s}')
    ax.set_xlabel('RMSE [cm]')
    ax.set_ylabel('fraction of cases')
    ax.set_xscale('log')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    ax.set_title('RMSE per variant and noise level')
    fig.tight_layout()
    fig.savefig(out / 'rmse_cdf.png', dpi=110)
    plt.close(fig)
    names = list(next(iter(facs.values())))
    cols = 3
    fig, axes = plt.subplots((len(names) + cols - 1) // cols, cols, figsize=(11, 9),
                             squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        for v, by in groups.items():
            for s in sorted(by, key=float):
                sel = [r for r in records if r['variant'] == v and f'{r["noise"]:g}' == s]
                ax.scatter([facs[r['case']][name] for r in sel],
                           [r['rmse'] * 100 for r in sel], s=8, alpha=0.6, label=f'{v} x{s}')
        ax.set_xlabel(name)
        ax.set_ylabel('RMSE [cm]')
        ax.set_yscale('log')
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(names):]:
        ax.axis('off')
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / 'rmse_factors.png', dpi=100)
    plt.close(fig)
    return ['rmse_cdf.png', 'rmse_factors.png']


def write_report(out: Path, records: list[dict], cases: dict[str, dict],
                 facs: dict[str, dict], worst: int) -> None:
    lines = ['# Campaign report', '',
             f'{len(cases)} random cases, {len(records)} runs. RMSE over each whole run.', '',
             '| variant | noise | runs | p50 [cm] | p95 [cm] | max [cm] |',
             '|---|---:|---:|---:|---:|---:|']
    groups = _groups(records)
    for v, by in summary(records).items():
        for s, q in sorted(by.items(), key=lambda kv: float(kv[0])):
            lines.append(f'| {v} | x{s} | {len(groups[v][s])} | {100 * q["p50"]:.2f} | '
                         f'{100 * q["p95"]:.2f} | {100 * q["max"]:.2f} |')
    variants = list(groups)
    for a in variants:
        for b in variants:
            if a != b and a == 'full':
                for s, (n, total) in sorted(_better(records, a, b).items()):
                    lines.append(f'\n{a} better than {b} at x{s}: {n} of {total} cases '
                                 f'({100 * n / total:.0f} %).')
    if records:
        lines += ['', *(f'![{p}]({p})' for p in _plots(out, records, facs))]
    (out / 'worst').mkdir(exist_ok=True)
    lines += ['', '## Worst cases', '',
              '| case | variant | noise | RMSE [cm] | max [cm] | replay |',
              '|---|---|---:|---:|---:|---|']
    for v in variants:
        for r in sorted((r for r in records if r['variant'] == v), key=lambda r: -r['rmse'])[
                :worst]:
            path = out / 'worst' / f'{r["case"]}.yaml'
            path.write_text(yaml.safe_dump(cases[r['case']], sort_keys=False))
            lines.append(f'| {r["case"]} | {v} | x{r["noise"]:g} | {100 * r["rmse"]:.2f} | '
                         f'{100 * r["max_error"]:.2f} | `coni-tracker-eval worst/{r["case"]}.yaml '
                         f'--variant {v} --noise-scale {r["noise"]:g}` |')
    (out / 'report.md').write_text('\n'.join(lines) + '\n')
