"""Continuous gain scheduling (paper section 4.3, eqs. 3.2-3.3, 3.7-3.8, Table 4).

The scheduling index eta in [0, 1] grows with non-inertial intensity and estimate uncertainty
(eq. 3.7); every weight block moves from its Table 4 minimum (eta = 0) to its maximum (eta = 1).
Since the ratio Q/R falls as eta rises, strong dynamics give a gentler, smoother controller.
The weights (not eta) are low-pass filtered, as eq. (3.8) states.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def sigmoid(x: float) -> float:
    """Logistic function: smooth, monotone, Lipschitz (section 4.4)."""
    return float(0.5 * (1.0 + np.tanh(0.5 * x)))


def intensity(cfg: SchedulingConfig, est: PlatformEstimate, sigma_d: float) -> float:
    """Argument of the sigmoid in eq. (3.7).

    The apparent acceleration enters as its deviation from static gravity |a_app - g e3|:
    a_app itself is ~g at rest, which is not non-inertial intensity.
    """
    return (cfg.kappa_omega * np.linalg.norm(est.omega_G)
            + cfg.kappa_alpha * np.linalg.norm(est.alpha_G)
            + cfg.kappa_a * np.linalg.norm(est.a_app_G - GRAVITY * E3)
            + cfg.kappa_p * float(np.trace(est.P))
            + cfg.kappa_d * sigma_d
            - cfg.eta_offset)


class GainScheduler:
    """Eta (eq. 3.7), interpolated Table 4 weights, their low-pass (eq. 3.8), beta_comp.

    With `adaptive=False` (variants no_aw, mpc_only) eta is fixed at cfg.fixed_eta.
    """

    def __init__(self, cfg: SchedulingConfig, adaptive: bool = True):
        self.cfg = cfg
        self.adaptive = adaptive
        self._blocks = {name: (np.array(getattr(cfg, name).min), np.array(getattr(cfg, name).max))
                        for name in ('q_pos', 'q_vel', 'r', 's_pos', 's_vel')}
        self.weights: Weights | None = None

    def target(self, eta: float) -> dict[str, np.ndarray]:
        """Weights at eta; R is scaled by r_scale and interpolated as configured."""
        out = {}
        for name, (lo, hi) in self._blocks.items():
            if name == 'r':
                lo, hi = lo * self.cfg.r_scale, hi * self.cfg.r_scale
                if self.cfg.r_interp == 'geometric':
                    out[name] = lo * (hi / lo) ** eta
                    continue
            out[name] = lo + eta * (hi - lo)
        return out

    def update(self, est: PlatformEstimate, sigma_d: float = 0.0) -> Weights:
        """Advance one control step and return the filtered weights."""
        cfg = self.cfg
        eta = sigmoid(intensity(cfg, est, sigma_d)) if self.adaptive else cfg.fixed_eta
        target = self.target(eta)
        beta = cfg.beta_min + (1.0 - cfg.beta_min) * float(np.clip(est.confidence, 0.0, 1.0))
        if self.weights is None:
            blocks, eta_f = target, eta
        else:
            a = cfg.alpha_f
            old = self.weights
            blocks = {k: (1.0 - a) * getattr(old, k) + a * v for k, v in target.items()}
            eta_f = (1.0 - a) * old.eta + a * eta
        self.weights = Weights(eta=eta_f, beta_comp=beta, **blocks)
        return self.weights
