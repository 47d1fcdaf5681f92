"""Relative dynamics of the UAV (A) in the non-inertial UGV frame G (paper section 2.3-2.4).

All vectors are expressed in G unless the name says otherwise. Functions broadcast over
leading dimensions.
"""
from __future__ import annotations

import numpy as np

from coni_tracker.frames import G_W, cross, quat_multiply, quat_to_rot


def apparent_acceleration(R_W_G, a_W_G) -> np.ndarray:
    """Eq. (1.7): a_app = R_G_W (a_W_G - g_W), the specific force of the G origin, in G.

    At rest on level ground this is [0, 0, +g]: what an accelerometer at the origin reads.
    """
    R_W_G = np.asarray(R_W_G, dtype=float)
    return np.einsum('...ji,...j->...i', R_W_G, np.asarray(a_W_G, dtype=float) - G_W)


def coriolis(omega_G, v_G_A) -> np.ndarray:
    """Coriolis acceleration term of eq. (1.8): -2 omega x v."""
    return -2.0 * cross(omega_G, v_G_A)


def centrifugal(omega_G, p_G_A) -> np.ndarray:
    """Centrifugal term of eq. (1.8): -omega x (omega x p); points away from the rotation axis."""
    return -cross(omega_G, cross(omega_G, p_G_A))


def euler(alpha_G, p_G_A) -> np.ndarray:
    """Euler term of eq. (1.8): -alpha x p."""
    return -cross(alpha_G, p_G_A)


def relative_acceleration(u_G, a_app_G, omega_G, alpha_G, p_G_A, v_G_A) -> np.ndarray:
    """Eq. (1.8): p'' = u - a_app - 2 w x v - w x (w x p) - alpha x p.

    u_G is the thrust acceleration (R_G_A T_A / m) in G [m/s^2].
    """
    return (np.asarray(u_G, dtype=float) - a_app_G + coriolis(omega_G, v_G_A)
            + centrifugal(omega_G, p_G_A) + euler(alpha_G, p_G_A))


def relative_attitude_rate(q_G_A, omega_A_A, omega_G_G) -> np.ndarray:
    """Eq. (1.9) in its physically consistent form: the rate of q_G_A.

    The paper writes q' = 1/2 q (x) [0, R_G_A w_A - w_G], mixing frames inside a right
    product. With the relative rate w_rel expressed in A, q_G_A' = 1/2 q_G_A (x) [0, w_rel_A],
    w_rel_A = w_A - R_A_G w_G; this equals 1/2 [0, R_G_A w_A - w_G] (x) q_G_A (rate in G on
    the left), which is the paper's bracket with the product taken on the correct side.
    """
    q_G_A = np.asarray(q_G_A, dtype=float)
    R_A_G = np.swapaxes(quat_to_rot(q_G_A), -1, -2)
    omega_rel_A = np.asarray(omega_A_A, dtype=float) - np.einsum('...ij,...j->...i', R_A_G,
                                                                   omega_G_G)
    pure = np.concatenate([np.zeros((*omega_rel_A.shape[:-1], 1)), omega_rel_A], axis=-1)
    return 0.5 * quat_multiply(q_G_A, pure)


def platform_feedforward_rate(R_G_A, omega_G) -> np.ndarray:
    """Body rate that holds the relative attitude constant under eq. (1.9): R_A_G omega_G."""
    return np.asarray(R_G_A, dtype=float).T @ np.asarray(omega_G, dtype=float)
