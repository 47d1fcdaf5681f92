"""The unscented Kalman filter of the paper's eqs. (2.6)-(2.9), additive noise, batched.

Merwe's scaled sigma points (eq. 2.6), the unscented transform (eqs. 2.7-2.8) and the update
(eq. 2.9), owned here rather than subclassed from a library: the platform UKF
(`coni_tracker.ukf`) draws its sigma points from a Cholesky factor it already holds, applies
its models to all sigma points in one call and conditions the predicted covariance, which a
library filter's `predict` / `update` would not let it do without replacing both and writing
the library's private state. test/test_unscented.py checks it step by step against filterpy's
`UnscentedKalmanFilter` with `MerweScaledSigmaPoints` on the same model.
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from coni_tracker.linalg import solve_right_spd


def merwe_weights(n: int, alpha: float, beta: float, kappa: float) -> tuple:
    """(Wm, Wc, scale) of Merwe's scaled sigma points for dimension n (eq. 2.6):
    lambda = alpha^2 (n + kappa) - n, Wm_0 = lambda / (n + lambda),
    Wc_0 = Wm_0 + 1 - alpha^2 + beta, Wm_i = Wc_i = 1 / (2 (n + lambda)), and
    scale = sqrt(n + lambda), the factor of P's square root in the points."""
    lam = alpha ** 2 * (n + kappa) - n
    Wm = np.full(2 * n + 1, 0.5 / (n + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (n + lam)
    Wc[0] = Wm[0] + 1.0 - alpha ** 2 + beta
    return Wm, Wc, math.sqrt(n + lam)


def unscented_transform(sigmas, Wm, Wc, noise_cov) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (2.7)-(2.8): mean sum_i Wm_i X_i and covariance sum_i Wc_i (X_i - x)(X_i - x)' +
    noise of sigma points X (rows)."""
    x = Wm @ sigmas
    y = sigmas - x
    return x, (y.T * Wc) @ y + noise_cov


class UnscentedFilter:
    """x, P with additive process noise Q and measurement noise R.

    fx(sigmas (2n+1, n), dt) -> (2n+1, n) and hx(sigmas) -> (2n+1, m) take every sigma
    point at once; sqrt(P) returns an upper factor S (S' S = P); condition(P) returns the
    predicted P made symmetric positive definite (the caller's repair; it may cache P's
    factor for `sqrt`). `prior(dt, Q)` computes a prediction without changing the filter,
    so that it can be made ahead of the measurement and handed to `predict`.
    """

    def __init__(self, n: int, fx: Callable, hx: Callable, sqrt: Callable,
                 condition: Callable, alpha: float, beta: float, kappa: float) -> None:
        self.fx, self.hx, self.sqrt, self.condition = fx, hx, sqrt, condition
        self.Wm, self.Wc, self._scale = merwe_weights(n, alpha, beta, kappa)
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.Q = np.eye(n)
        self.R: np.ndarray | None = None
        self.sigmas_f: np.ndarray | None = None      # the predicted state's sigma points

    def sigma_points(self, x, P) -> np.ndarray:
        """Eq. (2.6): x, x + U_k, x - U_k, U = sqrt(n + lambda) S with S' S = P (rows U_k)."""
        n = x.shape[0]
        U = self._scale * self.sqrt(P)
        X = np.empty((2 * n + 1, n))
        X[0] = x
        np.add(x, U, out=X[1:n + 1])
        np.subtract(x, U, out=X[n + 1:])
        return X

    def prior(self, dt: float, Q) -> tuple:
        """(x, P, sigma points) predicted over dt with process noise Q (eqs. 2.7-2.8)."""
        sigmas = self.fx(self.sigma_points(self.x, self.P), dt)
        x, P = unscented_transform(sigmas, self.Wm, self.Wc, Q)
        P = self.condition(P)
        return x, P, self.sigma_points(x, P)

    def predict(self, dt: float | None = None, prior: tuple | None = None) -> None:
        """The time update over dt with self.Q, or the `prior` computed earlier for this
        state, dt and Q."""
        self.x, self.P, self.sigmas_f = prior or self.prior(dt, self.Q)

    def update(self, z) -> None:
        """Eq. (2.9) on the predicted sigma points: K = Pxz S^-1 by a Cholesky solve (S is
        SPD: R is), x += K (z - z_pred), P -= K S K'."""
        sigmas_h = self.hx(self.sigmas_f)
        zp, S = unscented_transform(sigmas_h, self.Wm, self.Wc, self.R)
        Pxz = ((self.sigmas_f - self.x) * self.Wc[:, None]).T @ (sigmas_h - zp)
        K = solve_right_spd(Pxz, S)
        self.x = self.x + K @ (np.asarray(z, dtype=float) - zp)
        self.P = self.P - K @ (S @ K.T)
