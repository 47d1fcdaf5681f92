"""The relative-state filter's own Kalman filter against filterpy's KalmanFilter (the
reference of the same linear equations, H = [I 0]): the same x and P at every step."""
import numpy as np
import pytest

filterpy = pytest.importorskip('filterpy.kalman')

from coni_tracker.config import RelativeFilterConfig  # noqa: E402
from coni_tracker.relative_filter import RelativeStateFilter  # noqa: E402


def test_it_matches_filterpys_kalman_filter_step_by_step():
    cfg = RelativeFilterConfig()
    ours = RelativeStateFilter(cfg)
    dt = 0.01
    A = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    B = np.vstack([0.5 * dt ** 2 * np.eye(3), dt * np.eye(3)])
    c = np.concatenate([np.zeros(3), dt * np.array([0.0, 0.0, -0.1])])
    rng = np.random.default_rng(5)
    p, v = np.array([0.5, -0.3, 2.0]), np.array([0.1, 0.0, -0.2])
    ours.reset(p, v)

    ref = filterpy.KalmanFilter(dim_x=9, dim_z=6)
    ref.x, ref.P = ours.kf.x.copy(), ours.kf.P.copy()
    ref.Q, ref.R = ours.kf.Q, ours.kf.R
    ref.H = np.hstack([np.eye(6), np.zeros((6, 3))])
    F = np.eye(9)
    F[:6, :6], F[:6, 6:] = A, B
    for k in range(200):
        u_G = rng.normal(0.0, 1.0, 3)
        ours.predict(A, B, c, u_G)
        ref.predict(u=np.concatenate([B @ u_G + c, np.zeros(3)]), B=np.eye(9), F=F)
        np.testing.assert_allclose(ours.kf.x, ref.x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ours.kf.P, ref.P, rtol=1e-10, atol=1e-14)
        z_p, z_v = p + rng.normal(0, cfg.sigma_pos, 3), v + rng.normal(0, cfg.sigma_vel, 3)
        ours.update(0.01 * k, z_p, z_v)
        ref.R = ours.kf.R                        # the online noise scaling (adaptive_noise)
        ref.update(np.concatenate([z_p, z_v]))
        np.clip(ref.x[6:], -cfg.d_max, cfg.d_max, out=ref.x[6:])
        np.testing.assert_allclose(ours.kf.x, ref.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ours.kf.P, 0.5 * (ref.P + ref.P.T), rtol=1e-8, atol=1e-14)
