"""The figures of `coni-tracker-experiments` from the records of `report` (the ablation bars,
the cases' error over time, the sweep's heat map and surface), written as PNG (Agg)."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from coni_tracker.tools.report import (
    CASES,
    CONDITION_LABELS,
    CONDITIONS,
    PAPER_TABLE6,
    SWEEP_METRICS,
    TABLE6_ARMS,
    arm_label,
    select,
    stats,
    sweep_grid,
)


def plot_ablation(records: Sequence[dict], arms: Sequence[tuple[str, float]], path: Path,
                  conditions: Sequence[str] = CONDITIONS) -> Path:
    """Grouped bars of RMSE [cm] per condition and arm (error bars: std over seeds), with the
    paper's Table 6 values as black diamonds on the arms they map to."""
    fig, ax = plt.subplots(figsize=(11, 5))
    width = 0.8 / max(len(arms), 1)
    x = np.arange(len(conditions))
    paper_arm = {a: c for c, a in TABLE6_ARMS.items()}
    paper_label = 'paper Table 6'
    for i, (variant, scale) in enumerate(arms):
        m, s = zip(*[stats(select(records, scenario=c, variant=variant, noise_scale=scale),
                           'rmse')[:2] for c in conditions], strict=True)
        pos = x - 0.4 + (i + 0.5) * width
        ax.bar(pos, 100 * np.array(m), width, yerr=100 * np.nan_to_num(s),
               label=arm_label(variant, scale), capsize=2)
        column = paper_arm.get((variant, scale))
        if column:
            ax.plot(pos, [PAPER_TABLE6.get(c, {}).get(column, np.nan) for c in conditions],
                    'kD', ms=5, label=paper_label)
            paper_label = None
    ax.set_xticks(x, [CONDITION_LABELS.get(c, c) for c in conditions])
    ax.set_ylabel('RMSE [cm]')
    ax.set_title('Ablation: position RMSE per condition and configuration')
    ax.legend(ncol=3, fontsize=8)
    return _save(fig, path)


def plot_cases(series: dict, path: Path, cases: Sequence[str] = CASES,
               variants: Sequence[str] = ('full', 'mpc_only')) -> Path:
    """|e|(t) [m] per case for the given variants; `series[(case, variant)] = (t, err)`."""
    fig, axes = plt.subplots(len(cases), 1, figsize=(10, 2.8 * len(cases)), squeeze=False)
    for ax, case in zip(axes[:, 0], cases, strict=True):
        for variant in variants:
            if (case, variant) in series:
                t, err = series[(case, variant)]
                ax.plot(t, err, lw=1.0, label=variant)
        ax.axhline(0.05, color='grey', ls=':', label='0.05 m')
        ax.set_ylabel('|e| [m]')
        ax.set_title(case)
        ax.legend(loc='upper right')
    axes[-1, 0].set_xlabel('t [s]')
    return _save(fig, path)


def plot_sweep(records: Sequence[dict], out_dir: Path,
               variants: Sequence[str] = ('full', 'mpc_only'), how: str = 'max',
               metric: str = 'rmse') -> list[Path]:
    """sweep_heatmap.png and sweep_surface.png: `metric` [cm] over (v, omega), `how` over r
    and alpha (files get a suffix, e.g. sweep_heatmap_ss_rmse.png, for other metrics)."""
    grids = {v: sweep_grid(records, v, metric=metric, how=how) for v in variants}
    label = SWEEP_METRICS.get(metric, metric)
    suffix = '' if metric == 'rmse' else f'_{metric}'
    grids = {k: g for k, g in grids.items() if len(g[0]) and len(g[1])}
    if not grids:
        return []
    vmax = max(np.nanmax(g[2]) for g in grids.values()) * 100
    fig, axes = plt.subplots(1, len(grids), figsize=(6 * len(grids), 4.8), squeeze=False)
    for ax, (variant, (vs, ws, Z)) in zip(axes[0], grids.items(), strict=True):
        im = ax.imshow(Z * 100, origin='lower', aspect='auto', cmap='viridis', vmin=0,
                       vmax=vmax, extent=_extent(vs, ws))
        for i, w in enumerate(ws):
            for j, v in enumerate(vs):
                if np.isfinite(Z[i, j]):
                    ax.text(v, w, f'{Z[i, j] * 100:.1f}', ha='center', va='center',
                            color='k' if Z[i, j] * 100 > 0.6 * vmax else 'w', fontsize=7)
        if Z.shape[0] > 1 and Z.shape[1] > 1 and np.nanmin(Z) < 0.05 < np.nanmax(Z):
            ax.contour(vs, ws, Z * 100, levels=[5.0], colors='r', linewidths=1.2)
        ax.set_xlabel('v [m/s]')
        ax.set_ylabel('omega [rad/s]')
        ax.set_title(f'{variant}: {how} {label} over r, alpha [cm]')
        fig.colorbar(im, ax=ax)
    paths = [_save(fig, Path(out_dir) / f'sweep_heatmap{suffix}.png')]

    fig = plt.figure(figsize=(6 * len(grids), 5))
    for k, (variant, (vs, ws, Z)) in enumerate(grids.items()):
        ax = fig.add_subplot(1, len(grids), k + 1, projection='3d')
        V, W = np.meshgrid(vs, ws)
        if Z.shape[0] > 1 and Z.shape[1] > 1:
            ax.plot_surface(V, W, Z * 100, cmap='viridis', vmin=0, vmax=vmax, edgecolor='k',
                            linewidth=0.3)
        else:
            ax.scatter(V, W, Z * 100)
        ax.set_xlabel('v [m/s]')
        ax.set_ylabel('omega [rad/s]')
        ax.set_zlabel(f'{label} [cm]')
        ax.set_zlim(0, vmax)
        ax.set_title(f'{variant}: {how} {label} over r, alpha')
    paths.append(_save(fig, Path(out_dir) / f'sweep_surface{suffix}.png'))
    return paths


def _extent(vs, ws):
    def edges(a):
        step = (a[-1] - a[0]) / (len(a) - 1) if len(a) > 1 else 0.1
        return a[0] - step / 2, a[-1] + step / 2
    return (*edges(vs), *edges(ws))


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
