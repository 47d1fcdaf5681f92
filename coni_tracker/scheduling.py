"""Continuous gain scheduling (paper section 4.3, eqs. 3.2-3.3, 3.7-3.8, Table 4).

The scheduling index eta in [0, 1] grows with non-inertial intensity and estimate uncertainty
(eq. 3.7); every weight block moves from its Table 4 minimum (eta = 0) to its maximum (eta = 1).
Since the ratio Q/R falls as eta rises, strong dynamics give a gentler, smoother controller.

Eq. (3.8) low-pass filters Q, R and S. We filter eta itself and evaluate the weights at the
filtered eta: for the weights affine in eta (Q, S) this is exactly eq. (3.8), and it keeps R,
interpolated geometrically (it spans 100x), on its curve. It also lets the terminal
weight, the DARE solution at the nominal point, come from a table over eta computed once.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from coni_tracker.config import SchedulingConfig
from coni_tracker.frames import E3, GRAVITY
from coni_tracker.types import PlatformEstimate


@dataclass(frozen=True)
class Weights:
    """Diagonals of the MPC weights (each shape (3,)) and the schedule that produced them."""
    q_pos: np.ndarray
    q_vel: np.ndarray
    r: np.ndarray
    s_pos: np.ndarray
    s_vel: np.ndarray
    eta: float
    beta_comp: float
    terminal: np.ndarray
    """Terminal weight P (6,6) over [p, v]."""


def sigmoid(x: float) -> float:
    """Logistic function: smooth, monotone, Lipschitz (section 4.4)."""
    return 0.5 * (1.0 + math.tanh(0.5 * float(x)))


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def intensity(cfg: SchedulingConfig, est: PlatformEstimate, sigma_d: float,
              activity: float = 0.0) -> float:
    """Argument of the sigmoid in eq. (3.7), plus a constraint-activity term.

    The apparent acceleration enters as its deviation from static gravity |a_app - g e3|:
    a_app itself is ~g at rest, which is not non-inertial intensity. The paper leaves sigma_d
    undefined; we read it as measurement noise above nominal. `activity` (our addition) is the
    recent fraction of clipped setpoints: saturation raises eta and softens the controller.
    """
    return (cfg.kappa_omega * _norm(est.omega_G)
            + cfg.kappa_alpha * _norm(est.alpha_G)
            + cfg.kappa_a * _norm(est.a_app_G - GRAVITY * E3)
            + cfg.kappa_p * float(est.P.trace())
            + cfg.kappa_d * sigma_d
            + cfg.kappa_s * activity
            - cfg.eta_offset)


def lqr_terminal(q_pos, q_vel, r, dt: float) -> np.ndarray:
    """Discrete LQR cost-to-go (scipy DARE) at the nominal point: a double integrator per axis.

    Returns P (6,6) over [p, v] for diagonal weights q_pos, q_vel, r (each (3,)).
    """
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[dt * dt / 2.0], [dt]])
    P = np.zeros((6, 6))
    for i in range(3):
        Pi = solve_discrete_are(A, B, np.diag([q_pos[i], q_vel[i]]), np.array([[r[i]]]))
        P[np.ix_([i, i + 3], [i, i + 3])] = Pi
    return P


@functools.lru_cache(maxsize=16)
def _dare_table(cfg: SchedulingConfig, dt: float) -> np.ndarray:
    """DARE terminal weights at the `GainScheduler.ETA_GRID` points (303 scipy DARE solves,
    ~0.7 s: computed once per process and schedule, then shared; read-only)."""
    scheduler = GainScheduler(cfg, terminal='table')
    table = np.array([lqr_terminal(w['q_pos'], w['q_vel'], w['r'], dt)
                      for w in map(scheduler.target, GainScheduler.ETA_GRID)])
    table.flags.writeable = False
    return table


class GainScheduler:
    """Eta (eq. 3.7), its low-pass (eq. 3.8), the Table 4 weights at it, beta_comp.

    With `adaptive=False` (variants no_aw, mpc_only) eta is fixed at cfg.fixed_eta. The
    terminal weight is the DARE solution (`terminal='dare'`, interpolated in a table over eta
    with 101 points) or Table 4's S (`terminal='table'`).
    """

    ETA_GRID = np.linspace(0.0, 1.0, 101)
    BLOCKS = ('q_pos', 'q_vel', 'r', 's_pos', 's_vel')

    def __init__(self, cfg: SchedulingConfig, adaptive: bool = True, dt: float = 0.01,
                 terminal: str = 'dare'):
        self.cfg = cfg
        self.adaptive = adaptive
        lo, hi = (np.array([getattr(getattr(cfg, name), end) for name in self.BLOCKS])
                  for end in ('min', 'max'))
        lo[2], hi[2] = lo[2] * cfg.r_scale, hi[2] * cfg.r_scale    # R's row (BLOCKS order)
        self._lo, self._span = lo, hi - lo
        self._r_ratio = hi[2] / lo[2]          # R spans 100x: interpolated geometrically
        self._terminal_table = _dare_table(cfg, float(dt)) if terminal == 'dare' else None
        self.eta: float | None = None
        self.weights: Weights | None = None

    def target(self, eta: float) -> dict[str, np.ndarray]:
        """Weights at eta: linear between min and max; R scaled by r_scale and geometric
        (R_min (R_max / R_min)^eta)."""
        rows = self._lo + eta * self._span
        rows[2] = self._lo[2] * self._r_ratio ** eta
        return dict(zip(self.BLOCKS, rows, strict=True))

    def terminal(self, eta: float, blocks: dict[str, np.ndarray]) -> np.ndarray:
        if self._terminal_table is None:
            return np.diag(np.concatenate([blocks['s_pos'], blocks['s_vel']]))
        x = eta * (len(self.ETA_GRID) - 1)
        i = min(int(x), len(self.ETA_GRID) - 2)
        f = x - i
        return (1.0 - f) * self._terminal_table[i] + f * self._terminal_table[i + 1]

    def next(self, est: PlatformEstimate, sigma_d: float = 0.0,
             activity: float = 0.0) -> Weights:
        """The weights of the next control step (eta filtered once more), without advancing:
        `commit` them when the step uses them."""
        cfg = self.cfg
        eta = (sigmoid(intensity(cfg, est, sigma_d, activity)) if self.adaptive
               else cfg.fixed_eta)
        eta = eta if self.eta is None else (1.0 - cfg.alpha_f) * self.eta + cfg.alpha_f * eta
        blocks = self.target(eta)
        beta = cfg.beta_min + (1.0 - cfg.beta_min) * min(max(float(est.confidence), 0.0), 1.0)
        return Weights(eta=eta, beta_comp=beta, terminal=self.terminal(eta, blocks), **blocks)

    def commit(self, weights: Weights) -> None:
        """Advance one control step to `weights` (from `next`)."""
        self.eta, self.weights = weights.eta, weights

    def update(self, est: PlatformEstimate, sigma_d: float = 0.0,
               activity: float = 0.0) -> Weights:
        """Advance one control step and return the weights at the filtered eta."""
        self.commit(self.next(est, sigma_d, activity))
        return self.weights
