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


def test_only_the_time_the_autopilot_flew_the_commands_counts():
    """Before engagement the autopilot holds with its own thrust while the commands wander."""
    hover_true, t_engaged = 0.43, 10.0
    t_cmd, x, t, v, R = synthetic_flight(hover_true=hover_true, lag=0.0, noise=0.0)
    held = t < t_engaged
    a_held = GRAVITY * R[held, :, 2] - np.array([0.0, 0.0, GRAVITY])    # T = g while held
    v = v.copy()
    v[held] = np.cumsum(a_held, axis=0) * 0.02
    x = np.where(t_cmd < t_engaged, 0.8, x)          # the controller's command, not flown
    biased = fit_hover_throttle(t_cmd, x, t, v, R)
    fit = fit_hover_throttle(t_cmd, x, t, v, R, windows=[(t_engaged + 0.5, np.inf)])
    assert fit.hover_throttle == pytest.approx(hover_true, rel=0.02)
    assert abs(biased.hover_throttle - hover_true) > 0.05


def test_no_flown_time_is_an_error():
    with pytest.raises(ValueError, match='flown by the autopilot'):
        fit_hover_throttle(*synthetic_flight(), windows=[(100.0, 200.0)])


def test_engagement_log_times_map_onto_stamp_time():
    from types import SimpleNamespace as NS

    from coni_tracker.tools.thrust_cal import engaged_windows

    def setpoint(stamp):
        sec = int(stamp)
        return NS(header=NS(stamp=NS(sec=sec, nanosec=round(1e9 * (stamp - sec)))))
    # log time = 1000 + 2 * stamp (a lockstep run at half speed)
    setpoints = [(1000.0 + 2.0 * s, setpoint(s)) for s in np.arange(0.0, 10.0, 0.01)]
    engaged = [(1001.0, NS(data=False)), (1004.0, NS(data=True)), (1010.0, NS(data=False)),
               (1012.0, NS(data=True))]
    windows = engaged_windows(engaged, setpoints)
    assert np.allclose(windows, [(2.0, 5.0), (6.0, 9.99)])
    assert engaged_windows([], setpoints) is None
