"""Rotation helpers against scipy and the ENU/FLU <-> NED/FRD conventions."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coni_tracker import frames

RNG = np.random.default_rng(0)


def test_cross_matches_numpy_for_single_and_broadcast_shapes():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(2, 7, 3))
    for x, y in ((a[0], b[0]), (a, b), (a, b[0]), (a[0], b), (a[None], b[:, None])):
        np.testing.assert_allclose(frames.cross(x, y), np.cross(x, y), atol=1e-14)
    assert frames.cross([1, 0, 0], [0, 1, 0]).tolist() == [0.0, 0.0, 1.0]     # lists, ints


def test_skew_is_cross_product_and_vee_inverts_it():
    a, b = RNG.normal(size=(2, 5, 3))
    np.testing.assert_allclose(np.einsum('nij,nj->ni', frames.skew(a), b), np.cross(a, b))
    np.testing.assert_allclose(frames.vee(frames.skew(a)), a)


def test_quaternion_matrix_round_trip_matches_scipy():
    r = Rotation.random(20, random_state=1)
    q = frames.rot_to_quat(r.as_matrix())
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(frames.quat_to_rot(q), r.as_matrix(), atol=1e-12)


def test_single_rotation_paths_match_scipy_including_half_turns():
    """quat_to_rot / rot_to_quat write out the single case; it must equal scipy's batch path."""
    half_turns = [np.diag(d) for d in ([1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0])]
    near = [Rotation.from_rotvec(a * np.pi * (1 - 1e-9)).as_matrix()
            for a in np.eye(3)] + [Rotation.from_rotvec(np.ones(3) / np.sqrt(3) * np.pi)
                                   .as_matrix()]
    R = np.concatenate([Rotation.random(300, random_state=5).as_matrix(),
                        [np.eye(3), *half_turns, *near]])
    q_batch = frames.rot_to_quat(R)
    for Ri, qi in zip(R, q_batch, strict=True):
        q = frames.rot_to_quat(Ri)
        assert q[0] >= 0.0 and np.linalg.norm(q) == pytest.approx(1.0)
        if qi[0] > 1e-6:                     # w = 0: q and -q are both valid
            np.testing.assert_allclose(q, qi, atol=1e-12)
        np.testing.assert_allclose(frames.quat_to_rot(q), Ri, atol=1e-12)
    q = np.array([2.0, 0.1, -0.4, 0.3])       # not unit: both paths normalise
    np.testing.assert_allclose(frames.quat_to_rot(q), frames.quat_to_rot(q[None])[0],
                               atol=1e-15)


def test_hamilton_product_composes_rotations():
    ra, rb = Rotation.random(2, random_state=2)
    qa, qb = frames.rot_to_quat(ra.as_matrix()), frames.rot_to_quat(rb.as_matrix())
    np.testing.assert_allclose(frames.quat_to_rot(frames.quat_multiply(qa, qb)),
                               (ra * rb).as_matrix(), atol=1e-12)


def test_rpy_is_zyx():
    r = frames.rpy_to_rot(0.1, -0.2, 0.3)
    np.testing.assert_allclose(frames.rot_to_rpy(r), [0.1, -0.2, 0.3])
    assert frames.yaw_of(frames.rpy_to_rot(0, 0, 0.7)) == pytest.approx(0.7)


def test_enu_ned_and_flu_frd():
    np.testing.assert_allclose(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(frames.ned_to_enu(frames.enu_to_ned([1.0, 2.0, 3.0])), [1, 2, 3])
    np.testing.assert_allclose(frames.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    # heading east in ENU (yaw 0) is heading 90 deg (east) in NED
    q_ned = frames.attitude_flu_enu_to_frd_ned([1.0, 0, 0, 0])
    np.testing.assert_allclose(Rotation.from_quat(q_ned[[1, 2, 3, 0]]).as_euler('ZYX'),
                               [np.pi / 2, 0, 0], atol=1e-12)
    q = frames.rot_to_quat(Rotation.random(random_state=3).as_matrix())
    back = frames.attitude_frd_ned_to_flu_enu(frames.attitude_flu_enu_to_frd_ned(q))
    np.testing.assert_allclose(frames.quat_to_rot(back), frames.quat_to_rot(q), atol=1e-12)


def test_invalid_quaternion_raises():
    with pytest.raises(ValueError):
        frames.quat_normalize([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        frames.quat_normalize([np.nan, 0.0, 0.0, 1.0])


def test_rotvec_to_rot_is_the_matrix_exponential():
    from scipy.spatial.transform import Rotation

    from coni_tracker.frames import rotvec_to_rot
    for v in ([0.1, -0.2, 0.3], [0.0, 0.0, 0.0], [1e-8, 2e-8, 0.0], [2.0, -1.0, 0.5],
              [0.0, 3.1, 0.0]):
        np.testing.assert_allclose(rotvec_to_rot(v), Rotation.from_rotvec(v).as_matrix(),
                                   atol=1e-12)


def test_quaternion_product_conjugate_and_rotation_vector_match_scipy():
    rng = np.random.default_rng(1)
    qs = frames.rot_to_quat(Rotation.random(6, random_state=3).as_matrix())
    a, b = qs[:3], qs[3:]
    expect = frames.rot_to_quat(frames.quat_to_rot(a) @ frames.quat_to_rot(b))
    for got in (frames.quat_multiply(a, b),                                  # broadcast
                np.array([frames.quat_multiply(x, y) for x, y in zip(a, b, strict=True)])):
        got = np.where(got[:, :1] < 0, -got, got)
        np.testing.assert_allclose(got, expect, atol=1e-12)
    np.testing.assert_allclose(frames.quat_multiply(a[0], frames.quat_conjugate(a[0])),
                               [1, 0, 0, 0], atol=1e-15)
    rv = rng.normal(size=(5, 3))
    got = frames.rotvec_to_quat(rv)
    got = np.where(got[:, :1] < 0, -got, got)
    np.testing.assert_allclose(got, frames.rot_to_quat(Rotation.from_rotvec(rv).as_matrix()),
                               atol=1e-12)
    np.testing.assert_allclose(frames.rotvec_to_quat(np.zeros(3)), [1, 0, 0, 0])


def test_zyx_rotation_and_quaternion_match_scipy_for_arrays_and_scalars():
    rng = np.random.default_rng(2)
    rpy = rng.uniform(-1.2, 1.2, size=(6, 3))
    expect = Rotation.from_euler('ZYX', rpy[:, ::-1]).as_matrix()
    np.testing.assert_allclose(frames.rpy_to_rot(*rpy.T), expect, atol=1e-14)
    np.testing.assert_allclose(frames.rpy_to_rot(*rpy[0]), expect[0], atol=1e-14)
    np.testing.assert_allclose(frames.quat_to_rot(frames.rpy_to_quat(*rpy.T)), expect,
                               atol=1e-14)
