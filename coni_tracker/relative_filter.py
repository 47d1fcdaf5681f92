"""Kalman filter of the relative state [p_G_A, v_G_A] and a residual acceleration d_G.

It predicts with the MPC's own discretised model (eq. 3.1) and the thrust actually applied,
and corrects with the measured relative position and velocity. The residual d (random walk)
absorbs what the model lacks (drag, thrust lag, compensation errors) and is fed back into the
MPC's affine term, which makes the MPC offset-free. With adaptive_noise the measurement
noise R follows the noise level measured online (`NoiseMonitor`).
"""
from __future__ import annotations

import numpy as np

from coni_tracker.config import RelativeFilterConfig
from coni_tracker.linalg import solve_right_spd
from coni_tracker.noise_monitor import NoiseMonitor


class _MeasuredPvKalman:
    """The linear Kalman filter of x = [p, v, d] with p and v measured (H = [I 0]): predict
    x = F x + u, P = F P F' + Q; update on P's blocks, S = P_zz + R, K = P_xz S^-1 (a
    Cholesky solve), x += K (z - x_z), P -= K P_zx (symmetrised), with no products by H and no
    inverse. test/test_relative_filter.py checks it against filterpy's `KalmanFilter`."""

    def __init__(self, Q: np.ndarray, R: np.ndarray) -> None:
        self.x = np.zeros(9)
        self.P = np.eye(9)
        self.Q, self.R = Q, R

    def predict(self, F: np.ndarray, u: np.ndarray) -> None:
        self.x = F @ self.x + u
        self.P = F @ self.P @ F.T + self.Q

    def update(self, z) -> None:
        P = self.P
        S = P[:6, :6] + self.R
        K = solve_right_spd(P[:, :6], S)
        self.x = self.x + K @ (z - self.x[:6])
        P = P - K @ P[:6]
        self.P = 0.5 * (P + P.T)


class RelativeStateFilter:
    """x = [p (3), v (3), d (3)] in G; `predict(A, B, c, u)` then `update(p, v)`."""

    def __init__(self, cfg: RelativeFilterConfig):
        self.cfg = cfg
        q_d = cfg.q_dist ** 2 if cfg.disturbance else 0.0
        self.kf = _MeasuredPvKalman(
            Q=np.diag([cfg.q_pos ** 2] * 3 + [cfg.q_vel ** 2] * 3 + [q_d] * 3),
            R=np.diag([cfg.sigma_pos ** 2] * 3 + [cfg.sigma_vel ** 2] * 3))
        self._F = np.eye(9)
        self.initialized = False
        self.pos_noise = NoiseMonitor(cfg.sigma_pos, cfg.noise_tau_s)
        self.vel_noise = NoiseMonitor(cfg.sigma_vel, cfg.noise_tau_s)
        self._n = 0

    def reset(self, p_G_A, v_G_A) -> None:
        """Start from a measurement with its own covariance and d = 0."""
        self.kf.x = np.concatenate([p_G_A, v_G_A, np.zeros(3)])
        d_var = (0.5 ** 2) if self.cfg.disturbance else 0.0
        self.kf.P = np.diag(np.concatenate([np.diag(self.kf.R), [d_var] * 3]))
        self.initialized = True

    def predict(self, A: np.ndarray, B: np.ndarray, c: np.ndarray, u_G: np.ndarray) -> None:
        """x <- A [p, v] + B (u + d) + c for one model step."""
        F = self._F
        F[:6, :6] = A
        F[:6, 6:] = B if self.cfg.disturbance else 0.0
        u = np.zeros(9)
        u[:6] = B @ u_G + c
        self.kf.predict(F, u)

    def update(self, t: float, p_G_A, v_G_A) -> None:
        """Correct with a measurement taken at time t."""
        cfg = self.cfg
        if cfg.adaptive_noise:
            self.pos_noise.update(t, p_G_A)
            self.vel_noise.update(t, v_G_A)
            self._n += 1
            if self._n % 10 == 0:
                s_p = self.pos_noise.scale(cfg.sigma_pos)
                s_v = self.vel_noise.scale(cfg.sigma_vel)
                self.kf.R = np.diag([s_p * cfg.sigma_pos ** 2] * 3 + [s_v * cfg.sigma_vel ** 2] * 3)
        self.kf.update(np.concatenate([p_G_A, v_G_A]))
        d = self.kf.x[6:]                          # |d| <= d_max (np.clip, less overhead)
        np.minimum(np.maximum(d, -self.cfg.d_max, out=d), self.cfg.d_max, out=d)

    def noise_excess(self) -> float:
        """How far the measured noise exceeds the configured one: max std ratio - 1 (>= 0)."""
        cfg = self.cfg
        ratio = max(self.pos_noise.sigma / cfg.sigma_pos, self.vel_noise.sigma / cfg.sigma_vel)
        return max(ratio - 1.0, 0.0)

    @property
    def x(self) -> np.ndarray:
        """Filtered [p, v]."""
        return self.kf.x[:6].copy()

    @property
    def d(self) -> np.ndarray:
        """Residual acceleration estimate in G [m/s^2]."""
        return self.kf.x[6:].copy() if self.cfg.disturbance else np.zeros(3)
