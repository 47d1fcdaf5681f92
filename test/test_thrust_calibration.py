"""Hover-throttle calibration recovers a known vehicle's hover throttle from noisy data."""
import numpy as np
import pytest

from coni_tracker.frames import GRAVITY, rpy_to_rot
from coni_tracker.px4.calibration import fit_hover_throttle


def synthetic_flight(hover_true=0.43, lag=0.03, noise=0.02, seed=1, duration=30.0):
    """Throttle x(t) at 100 Hz, state at 50 Hz: T = g x(t - lag) / hover_true along z_B."""
    rng = np.random.default_rng(seed)
    t_cmd = np.arange(0.0, duration, 0.01)
    x = hover_true * (1.0 + 0.15 * np.sin(1.3 * t_cmd) + 0.05 * np.sin(7.0 * t_cmd))
    dt = 0.001
    t = np.arange(0.0, duration, dt)
    roll, pitch = 0.2 * np.sin(0.7 * t), 0.15 * np.cos(0.4 * t)
    R = np.array([rpy_to_rot(r, p, 0.3) for r, p in zip(roll, pitch, strict=True)])
    T = GRAVITY * np.interp(t - lag, t_cmd, x) / hover_true
    a = T[:, None] * R[:, :, 2] - np.array([0.0, 0.0, GRAVITY])
    v = np.cumsum(a, axis=0) * dt
    keep = slice(None, None, 20)
    v_meas = v[keep] + noise * rng.standard_normal(v[keep].shape)
    return t_cmd, x, t[keep], v_meas, R[keep]


@pytest.mark.parametrize('hover_true', [0.3, 0.43, 0.6])
def test_recovers_the_hover_throttle_and_the_lag(hover_true):
    fit = fit_hover_throttle(*synthetic_flight(hover_true=hover_true))
    assert fit.hover_throttle == pytest.approx(hover_true, rel=0.02)
    assert abs(fit.lag - 0.03) <= 0.015
    assert fit.samples > 1000


def test_too_little_data_is_an_error():
    t_cmd, x, t, v, R = synthetic_flight(duration=0.5)
    with pytest.raises(ValueError, match='too little data'):
        fit_hover_throttle(t_cmd, x, t, v, R)
