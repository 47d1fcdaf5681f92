"""The UAV: a rigid body in W driven by collective thrust and body rates (eqs. 1.4-1.5, 1.11).

State: p_W_A, v_W_A, q_W_A ([w, x, y, z], A -> W), actual body rates omega_A (FLU), their
rate of change and actual mass-normalized thrust T [m/s^2]. Dynamics:

    p' = v
    v' = R_W_A [0, 0, T] + g_W - drag * v          (eq. 1.4 with T_W = R_W_A T_A, eq. 1.5,
                                                     plus linear drag in still air)
    q' = 1/2 q (x) [0, omega_A]
    omega_A' = (sat(omega_cmd) - omega_A) / tau_rate          (first-order rate loop), or per
    omega_A'' = wn^2 (sat(omega_cmd) - omega_A) - 2 zeta wn omega_A'    axis with rate_wn > 0
    T' = (sat(T_cmd) - T) / tau_thrust

integrated with classical RK4 on plain Python floats (the hot loop of the simulator) and the
quaternion renormalized after each step. A lag of 0 makes that actuator ideal (it jumps to the
saturated command).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coni_tracker.frames import GRAVITY, quat_to_rot


@dataclass(frozen=True)
class UavTruth:
    """UAV state in W at one time.

    a_W_A is the acceleration v' (thrust + gravity + drag); thrust_cmd and rates_cmd are the
    commands after saturation, `saturated` whether the last setpoint had to be clipped.
    """
    p_W_A: np.ndarray
    v_W_A: np.ndarray
    a_W_A: np.ndarray
    q_W_A: np.ndarray
    R_W_A: np.ndarray
    omega_A: np.ndarray
    thrust: float
    thrust_cmd: float
    rates_cmd: np.ndarray
    saturated: bool


class UavModel:
    """Integrates the UAV (see the module docstring) for a scenario's `uav:` section."""

    def __init__(self, cfg, p_W_A, v_W_A, q_W_A, omega_A, thrust):
        self.cfg = cfg
        q = np.asarray(q_W_A, dtype=float)
        q = q / np.linalg.norm(q)
        self._x = [*map(float, p_W_A), *map(float, v_W_A), *map(float, q),
                   *map(float, omega_A), float(thrust), 0.0, 0.0, 0.0]
        """State [p(3), v(3), q(4), omega(3), T, omega'(3)] as floats."""
        self._second = tuple((float(w) ** 2, 2.0 * float(z) * float(w)) if w > 0.0 else None
                             for w, z in zip(cfg.rate_wn, cfg.rate_zeta, strict=True))
        """Per axis (wn^2, 2 zeta wn) of a second-order rate loop, or None (first order)."""
        self._cmd = (float(thrust), *map(float, omega_A))
        self.saturated = False
        """Whether the last command was clipped by the thrust or rate limits."""
        self.set_command(thrust, omega_A)

    def set_command(self, thrust: float, rates_A) -> None:
        """Hold the (saturated) command; an ideal actuator (lag 0) takes it immediately."""
        c = self.cfg
        t_cmd = min(max(float(thrust), c.thrust_min), c.thrust_max)
        rates = [min(max(float(w), -c.rate_max), c.rate_max) for w in rates_A]
        self.saturated = t_cmd != float(thrust) or any(
            r != float(w) for r, w in zip(rates, rates_A, strict=True))
        self._cmd = (t_cmd, *rates)
        if c.tau_rate == 0.0:
            for i, second in enumerate(self._second):
                if second is None:
                    self._x[10 + i] = rates[i]
        if c.tau_thrust == 0.0:
            self._x[13] = t_cmd

    def _deriv(self, x):
        vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, T, ax, ay, az = x[3:]
        tc, wcx, wcy, wcz = self._cmd
        c = self.cfg
        # third column of R_W_A (thrust direction), for a possibly slightly non-unit q
        n2 = qw * qw + qx * qx + qy * qy + qz * qz
        zx = 2.0 * (qx * qz + qw * qy) / n2
        zy = 2.0 * (qy * qz - qw * qx) / n2
        zz = 1.0 - 2.0 * (qx * qx + qy * qy) / n2
        d = c.drag
        k = 1.0 / c.tau_rate if c.tau_rate > 0.0 else 0.0
        dw, da = [], []
        for w, wc, a, second in ((wx, wcx, ax, self._second[0]), (wy, wcy, ay, self._second[1]),
                                 (wz, wcz, az, self._second[2])):
            if second is None:
                dw.append(k * (wc - w))
                da.append(0.0)
            else:
                dw.append(a)
                da.append(second[0] * (wc - w) - second[1] * a)
        dT = (tc - T) / c.tau_thrust if c.tau_thrust > 0.0 else 0.0
        return (vx, vy, vz,
                T * zx - d * vx, T * zy - d * vy, T * zz - GRAVITY - d * vz,
                -0.5 * (qx * wx + qy * wy + qz * wz),
                0.5 * (qw * wx + qy * wz - qz * wy),
                0.5 * (qw * wy + qz * wx - qx * wz),
                0.5 * (qw * wz + qx * wy - qy * wx),
                dw[0], dw[1], dw[2], dT, da[0], da[1], da[2])

    def step(self, h: float) -> None:
        """One classical RK4 step of length h [s], then renormalize q."""
        x = self._x
        k1 = self._deriv(x)
        k2 = self._deriv([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)])
        k3 = self._deriv([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)])
        k4 = self._deriv([a + h * b for a, b in zip(x, k3, strict=True)])
        h6 = h / 6.0
        x = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
             for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]
        n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        x[6:10] = [x[6] / n, x[7] / n, x[8] / n, x[9] / n]
        self._x = x

    def ground_contact(self, z_ground: float = 0.0) -> bool:
        """Keep the UAV on or above the ground plane z = z_ground; call after each `step`.

        At or below the plane it is put back on it and cannot move down (v_z >= 0). If the
        thrust cannot lift it (T (R_W_A e_z)_z <= g) it rests: zero velocity and body rates,
        level attitude with its yaw kept. Thrust state and command are untouched. Returns
        whether it touches the ground. The model itself has no ground: only callers that
        call this (the SITL stand-in) get one.
        """
        x = self._x
        if x[2] > z_ground:
            return False
        x[2] = z_ground
        qw, qx, qy, qz = x[6:10]
        if x[13] * (1.0 - 2.0 * (qx * qx + qy * qy)) > GRAVITY:
            x[5] = max(x[5], 0.0)             # lifting off: only upwards
            return True
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        x[3:6] = [0.0, 0.0, 0.0]
        x[6:10] = [math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]
        x[10:13] = [0.0, 0.0, 0.0]
        x[14:17] = [0.0, 0.0, 0.0]
        return True

    def pose(self):
        """(p_W_A, v_W_A, q_W_A) as numpy arrays, the cheap part of `truth`."""
        x = self._x
        return np.array(x[0:3]), np.array(x[3:6]), np.array(x[6:10])

    def truth(self) -> UavTruth:
        """Current state (copies)."""
        x = self._x
        q = np.array(x[6:10])
        if q[0] < 0.0:
            q = -q
        d = self._deriv(x)
        return UavTruth(p_W_A=np.array(x[0:3]), v_W_A=np.array(x[3:6]), a_W_A=np.array(d[3:6]),
                        q_W_A=q, R_W_A=quat_to_rot(q), omega_A=np.array(x[10:13]),
                        thrust=x[13], thrust_cmd=self._cmd[0], rates_cmd=np.array(self._cmd[1:]),
                        saturated=self.saturated)


__all__ = ['UavModel', 'UavTruth']
