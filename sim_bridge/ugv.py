"""The UGV: a kinematic 6-DoF rigid body in W (ENU) with analytic motion.

Forward speed v(t) and heading psi(t) come from piecewise-constant forward acceleration and yaw
acceleration (v piecewise linear, psi piecewise quadratic); terrain gives roll
phi = A_r sin(2 pi f t) and pitch theta = A_p cos(2 pi f t). The attitude is
R_W_G = Rz(psi) Ry(theta) Rx(phi); the path is horizontal, v_W_G = v [cos psi, sin psi, 0]
(the terrain tilts the body, not the path). Everything except the position is closed form and
exact, including omega_G and alpha_G = d omega_G / dt (Z-Y-X Euler-rate kinematics and their
time derivative) and a_W_G; the position is Gauss-Legendre quadrature of the exact velocity,
split at segment boundaries, so it is exact to rounding. At a boundary the new segment's
accelerations apply (right-continuous a_W_G and alpha_G).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from coni_tracker.dynamics import apparent_acceleration
from coni_tracker.frames import rpy_to_quat, rpy_to_rot

_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)
_QUAD_MAX_STEP = 0.02  # s, sub-interval of the composite Gauss-Legendre rule


@dataclass(frozen=True)
class UgvTruth:
    """Exact UGV motion at time t (arrays broadcast over leading time dimensions).

    p_W_G, v_W_G, a_W_G: origin of G in W [m, m/s, m/s^2]; R_W_G, q_W_G: attitude (G -> W);
    omega_G, alpha_G: angular velocity and acceleration of G w.r.t. W, in G; a_app_G: eq. (1.7);
    rpy: [roll, pitch, yaw] of R_W_G; speed: forward speed v [m/s].
    """
    t: np.ndarray
    p_W_G: np.ndarray
    v_W_G: np.ndarray
    a_W_G: np.ndarray
    R_W_G: np.ndarray
    q_W_G: np.ndarray
    omega_G: np.ndarray
    alpha_G: np.ndarray
    a_app_G: np.ndarray
    rpy: np.ndarray
    speed: np.ndarray


def euler_rates_to_body(rpy, rpy_dot, rpy_ddot):
    """Z-Y-X Euler angles and their first two derivatives -> body omega and alpha = omega'.

    omega = [phi' - psi' s_theta,
             theta' c_phi + psi' s_phi c_theta,
            -theta' s_phi + psi' c_phi c_theta]  (body frame), and its exact time derivative.
    Inputs have shape (..., 3) ordered [roll, pitch, yaw]; returns two (..., 3) arrays.
    """
    phi, theta = rpy[..., 0], rpy[..., 1]
    dphi, dtheta, dpsi = rpy_dot[..., 0], rpy_dot[..., 1], rpy_dot[..., 2]
    ddphi, ddtheta, ddpsi = rpy_ddot[..., 0], rpy_ddot[..., 1], rpy_ddot[..., 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    omega = np.stack([dphi - dpsi * st,
                      dtheta * cf + dpsi * sf * ct,
                      -dtheta * sf + dpsi * cf * ct], axis=-1)
    alpha = np.stack([
        ddphi - ddpsi * st - dpsi * dtheta * ct,
        (ddtheta * cf - dtheta * dphi * sf + ddpsi * sf * ct + dpsi * dphi * cf * ct
         - dpsi * dtheta * sf * st),
        (-ddtheta * sf - dtheta * dphi * cf + ddpsi * cf * ct - dpsi * dphi * sf * ct
         - dpsi * dtheta * cf * st)], axis=-1)
    return omega, alpha


class UgvTrajectory:
    """Analytic UGV motion of a scenario's `ugv:` section (a `UgvConfig`)."""

    def __init__(self, cfg):
        durations = [s.duration for s in cfg.segments]
        self.starts = np.concatenate([[0.0], np.cumsum(durations)])
        """Segment start times [s]; the last entry starts the final hold (zero accelerations)."""
        self.accel = np.array([s.accel for s in cfg.segments] + [0.0])
        self.yaw_accel = np.array([s.yaw_accel for s in cfg.segments] + [0.0])
        n = len(self.starts)
        self.v0, self.psi0, self.r0 = np.zeros(n), np.zeros(n), np.zeros(n)
        v, psi, r = cfg.speed, cfg.yaw, cfg.yaw_rate
        for k in range(n):
            self.v0[k], self.psi0[k], self.r0[k] = v, psi, r
            if k < n - 1:
                d = durations[k]
                v, psi, r = (v + self.accel[k] * d,
                             psi + r * d + 0.5 * self.yaw_accel[k] * d * d,
                             r + self.yaw_accel[k] * d)
        self.p0_W_G = np.array(cfg.position, dtype=float)
        t = cfg.terrain
        self.roll_amp, self.pitch_amp = t.roll, t.pitch
        self.w_terrain = 2.0 * np.pi * t.frequency
        self._p_cache = ((0.0, self.p0_W_G.copy()),) * 2
        self._p_starts = None  # p_W_G at self.starts, computed on first use

    # -- planar motion ----------------------------------------------------------------------
    def _segment(self, t):
        k = np.clip(np.searchsorted(self.starts, t, side='right') - 1, 0, len(self.starts) - 1)
        return k, t - self.starts[k]

    def speed_yaw(self, t):
        """v, v', psi, psi', psi'' at times t (array or float)."""
        t = np.asarray(t, dtype=float)
        k, tau = self._segment(t)
        a, b = self.accel[k], self.yaw_accel[k]
        v = self.v0[k] + a * tau
        psi = self.psi0[k] + self.r0[k] * tau + 0.5 * b * tau * tau
        return v, a, psi, self.r0[k] + b * tau, b

    def _terrain(self, t):
        w = self.w_terrain
        s, c = np.sin(w * t), np.cos(w * t)
        ar, ap = self.roll_amp, self.pitch_amp
        return (ar * s, ar * w * c, -ar * w * w * s,
                ap * c, -ap * w * s, -ap * w * w * c)

    # -- truth ------------------------------------------------------------------------------
    def kinematics(self, t) -> UgvTruth:
        """Exact motion at time(s) t; p_W_G is NaN here (see `state` for the position)."""
        t = np.asarray(t, dtype=float)
        v, vd, psi, psid, psidd = self.speed_yaw(t)
        phi, phid, phidd, th, thd, thdd = self._terrain(t)
        rpy = np.stack([phi, th, psi], axis=-1)
        omega_G, alpha_G = euler_rates_to_body(rpy, np.stack([phid, thd, psid], axis=-1),
                                               np.stack([phidd, thdd, psidd], axis=-1))
        c, s, z = np.cos(psi), np.sin(psi), np.zeros_like(psi)
        heading = np.stack([c, s, z], axis=-1)
        heading_perp = np.stack([-s, c, z], axis=-1)
        v_W_G = v[..., None] * heading
        a_W_G = (vd[..., None] * heading + (v * psid)[..., None] * heading_perp)
        R_W_G = rpy_to_rot(phi, th, psi)
        return UgvTruth(t=t, p_W_G=np.full((*t.shape, 3), np.nan), v_W_G=v_W_G, a_W_G=a_W_G,
                        R_W_G=R_W_G, q_W_G=rpy_to_quat(phi, th, psi), omega_G=omega_G,
                        alpha_G=alpha_G, a_app_G=apparent_acceleration(R_W_G, a_W_G),
                        rpy=rpy, speed=v)

    def state(self, t: float, kinematics: UgvTruth | None = None) -> UgvTruth:
        """Full truth at one time t, including the position p_W_G; `kinematics`: this model's
        `kinematics` at t, if the caller has evaluated it already."""
        t = float(t)
        kin = self.kinematics(t) if kinematics is None else kinematics
        return UgvTruth(**{**kin.__dict__, 't': t, 'p_W_G': self.position(t)})

    def displacement(self, t0: float, t1: float) -> np.ndarray:
        """Integral of v_W_G over [t0, t1] (composite Gauss-Legendre, split at boundaries)."""
        if t1 == t0:
            return np.zeros(3)
        lo, hi = min(t0, t1), max(t0, t1)
        inner = self.starts[(self.starts > lo) & (self.starts < hi)]
        edges = np.concatenate([[lo], inner, [hi]])
        nodes, weights = [], []
        for a, b in itertools.pairwise(edges):
            m = max(1, int(np.ceil((b - a) / _QUAD_MAX_STEP)))
            sub = np.linspace(a, b, m + 1) if m > 1 else np.array([a, b])
            mid, half = 0.5 * (sub[1:] + sub[:-1]), 0.5 * (sub[1:] - sub[:-1])
            nodes.append((mid[:, None] + half[:, None] * _GL_X).ravel())
            weights.append((half[:, None] * _GL_W).ravel())
        nodes, weights = np.concatenate(nodes), np.concatenate(weights)
        v, _, psi, _, _ = self.speed_yaw(nodes)
        d = np.array([np.sum(weights * v * np.cos(psi)), np.sum(weights * v * np.sin(psi)), 0.0])
        return d if t1 > t0 else -d

    def position(self, t: float) -> np.ndarray:
        """p_W_G(t) = p_W_G(0) + integral of v_W_G.

        Integrates from the latest of: one of the last two calls (cached: a simulation and a
        sensor that sample slightly older times each ask for increasing times), the start of
        t's segment (positions at segment starts are computed once), t = 0; so each pays only
        for its new interval.
        """
        t = float(t)
        for t_c, p_c in self._p_cache:
            if abs(t - t_c) <= 1e-12:
                return p_c.copy()
        if self._p_starts is None:
            p, self._p_starts = self.p0_W_G.copy(), [self.p0_W_G.copy()]
            for a, b in itertools.pairwise(self.starts):
                p = p + self.displacement(a, b)
                self._p_starts.append(p)
        k = int(np.clip(np.searchsorted(self.starts, t, side='right') - 1, 0,
                        len(self.starts) - 1))
        t_a, p_a = float(self.starts[k]), self._p_starts[k]
        for t_c, p_c in self._p_cache:
            if t_a < t_c < t:
                t_a, p_a = t_c, p_c
        p = p_a + self.displacement(t_a, t)
        self._p_cache = (self._p_cache[-1], (t, p))
        return p.copy()


__all__ = ['UgvTrajectory', 'UgvTruth', 'euler_rates_to_body']
