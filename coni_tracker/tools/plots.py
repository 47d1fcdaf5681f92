"""PNG plots of one closed-loop run (matplotlib, headless)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_run(series: dict, p_ref, out_dir: Path, title: str = '') -> list[Path]:
    """error.png, trajectory.png, inputs.png, scheduling.png, estimation.png in out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = series['t']
    p = series['p_G_A']
    p_ref = np.asarray(p_ref)
    err = p - p_ref
    paths = []

    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(t, np.linalg.norm(err, axis=1) * 100, 'k', label='|e|')
    ax[0].axhline(5.0, color='grey', ls=':', label='5 cm')
    ax[0].set_ylabel('position error [cm]')
    ax[0].legend(loc='upper right')
    for i, name in enumerate('xyz'):
        ax[1].plot(t, err[:, i] * 100, label=f'e_{name}')
    ax[1].set_ylabel('error in G [cm]')
    ax[1].set_xlabel('t [s]')
    ax[1].legend(loc='upper right', ncol=3)
    ax[0].set_title(f'{title}: true relative position error')
    paths.append(_save(fig, out_dir / 'error.png'))

    fig = plt.figure(figsize=(7, 6))
    ax3 = fig.add_subplot(projection='3d')
    ax3.plot(p[:, 0], p[:, 1], p[:, 2], lw=0.8, label='UAV in G (truth)')
    ax3.scatter(*p_ref, color='r', s=30, label='reference')
    ax3.set_xlabel('x_G [m]')
    ax3.set_ylabel('y_G [m]')
    ax3.set_zlabel('z_G [m]')
    ax3.legend()
    ax3.set_title(f'{title}: relative trajectory')
    paths.append(_save(fig, out_dir / 'trajectory.png'))

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, name in enumerate('xyz'):
        ax[0].plot(t, series['u_G'][:, i], label=f'u_{name}')
    ax[0].set_ylabel('MPC u in G [m/s^2]')
    ax[0].legend(loc='upper right', ncol=3)
    ax[1].plot(t, series['thrust'], 'k')
    ax[1].set_ylabel('thrust [m/s^2]')
    for i, name in enumerate(('p', 'q', 'r')):
        ax[2].plot(t, series['rates'][:, i], label=name)
    ax[2].set_ylabel('body rates FLU [rad/s]')
    ax[2].set_xlabel('t [s]')
    ax[2].legend(loc='upper right', ncol=3)
    paths.append(_save(fig, out_dir / 'inputs.png'))

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(t, series['eta'], 'k', label='eta')
    ax[0].plot(t, series['beta'], 'b--', label='beta_comp')
    ax[0].set_ylim(-0.05, 1.05)
    ax[0].legend(loc='upper right')
    ax[1].plot(t, series['q_pos'][:, 0], label='Q_p,x')
    ax[1].set_ylabel('Q_p,x')
    ax1b = ax[1].twinx()
    ax1b.plot(t, series['r'][:, 0], 'r', label='R_x')
    ax1b.set_ylabel('R_x', color='r')
    ax[2].plot(t, series['tighten'], label='tightening [m/s^2]')
    ax[2].plot(t, np.linalg.norm(series['d_G'], axis=1), label='|d| [m/s^2]')
    ax[2].legend(loc='upper right')
    ax[2].set_xlabel('t [s]')
    paths.append(_save(fig, out_dir / 'scheduling.png'))

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for a, (truth, est, label) in zip(ax, (('omega_G', 'omega_est', 'omega_z [rad/s]'),
                                           ('alpha_G', 'alpha_est', 'alpha_z [rad/s^2]'),
                                           ('a_app_G', 'a_app_est', 'a_app_x [m/s^2]')),
                                      strict=True):
        i = 0 if truth == 'a_app_G' else 2
        a.plot(t, series[est][:, i], color='tab:orange', lw=0.8, label='estimate')
        a.plot(t, series[truth][:, i], 'k', lw=1.0, label='truth')
        a.set_ylabel(label)
        a.legend(loc='upper right')
    ax[-1].set_xlabel('t [s]')
    paths.append(_save(fig, out_dir / 'estimation.png'))
    return paths
