"""Small vector and quaternion helpers for the simulator's per-sample paths.

At the sizes of the simulator loop (single vectors) the broadcasting helpers of
`coni_tracker.frames` cost several microseconds each in call overhead; these do the same
arithmetic directly (the cross product and single-rotation conversions are in
`coni_tracker.frames`). The tests check them against numpy / scipy.
"""
from __future__ import annotations

import numpy as np


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a (x) b of two single [w, x, y, z] quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def quat_conj(q) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion) [w, -x, -y, -z]."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def rotvec_to_quat(rotvec) -> np.ndarray:
    """[w, x, y, z] of the rotation vector (axis * angle), (..., 3) -> (..., 4)."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(angle / 2) / angle, with its Taylor expansion near zero
    safe = np.where(angle > 1e-8, angle, 1.0)
    k = np.where(angle > 1e-8, np.sin(half) / safe, 0.5 - angle * angle / 48.0)
    return np.concatenate([np.cos(half), k * rotvec], axis=-1)


__all__ = ['quat_conj', 'quat_mul', 'rotvec_to_quat']
