"""Frames and rotation helpers (numpy arrays, SI units).

Conventions: quaternions are `[w, x, y, z]` (scalar first, as in the paper, section 2.1);
`R_A_B` rotates vectors from frame B into frame A (`v_A = R_A_B @ v_B`); the world W is ENU
and bodies are FLU (REP-103). NED/FRD appear only at the MAVLink edge.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

GRAVITY = 9.80665
"""Standard gravity [m/s^2]."""

G_W = np.array([0.0, 0.0, -GRAVITY])
"""Gravity vector in the ENU world frame W [m/s^2]."""

E3 = np.array([0.0, 0.0, 1.0])

# ENU <-> NED (world) and FLU <-> FRD (body): both are the same involutive axis permutation
# for the world frame, and a flip of y and z for the body frame.
R_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
R_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def cross(a, b) -> np.ndarray:
    """a x b over the last axis of (..., 3) arrays, broadcasting like np.cross.

    Written out per component: for the single 3-vectors of the per-step paths np.cross costs
    ~15x more (55 us against 4 us on a 2-core x86 machine).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1:
        (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def skew(v) -> np.ndarray:
    """Skew-symmetric matrix [v x] with skew(a) @ b == cross(a, b); v has shape (..., 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def vee(m) -> np.ndarray:
    """Inverse of `skew` for the skew part of a (..., 3, 3) matrix."""
    m = np.asarray(m, dtype=float)
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2],
                           m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def quat_to_rot(q) -> np.ndarray:
    """Rotation matrix of quaternion q = [w, x, y, z], normalised (shape (..., 4) -> (..., 3, 3)).

    A single quaternion is written out (scipy's Rotation costs ~6x more for one: 51 against
    8 us on a 2-core x86 machine); batches go through scipy.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim > 1:
        return Rotation.from_quat(q[..., [1, 2, 3, 0]]).as_matrix()
    w, x, y, z = q
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return np.array([[1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
                     [s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)],
                     [s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)]])


def rot_to_quat(r) -> np.ndarray:
    """Unit quaternion [w, x, y, z] with non-negative w of rotation matrix r (..., 3, 3).

    A single matrix uses Shepperd's method (the largest of w, x, y, z from the diagonal, the
    rest from the off-diagonal terms; scipy's Rotation costs ~10x more for one); batches go
    through scipy.
    """
    r = np.asarray(r, dtype=float)
    if r.ndim > 2:
        xyzw = Rotation.from_matrix(r).as_quat()
        q = xyzw[..., [3, 0, 1, 2]]
        return np.where(q[..., :1] < 0.0, -q, q)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    trace = r00 + r11 + r22
    k = int(np.argmax((trace, r00, r11, r22)))
    if k == 0:
        t = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([0.25 * t, (r21 - r12) / t, (r02 - r20) / t, (r10 - r01) / t])
    elif k == 1:
        t = 2.0 * np.sqrt(1.0 + r00 - r11 - r22)
        q = np.array([(r21 - r12) / t, 0.25 * t, (r01 + r10) / t, (r02 + r20) / t])
    elif k == 2:
        t = 2.0 * np.sqrt(1.0 - r00 + r11 - r22)
        q = np.array([(r02 - r20) / t, (r01 + r10) / t, 0.25 * t, (r12 + r21) / t])
    else:
        t = 2.0 * np.sqrt(1.0 - r00 - r11 + r22)
        q = np.array([(r10 - r01) / t, (r02 + r20) / t, (r12 + r21) / t, 0.25 * t])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


def rotvec_to_rot(v) -> np.ndarray:
    """Rotation matrix exp([v x]) of one rotation vector v (3,) [rad] (Rodrigues' formula), in
    scalar arithmetic: the per-step paths call it for single vectors."""
    x, y, z = (float(c) for c in v)
    t2 = x * x + y * y + z * z
    if t2 < 1e-12:                       # second order: sin t / t ~ 1, (1 - cos t) / t^2 ~ 1/2
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    return np.array([[1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
                     [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
                     [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)]])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a (x) b of [w, x, y, z] quaternions, (..., 4) broadcast; two single
    quaternions take a scalar path (the simulator's per-sample calls)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape == b.shape == (4,):
        aw, ax, ay, az = a.tolist()
        bw, bx, by, bz = b.tolist()
        return np.array([aw * bw - ax * bx - ay * by - az * bz,
                         aw * bx + ax * bw + ay * bz - az * by,
                         aw * by - ax * bz + ay * bw + az * bx,
                         aw * bz + ax * by - ay * bx + az * bw])
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + cross(av, bv)
    return np.concatenate([w, v], axis=-1)


def quat_conjugate(q) -> np.ndarray:
    """[w, -x, -y, -z]: the inverse of a unit quaternion, (..., 4)."""
    return np.asarray(q, dtype=float) * _CONJUGATE


_CONJUGATE = np.array([1.0, -1.0, -1.0, -1.0])


def rotvec_to_quat(rotvec) -> np.ndarray:
    """[w, x, y, z] of the rotation vector (axis * angle), (..., 3) -> (..., 4)."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(angle / 2) / angle, with its Taylor expansion near zero
    safe = np.where(angle > 1e-8, angle, 1.0)
    k = np.where(angle > 1e-8, np.sin(half) / safe, 0.5 - angle * angle / 48.0)
    return np.concatenate([np.cos(half), k * rotvec], axis=-1)


def quat_normalize(q) -> np.ndarray:
    """q / |q|; raises ValueError for a zero or non-finite quaternion."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(n)) or np.any(n < 1e-9):
        raise ValueError(f'invalid quaternion {q}')
    return q / n


def rpy_to_rot(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): body (FLU) to parent (ENU) for Z-Y-X Euler angles;
    array arguments give (..., 3, 3)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1)], axis=-2)


def rpy_to_quat(roll, pitch, yaw) -> np.ndarray:
    """[w, x, y, z] of Rz(yaw) Ry(pitch) Rx(roll) (= qz (x) qy (x) qx); arrays give (..., 4)."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    return np.stack([cr * cp * cy + sr * sp * sy,
                     sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy], axis=-1)


def rot_to_rpy(r) -> np.ndarray:
    """[roll, pitch, yaw] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    yaw, pitch, roll = Rotation.from_matrix(np.asarray(r, dtype=float)).as_euler('ZYX')
    return np.array([roll, pitch, yaw])


def yaw_of(r) -> float:
    """Heading of the body x axis projected on the parent's x-y plane [rad]."""
    r = np.asarray(r, dtype=float)
    return float(np.arctan2(r[1, 0], r[0, 0]))


def enu_to_ned(v_enu) -> np.ndarray:
    """World vector ENU -> NED: (x, y, z) -> (y, x, -z)."""
    return np.asarray(v_enu, dtype=float) @ R_NED_ENU.T


def ned_to_enu(v_ned) -> np.ndarray:
    """World vector NED -> ENU (the same permutation)."""
    return np.asarray(v_ned, dtype=float) @ R_NED_ENU.T


def flu_to_frd(v_flu) -> np.ndarray:
    """Body vector FLU -> FRD: (x, y, z) -> (x, -y, -z)."""
    return np.asarray(v_flu, dtype=float) @ R_FRD_FLU.T


def frd_to_flu(v_frd) -> np.ndarray:
    """Body vector FRD -> FLU (the same flip)."""
    return np.asarray(v_frd, dtype=float) @ R_FRD_FLU.T


def attitude_flu_enu_to_frd_ned(q_enu_flu) -> np.ndarray:
    """Attitude quaternion body FLU -> world ENU  ==>  body FRD -> world NED.

    R_NED_FRD = R_NED_ENU @ R_ENU_FLU @ R_FLU_FRD.
    """
    r = R_NED_ENU @ quat_to_rot(q_enu_flu) @ R_FRD_FLU
    return rot_to_quat(r)


def attitude_frd_ned_to_flu_enu(q_ned_frd) -> np.ndarray:
    """Attitude quaternion body FRD -> world NED  ==>  body FLU -> world ENU."""
    r = R_NED_ENU @ quat_to_rot(q_ned_frd) @ R_FRD_FLU
    return rot_to_quat(r)
