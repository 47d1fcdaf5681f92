"""The owned unscented filter (coni_tracker.unscented) against filterpy's UnscentedKalmanFilter
with MerweScaledSigmaPoints, the reference implementation of the same equations (2.6-2.9), on
a nonlinear model: the same x and P after every predict and update."""
import numpy as np
import pytest
import scipy.linalg

filterpy = pytest.importorskip('filterpy.kalman')

from coni_tracker.unscented import UnscentedFilter, merwe_weights  # noqa: E402

N, M = 4, 2
ALPHA, BETA, KAPPA = 0.5, 2.0, 0.0


def fx_one(x, dt):
    """A pendulum-like nonlinear process."""
    return np.array([x[0] + dt * x[1], x[1] - dt * np.sin(x[0]) + dt * 0.1 * x[2] * x[3],
                     x[2] * (1.0 - 0.1 * dt), x[3] + dt * np.cos(x[2])])


def hx_one(x):
    return np.array([np.sin(x[0]) + x[2], x[1] * x[3]])


def test_merwe_weights_are_filterpys():
    ref = filterpy.MerweScaledSigmaPoints(N, alpha=ALPHA, beta=BETA, kappa=KAPPA)
    Wm, Wc, scale = merwe_weights(N, ALPHA, BETA, KAPPA)
    assert scale == pytest.approx(np.sqrt(ALPHA ** 2 * (N + KAPPA)))
    np.testing.assert_allclose(Wm, ref.Wm, rtol=1e-14)
    np.testing.assert_allclose(Wc, ref.Wc, rtol=1e-14)
    assert Wm.sum() == pytest.approx(1.0)


def test_predict_and_update_match_filterpy_step_by_step():
    rng = np.random.default_rng(3)
    Q = np.diag([1e-4, 2e-4, 1e-3, 5e-4])
    R = np.array([[0.02, 0.005], [0.005, 0.03]])
    x0 = np.array([0.3, -0.2, 1.0, 0.5])
    P0 = np.diag([0.1, 0.2, 0.05, 0.3])

    points = filterpy.MerweScaledSigmaPoints(N, alpha=ALPHA, beta=BETA, kappa=KAPPA)
    ref = filterpy.UnscentedKalmanFilter(dim_x=N, dim_z=M, dt=0.01, fx=fx_one, hx=hx_one,
                                         points=points)
    ref.x, ref.P, ref.Q, ref.R = x0.copy(), P0.copy(), Q, R

    ours = UnscentedFilter(
        N, fx=lambda X, dt: np.array([fx_one(x, dt) for x in X]),
        hx=lambda X: np.array([hx_one(x) for x in X]),
        sqrt=lambda P: scipy.linalg.cholesky(P, lower=False),
        condition=lambda P: 0.5 * (P + P.T), alpha=ALPHA, beta=BETA, kappa=KAPPA)
    ours.x, ours.P, ours.Q, ours.R = x0.copy(), P0.copy(), Q, R

    truth = x0.copy()
    for k in range(60):
        dt = 0.01 * (1 + k % 3)                 # uneven intervals
        truth = fx_one(truth, dt)
        z = hx_one(truth) + rng.normal(0.0, 0.1, M)
        ref.predict(dt=dt)
        ours.predict(dt)
        np.testing.assert_allclose(ours.x, ref.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ours.P, ref.P, rtol=1e-8, atol=1e-12)
        ref.update(z)
        ours.update(z)
        np.testing.assert_allclose(ours.x, ref.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ours.P, ref.P, rtol=1e-8, atol=1e-12)
    assert np.linalg.norm(ours.x - truth) < 0.5           # and it tracks


def test_a_prior_made_ahead_is_the_prediction():
    make = lambda: UnscentedFilter(  # noqa: E731
        N, fx=lambda X, dt: np.array([fx_one(x, dt) for x in X]),
        hx=lambda X: np.array([hx_one(x) for x in X]),
        sqrt=lambda P: scipy.linalg.cholesky(P, lower=False),
        condition=lambda P: P, alpha=ALPHA, beta=BETA, kappa=KAPPA)
    a, b = make(), make()
    Q = np.eye(N) * 1e-3
    a.Q = b.Q = Q
    prior = a.prior(0.02, Q)
    np.testing.assert_array_equal(a.x, np.zeros(N))        # prior() leaves the filter as it is
    a.predict(prior=prior)
    b.predict(0.02)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.P, b.P)
