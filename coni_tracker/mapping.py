"""MPC acceleration command in G -> collective thrust and FLU body rates (section 4.1).

The thrust direction follows u_G; the heading follows the reference yaw in G. Body rates are
an attitude-error law on SO(3) plus the feed-forward of the platform rotation R_A_G omega_G
that eq. (1.9) requires to hold a relative attitude and, optionally (`vehicle.plan_rate_ff`,
off by default), the rate of the planned thrust direction.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coni_tracker.config import VehicleConfig
from coni_tracker.frames import cross, vee
from coni_tracker.types import Setpoint


def desired_attitude(u_G: np.ndarray, yaw_G: float) -> np.ndarray:
    """R_G_Ad whose z axis is u_G / |u_G| and whose x axis heads along yaw_G (in G)."""
    z = u_G / np.linalg.norm(u_G)
    x_c = np.array([np.cos(yaw_G), np.sin(yaw_G), 0.0])
    y = cross(z, x_c)
    n = np.linalg.norm(y)
    if n < 1e-6:  # thrust along the heading: keep any orthogonal y
        y = cross(z, [0.0, 1.0, 0.0])
        n = np.linalg.norm(y)
    y /= n
    return np.column_stack([cross(y, z), y, z])


@dataclass(frozen=True)
class MappedSetpoint:
    """The setpoint plus what the mapping had to clip (for violation accounting)."""
    setpoint: Setpoint
    saturated: bool
    attitude_error: float


class SetpointMapper:
    """u_G (thrust acceleration in G) -> Setpoint(thrust, rates_A)."""

    def __init__(self, cfg: VehicleConfig, dt: float):
        self.cfg, self.dt = cfg, dt
        self.k_att = np.array([cfg.k_att_rp, cfg.k_att_rp, cfg.k_att_yaw])
        self.rate_max = np.array([cfg.rate_max_rp, cfg.rate_max_rp, cfg.rate_max_yaw])

    def map(self, t: float, u0_G, u1_G, R_G_A, omega_G, yaw_G: float) -> MappedSetpoint:
        """Thrust = u0 projected on the body z axis; rates = -K e_R + feed-forwards, clipped."""
        cfg = self.cfg
        R_d = desired_attitude(u0_G, yaw_G)
        e_R = vee(R_d.T @ R_G_A - R_G_A.T @ R_d)          # = 0.5 (.)^vee, SO(3) error
        rates = -self.k_att * e_R
        if cfg.platform_rate_ff:
            rates += R_G_A.T @ omega_G                    # eq. (1.9): follow the platform
        if cfg.plan_rate_ff:
            z0 = R_d[:, 2]
            z1 = u1_G / np.linalg.norm(u1_G)
            z_dot = (z1 - z0) / self.dt
            w_d = np.array([-R_d[:, 1] @ z_dot, R_d[:, 0] @ z_dot, 0.0])  # in the desired body
            rates += R_G_A.T @ R_d @ w_d
        thrust = float(u0_G @ R_G_A[:, 2])
        thrust_c = float(np.clip(thrust, cfg.thrust_min, cfg.thrust_max))
        rates_c = np.clip(rates, -self.rate_max, self.rate_max)
        saturated = thrust_c != thrust or bool(np.any(rates_c != rates))
        return MappedSetpoint(Setpoint(t, thrust_c, rates_c), saturated,
                              float(np.linalg.norm(e_R)))

    def hold(self, t: float, hover_thrust: float) -> Setpoint:
        """Hover thrust and zero rates: what to send without a relative state."""
        thrust = float(np.clip(hover_thrust, self.cfg.thrust_min, self.cfg.thrust_max))
        return Setpoint(t, thrust, np.zeros(3))
