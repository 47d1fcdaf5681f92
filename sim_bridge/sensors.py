"""Sensor models: the UGV IMU at a lever arm and the relative state of the UAV in G.

IMU (paper Fig. 2, eq. 1.7): at the point r_G with mounting R_G_IMU,

    gyro  = R_IMU_G omega_G + b_g + n_g
    accel = R_IMU_G (a_app_G + alpha_G x r_G + omega_G x (omega_G x r_G)) + b_a + n_a,

the specific force of the IMU point, R_IMU_W (a_W_imu - g_W).

Relative state (eqs. 1.1-1.2, section 2.7), from world truth:

    p_G_A = R_G_W (p_W_A - p_W_G)
    v_G_A = R_G_W (v_W_A - v_W_G) - omega_G x p_G_A
    R_G_A = R_G_W R_W_A,

with Gaussian noise on p and v and a small random rotation of per-axis std sigma_theta applied
on the body side of q_G_A. Every noise channel has its own seeded numpy Generator
(`noise_streams`), so changing one sensor's rate does not change another's noise.
"""
from __future__ import annotations

import numpy as np

from coni_tracker.frames import cross, quat_multiply, rotvec_to_quat, rpy_to_rot
from coni_tracker.types import ImuSample, RelativeState

STREAMS = ('gyro', 'accel', 'position', 'velocity', 'attitude')


def noise_streams(seed: int, uav: int = 0) -> dict[str, np.random.Generator]:
    """One independent Generator per noise channel, spawned from SeedSequence(seed); the
    relative sensor of a fleet's UAV number `uav` > 0 draws from SeedSequence([seed, uav])'s."""
    children = np.random.SeedSequence(seed if uav == 0 else [seed, uav]).spawn(len(STREAMS))
    return {name: np.random.default_rng(child)
            for name, child in zip(STREAMS, children, strict=True)}


def specific_force_at(a_app_G, omega_G, alpha_G, r_G) -> np.ndarray:
    """Specific force in G at the point r_G of the rigid body G (Fig. 2).

    a_app_G + alpha_G x r_G (tangential) + omega_G x (omega_G x r_G) (centripetal); shapes
    (..., 3), r_G (3,).
    """
    r_G = np.asarray(r_G, dtype=float)
    return (np.asarray(a_app_G, dtype=float) + cross(alpha_G, r_G)
            + cross(omega_G, cross(omega_G, r_G)))


def relative_from_world(p_W_G, v_W_G, R_W_G, omega_G, p_W_A, v_W_A, R_W_A):
    """Eqs. (1.1)-(1.2) solved for the relative state of one instant: (p_G_A, v_G_A, R_G_A).

    p_G_A = R_G_W (p_W_A - p_W_G);  v_G_A = R_G_W (v_W_A - v_W_G) - omega_G x p_G_A.
    """
    R_G_W = np.asarray(R_W_G, dtype=float).T
    p_G_A = R_G_W @ (np.asarray(p_W_A) - p_W_G)
    v_G_A = R_G_W @ (np.asarray(v_W_A) - v_W_G) - cross(omega_G, p_G_A)
    return p_G_A, v_G_A, R_G_W @ R_W_A


class ImuSensor:
    """The UGV IMU of a scenario (`imu:` section, noise stds already scaled)."""

    def __init__(self, imu_cfg, sigma_gyro: float, sigma_accel: float,
                 rng_gyro: np.random.Generator, rng_accel: np.random.Generator):
        self.r_G = np.array(imu_cfg.lever_arm, dtype=float)
        self.R_IMU_G = rpy_to_rot(*imu_cfg.mount_rpy).T
        self.gyro_bias = np.array(imu_cfg.gyro_bias, dtype=float)
        self.accel_bias = np.array(imu_cfg.accel_bias, dtype=float)
        self.sigma_gyro, self.sigma_accel = float(sigma_gyro), float(sigma_accel)
        self._rng_gyro, self._rng_accel = rng_gyro, rng_accel

    def ideal(self, kin):
        """Noise- and bias-free (gyro, accel) in the IMU frame for UGV kinematics `kin`."""
        f_G = specific_force_at(kin.a_app_G, kin.omega_G, kin.alpha_G, self.r_G)
        return kin.omega_G @ self.R_IMU_G.T, f_G @ self.R_IMU_G.T

    def sample(self, kin) -> list[ImuSample]:
        """Noisy samples at the times kin.t (a 1-D batch of `UgvTrajectory.kinematics`)."""
        gyro, accel = self.ideal(kin)
        n = len(kin.t)
        gyro = gyro + self.gyro_bias + self.sigma_gyro * self._rng_gyro.standard_normal((n, 3))
        accel = (accel + self.accel_bias
                 + self.sigma_accel * self._rng_accel.standard_normal((n, 3)))
        return [ImuSample(t=float(t), gyro=g, accel=a) for t, g, a in
                zip(kin.t, gyro, accel, strict=True)]


class RelativeSensor:
    """Noisy relative state p_G_A, v_G_A, q_G_A (section 2.7)."""

    def __init__(self, sigma_p: float, sigma_v: float, sigma_theta: float,
                 rng_p: np.random.Generator, rng_v: np.random.Generator,
                 rng_theta: np.random.Generator):
        self.sigma_p, self.sigma_v, self.sigma_theta = sigma_p, sigma_v, sigma_theta
        self._rng_p, self._rng_v, self._rng_theta = rng_p, rng_v, rng_theta

    def measure(self, t: float, p_G_A, v_G_A, q_G_A) -> RelativeState:
        """Truth plus noise: p + n_p, v + n_v, q (x) exp(n_theta / 2) with w >= 0."""
        p = np.asarray(p_G_A, dtype=float) + self.sigma_p * self._rng_p.standard_normal(3)
        v = np.asarray(v_G_A, dtype=float) + self.sigma_v * self._rng_v.standard_normal(3)
        dq = rotvec_to_quat(self.sigma_theta * self._rng_theta.standard_normal(3))
        q = quat_multiply(q_G_A, dq)
        q = q / np.linalg.norm(q)
        return RelativeState(t=float(t), p_G_A=p, v_G_A=v, q_G_A=-q if q[0] < 0.0 else q)


__all__ = ['STREAMS', 'ImuSensor', 'RelativeSensor', 'noise_streams', 'relative_from_world',
           'specific_force_at']
