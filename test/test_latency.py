"""Latency compensation: the forward propagation over the setpoints in flight (eqs. 3.1, 1.9)."""
import numpy as np
from scipy.spatial.transform import Rotation

from coni_tracker.config import ControllerConfig
from coni_tracker.frames import E3, GRAVITY
from coni_tracker.latency import LatencyPredictor
from coni_tracker.mpc import discretize, platform_model
from coni_tracker.types import Setpoint

DT = 0.01


def _step_model(omega_G):
    cfg = ControllerConfig()
    m = platform_model(np.atleast_2d(omega_G), np.zeros((1, 3)), np.array([0.0, 0.0, GRAVITY]),
                       None, cfg.scheduling, True)
    A, B, c, _ = discretize(m, DT)
    return A[0], B[0], c[0]


def test_zero_latency_changes_nothing_and_the_newest_setpoint_acts():
    lp = LatencyPredictor(0.1, DT)
    lp.record(Setpoint(0.0, 9.0, np.ones(3)), 9.0 * E3)
    lp.record(Setpoint(0.01, 11.0, np.zeros(3)), 11.0 * E3)
    x, R = np.arange(6.0), Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()
    x2, R2 = lp.predict(x, R, *_step_model(np.zeros(3)), np.zeros(3), 0)
    assert x2 is x and R2 is R and lp.acting_thrust(0) == 11.0
    assert lp.acting_thrust(1) == 9.0 and lp.acting_thrust(5) == 9.0   # padded history
    assert lp.steps(0.034) == 3 and lp.steps(1.0) == lp.n_max == 10 and lp.steps(-1.0) == 0


def test_body_rate_that_follows_the_platform_holds_the_relative_attitude():
    """Eq. (1.9): omega_A = R_A_G omega_G gives d/dt R_G_A = 0; without it A turns by -omega_G."""
    omega_G = np.array([0.0, 0.3, 1.5])
    R0 = Rotation.from_rotvec([0.2, -0.1, 0.4]).as_matrix()
    follow = LatencyPredictor(0.1, DT)
    still = LatencyPredictor(0.1, DT)
    for k in range(5):
        follow.record(Setpoint(k * DT, 9.81, R0.T @ omega_G), 9.81 * E3)
        still.record(Setpoint(k * DT, 9.81, np.zeros(3)), 9.81 * E3)
    n = follow.steps(0.04)
    assert n == 4 and follow.acting_thrust(n) == 9.81
    model = _step_model(omega_G)
    _, R_f = follow.predict(np.zeros(6), R0, *model, omega_G, n)
    _, R_s = still.predict(np.zeros(6), R0, *model, omega_G, n)
    np.testing.assert_allclose(R_f, R0, atol=1e-12)
    expected = Rotation.from_rotvec(-omega_G * 4 * DT).as_matrix() @ R0
    np.testing.assert_allclose(R_s, expected, atol=1e-12)


def test_translation_is_the_model_driven_by_the_thrust_along_the_predicted_axis():
    """Level hover thrust at rest in a still G keeps [p, v]; 2 m/s^2 extra lifts by a t^2 / 2."""
    lp = LatencyPredictor(0.1, DT)
    for _ in range(4):
        lp.record(Setpoint(0.0, GRAVITY + 2.0, np.zeros(3)), (GRAVITY + 2.0) * E3)
    x0 = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    x, _ = lp.predict(x0, np.eye(3), *_step_model(np.zeros(3)), np.zeros(3), 3)
    t = 3 * DT
    np.testing.assert_allclose(x[:3], [0.0, 0.0, 1.5 + 0.5 * 2.0 * t * t], atol=1e-9)
    np.testing.assert_allclose(x[3:], [0.0, 0.0, 2.0 * t], atol=1e-9)
