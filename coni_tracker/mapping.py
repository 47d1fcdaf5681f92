"""MPC acceleration command in G -> collective thrust and FLU body rates (section 4.1).

The thrust direction follows u_G; the heading follows the reference yaw in G. Body rates are
an attitude-error law on SO(3) plus the feed-forward of the platform rotation R_A_G omega_G
that eq. (1.9) requires to hold a relative attitude.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coni_tracker.config import VehicleConfig
from coni_tracker.types import Setpoint


def desired_attitude(u_G: np.ndarray, yaw_G: float) -> np.ndarray:
    """R_G_Ad whose z axis is u_G / |u_G| and whose x axis heads along yaw_G (in G).

    Scalar arithmetic on the three components (numpy's per-call cost dominates at length 3).
    """
    ux, uy, uz = (float(v) for v in u_G)
    n = math.sqrt(ux * ux + uy * uy + uz * uz)
    z0, z1, z2 = ux / n, uy / n, uz / n
    c, s = math.cos(yaw_G), math.sin(yaw_G)
    y0, y1, y2 = -z2 * s, z2 * c, z0 * s - z1 * c            # z x (cos, sin, 0)
    n = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if n < 1e-6:  # thrust along the heading: keep any orthogonal y
        y0, y1, y2 = -z2, 0.0, z0                            # z x (0, 1, 0)
        n = math.sqrt(y0 * y0 + y2 * y2)
    y0, y1, y2 = y0 / n, y1 / n, y2 / n
    x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0   # y x z
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


@dataclass(frozen=True)
class MappedSetpoint:
    """The setpoint plus what the mapping had to clip (for violation accounting) and the
    desired attitude R_G_Ad the rates steer to."""
    setpoint: Setpoint
    saturated: bool
    attitude_error: float
    R_G_Ad: np.ndarray


class SetpointMapper:
    """u_G (thrust acceleration in G) -> Setpoint(thrust, rates_A)."""

    def __init__(self, cfg: VehicleConfig):
        self.cfg = cfg
        self.k_att = np.array([cfg.k_att_rp, cfg.k_att_rp, cfg.k_att_yaw])
        self.rate_max = np.array([cfg.rate_max_rp, cfg.rate_max_rp, cfg.rate_max_yaw])

    def limit_attitude_gains(self, k_rp_max: float, k_yaw_max: float | None = None) -> None:
        """Attitude gains min(vehicle.k_att_rp, k_rp_max) and min(vehicle.k_att_yaw,
        k_yaw_max) from now on (None: the configured yaw gain)."""
        self.k_att[:2] = min(self.cfg.k_att_rp, k_rp_max)
        self.k_att[2] = self.cfg.k_att_yaw if k_yaw_max is None else min(self.cfg.k_att_yaw,
                                                                          k_yaw_max)

    def map(self, t: float, u0_G, R_G_A, omega_G, yaw_G: float) -> MappedSetpoint:
        """Thrust = u0 projected on the body z axis; rates = -K e_R + feed-forwards, clipped."""
        cfg = self.cfg
        R_d = desired_attitude(u0_G, yaw_G)
        # SO(3) error e_R = (M - M')^vee, M = R_d' R: 2 sin(angle) about the error axis (twice
        # Lee's 0.5 (.)^vee; the gains k_att refer to this one, ~2 angle for small errors)
        M = R_d.T @ R_G_A
        e_R = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
        rates = -self.k_att * e_R
        if cfg.platform_rate_ff:
            rates += R_G_A.T @ omega_G                    # eq. (1.9): follow the platform
        thrust = float(u0_G @ R_G_A[:, 2])
        thrust_c = min(max(thrust, cfg.thrust_min), cfg.thrust_max)
        rates_c = np.minimum(np.maximum(rates, -self.rate_max), self.rate_max)
        saturated = thrust_c != thrust or bool((rates_c != rates).any())
        return MappedSetpoint(Setpoint(t, thrust_c, rates_c), saturated,
                              math.sqrt(float(e_R @ e_R)), R_d)

    def hold(self, t: float, hover_thrust: float) -> Setpoint:
        """Hover thrust and zero rates: what to send without a relative state."""
        thrust = float(np.clip(hover_thrust, self.cfg.thrust_min, self.cfg.thrust_max))
        return Setpoint(t, thrust, np.zeros(3))
