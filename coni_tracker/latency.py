"""Loop-latency compensation: predict the relative state over the setpoints still in flight.

With a total loop latency L = N dt (relative-state age L_meas plus setpoint-to-actuation delay
L_cmd), the setpoint computed at t_k acts on the state of t_k + L_cmd, while the newest
measurement is of t_k - L_meas. In between act exactly the last N setpoints sent (those given
in [t_k - L, t_k)). N may change from step to step (a measured age, an estimated delay). A
Smith-predictor-style forward propagation through them gives the state
the new setpoint will meet:

    translation (eq. 3.1, discretised as in the MPC):  x <- A x + B (T_j z_A) + c,
    attitude (eq. 1.9, in matrix form):  R_G_A' = R_G_A [omega_A x] - [omega_G x] R_G_A,

with T_j, omega_A,j the setpoint's thrust and body rates, z_A = R_G_A e3 the thrust axis of
the predicted attitude and omega_G the platform rate (held over the short interval). The
body rates are taken as flown. With an acceleration lag in the MPC's model (state
[p, v, a~], mpc.py) the translation is propagated with the commanded accelerations u_j of the
setpoints instead, x <- A x + B u_j + c: the model's lag stands for the attitude loop then.
The state estimate itself stays at the measurement's time: it is predicted with the setpoint
that acted then, `acting_thrust()`, N steps old.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from coni_tracker.frames import rotvec_to_rot
from coni_tracker.types import Setpoint


class LatencyPredictor:
    """Keeps the last n_max + 1 setpoints; `predict` propagates over the N in flight."""

    def __init__(self, max_latency: float, dt: float):
        self.n_max = round(max_latency / dt)
        """The most periods a latency can span."""
        self.dt = dt
        self.sent: deque[tuple[Setpoint, np.ndarray]] = deque(maxlen=self.n_max + 1)
        """The setpoints sent with the thrust accelerations they command in G, oldest first
        (before the first one: none)."""

    def record(self, sp: Setpoint, u_G: np.ndarray) -> None:
        """Remember a setpoint just sent and the thrust acceleration u_G (3) it commands;
        before any, pad the history with it."""
        if not self.sent:
            self.sent.extend([(sp, u_G)] * (self.n_max + 1))
        else:
            self.sent.append((sp, u_G))

    def steps(self, latency: float) -> int:
        """N for a latency [s]: whole periods, at most n_max."""
        return min(max(round(latency / self.dt), 0), self.n_max)

    def acting_thrust(self, n: int) -> float | None:
        """Thrust of the setpoint acting at the newest measurement's time, N = n steps old
        (None before the first one)."""
        return self.sent[-1 - n][0].thrust if self.sent else None

    def predict(self, x: np.ndarray, R_G_A: np.ndarray, A: np.ndarray, B: np.ndarray,
                c: np.ndarray, omega_G: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The state ([p, v] (6), or [p, v, a~] (9) with a lag) and R_G_A (3x3) after the
        N = n setpoints in flight (0: unchanged).

        A (nx,nx), B (nx,3), c (nx): one step of the MPC's discretised model (eq. 3.1, affine
        term with the disturbance estimate); omega_G [rad/s] in G.
        """
        if n == 0 or not self.sent:
            return x, R_G_A
        x = np.array(x, dtype=float)
        R = np.array(R_G_A, dtype=float)
        lagged = len(x) == 9
        turn_G = rotvec_to_rot(-np.asarray(omega_G, dtype=float) * self.dt)
        for sp, u_G in list(self.sent)[len(self.sent) - n:]:
            x = A @ x + B @ (u_G if lagged else sp.thrust * R[:, 2]) + c
            R = turn_G @ R @ rotvec_to_rot(np.asarray(sp.rates_A) * self.dt)
        return x, R


__all__ = ['LatencyPredictor']
