"""The platform model the UKF filters (paper section 3, eqs. 2.1-2.5, 2.11): the state
x = [omega_G, alpha_G, a_app_G], its process model and F, the process noise Q over any
interval, the measurement noise R with the lever-arm cross block, the std of alpha_meas and
the confidence c_ukf. `coni_tracker.ukf` is the filter that runs on them.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from coni_tracker.config import UkfConfig
from coni_tracker.frames import skew
from coni_tracker.preprocessing import alpha_meas_noise_std

DIM_X = 9
I3 = np.eye(3)


def process_model(x, dt: float) -> np.ndarray:
    """Eq. (2.4): omega += alpha dt; alpha and a_app are random walks (their mean is held).

    x: (9,) state or (k, 9) batch of states (the sigma points)."""
    x = np.asarray(x, dtype=float)
    out = x.copy()
    out[..., 0:3] += x[..., 3:6] * dt
    return out


def transition_matrix(dt: float) -> np.ndarray:
    """F of eq. (2.4) (the process model is linear): x_{k+1} = F x_k."""
    F = np.eye(DIM_X)
    F[0:3, 3:6] = dt * I3
    return F


def process_noise(dt: float, q_omega: float, q_alpha: float, q_a: float,
                  dt_nominal: float) -> np.ndarray:
    """Q(dt) of eqs. (2.4)-(2.5) for an arbitrary interval dt.

    The q_* are per-step stds at the nominal interval dt_nominal; they define white-noise
    densities q^2 / dt_nominal driving omega' = alpha + w_omega, alpha' = w_alpha,
    a_app' = w_a. The exact discretisation over dt (the constant-acceleration model's Q) is

        Q_ww = (q_omega^2 dt + q_alpha^2 dt^3 / 3) / dt_n,   Q_wa = q_alpha^2 dt^2 / (2 dt_n),
        Q_aa(alpha) = q_alpha^2 dt / dt_n,                    Q_aa(a_app) = q_a^2 dt / dt_n,

    so the random walks' variance grows linearly with time whatever the sample intervals, and
    at dt = dt_nominal the alpha and a_app blocks are exactly q_alpha^2 I and q_a^2 I.
    """
    s = dt / dt_nominal
    Q = np.zeros((DIM_X, DIM_X))
    Q[0:3, 0:3] = (q_omega ** 2 * s + q_alpha ** 2 * s * dt ** 2 / 3.0) * I3
    Q[0:3, 3:6] = Q[3:6, 0:3] = 0.5 * q_alpha ** 2 * s * dt * I3
    Q[3:6, 3:6] = q_alpha ** 2 * s * I3
    Q[6:9, 6:9] = q_a ** 2 * s * I3
    return Q


def measurement_noise(sigma_omega: float, sigma_alpha: float, sigma_a: float,
                      r_G=None) -> np.ndarray:
    """R of eqs. (2.3), (2.5) for z = [omega_meas, alpha_meas, a_app_meas or f_imu_G].

    Diagonal (sigma_omega^2, sigma_alpha^2, sigma_a^2) when the lever arm is handled in h(x)
    (r_G None). When a_app_meas was compensated before the filter (eq. 2.2, r_G given), its
    noise is v_a = v_f - v_alpha x r_G = v_f + [r_G x] v_alpha: the alpha_meas noise enters
    a_app_meas, so R gets the off-diagonal block [r x] Sigma_alpha (paper 3.5: 'small
    off-diagonal terms can be added to R') and R_aa = sigma_a^2 I + [r x] Sigma_alpha [r x]'.
    With that block the H = I filter is the linear change of variables of the one with
    h(x) = a_app + alpha x r: for the tangential term the two lever-arm placements are the
    same filter (the centripetal term differs: low-passed gyro vs the state's omega). The
    block is why the alpha_meas row stays in z although it carries no information beyond the
    gyro history: without it only R_aa could be inflated.
    """
    A = skew(np.zeros(3) if r_G is None else np.asarray(r_G, dtype=float))
    S_alpha = sigma_alpha ** 2 * I3
    R_aa = sigma_a ** 2 * I3 + A @ S_alpha @ A.T
    R = scipy.linalg.block_diag(sigma_omega ** 2 * I3, S_alpha, R_aa)
    R[6:9, 3:6] = A @ S_alpha
    R[3:6, 6:9] = (A @ S_alpha).T
    return R


def alpha_meas_std(cfg: UkfConfig, alpha_cutoff_hz: float, sigma_omega: float,
                   n_mean: int = 1) -> float:
    """Std of alpha_meas, or of the mean of n_mean consecutive ones, for gyro noise
    sigma_omega: that of the preprocessor's derivative filter at the nominal rate
    (`alpha_meas_noise_std`; the paper's fixed 0.2 rad/s^2 of 5.1.1 is far below it, see
    docs/design.md)."""
    return alpha_meas_noise_std(sigma_omega, 1.0 / cfg.nominal_rate_hz, alpha_cutoff_hz,
                                n_mean=n_mean)


def confidence(P, gamma_p: float) -> float:
    """Eq. (2.11): c_ukf = 1 / (1 + tr(P) / gamma_p), in (0, 1]."""
    return 1.0 / (1.0 + float(P.trace()) / gamma_p)


__all__ = ['DIM_X', 'alpha_meas_std', 'confidence', 'measurement_noise', 'process_model',
           'process_noise', 'transition_matrix']
