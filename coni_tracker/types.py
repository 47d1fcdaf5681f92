"""Plain data passed between the core's stages (all vectors numpy (3,), SI units)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ImuSample:
    """Raw UGV IMU sample in the IMU frame: gyro [rad/s] and specific force [m/s^2]."""
    t: float
    gyro: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class PlatformMeasurement:
    """Preprocessed platform motion at the G origin, in G (measurement z of eq. 2.1-2.2).

    `f_imu_G` is the specific force at the IMU rotated into G before lever-arm compensation
    (what the UKF uses when it does the compensation itself).
    """
    t: float
    omega_G: np.ndarray
    alpha_G: np.ndarray
    a_app_G: np.ndarray
    f_imu_G: np.ndarray


@dataclass(frozen=True)
class PlatformEstimate:
    """Platform parameters for the MPC: estimate or preview, covariance and confidence."""
    t: float
    omega_G: np.ndarray
    alpha_G: np.ndarray
    a_app_G: np.ndarray
    P: np.ndarray = field(default_factory=lambda: np.zeros((9, 9)))
    confidence: float = 1.0


@dataclass(frozen=True)
class RelativeState:
    """UAV state relative to G (eqs. 1.1-1.2): position, velocity in G and attitude q_G_A."""
    t: float
    p_G_A: np.ndarray
    v_G_A: np.ndarray
    q_G_A: np.ndarray


@dataclass(frozen=True)
class Setpoint:
    """Collective mass-normalized thrust [m/s^2] and FLU body rates [rad/s].

    `R_A_Ad`: with an MPC step, the attitude the rates steer to, relative to the UAV attitude
    of the relative state the step used (an attitude-target autopilot interface composes it
    with its own attitude of that time); None when the setpoint holds, idles or takes off."""
    t: float
    thrust: float
    rates_A: np.ndarray
    R_A_Ad: np.ndarray | None = None
