"""Hover-throttle calibration from flight data: what normalized thrust really holds the vehicle.

The vehicle's specific force along its body z axis, T = (a_W - g_W) . z_B (from the velocity
the autopilot reports, differentiated with a Savitzky-Golay filter), is fitted against the
normalized thrust that was sent, x(t - lag), by the linear model of `ThrustModel`, T = k x
(least squares through the origin, the lag 0-100 ms chosen by the smallest residual). The
hover throttle is g / k. Drag along z_B is neglected (it is small near hover and averages out
over climbs and descents). Only the time the autopilot flew the commands counts (`windows`):
before OFFBOARD it holds with its own thrust, and those samples would bias the fit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from coni_tracker.frames import G_W, GRAVITY

MAX_TILT = 0.5          # rad, samples tilted further are left out (thrust mostly horizontal)
THROTTLE_RANGE = (0.05, 0.95)
SMOOTHING = 0.15        # s, Savitzky-Golay window of the velocity derivative
LAGS = np.arange(0.0, 0.1001, 0.005)   # s, command -> response delays tried


@dataclass(frozen=True)
class HoverFit:
    hover_throttle: float
    gain: float                 # k [m/s^2 per unit throttle]
    lag: float                  # s, command -> response delay that fits best
    residual_std: float         # m/s^2
    samples: int

    def describe(self) -> str:
        return (f'hover_throttle = {self.hover_throttle:.3f} (T = {self.gain:.2f} m/s^2 x '
                f'throttle, lag {1e3 * self.lag:.0f} ms, residual {self.residual_std:.2f} '
                f'm/s^2 over {self.samples} samples)')


def specific_thrust(t, v_W, R_W_B) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_uniform, T along z_B [m/s^2], cos tilt) on a uniform grid at the median sample period."""
    t = np.asarray(t, dtype=float)
    dt = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], dt)
    v = np.column_stack([np.interp(grid, t, v_W[:, i]) for i in range(3)])
    z = np.column_stack([np.interp(grid, t, R_W_B[:, i, 2]) for i in range(3)])
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    window = max(5, round(SMOOTHING / dt) | 1)
    a = savgol_filter(v, window, 2, deriv=1, delta=dt, axis=0)
    return grid, np.sum((a - G_W) * z, axis=1), z[:, 2]


def fit_hover_throttle(t_cmd, throttle_cmd, t_odom, v_W, R_W_B, windows=None,
                       lags=LAGS, min_samples: int = 100) -> HoverFit:
    """Fit T = k x(t - lag) (see the module docstring); ValueError if the data cannot tell.

    windows: [(t_start, t_end), ...] [s] the vehicle flew the commands in (default: all of
    the data)."""
    t_cmd = np.asarray(t_cmd, dtype=float)
    x_cmd = np.asarray(throttle_cmd, dtype=float)
    if len(t_cmd) < min_samples or len(t_odom) < min_samples:
        raise ValueError(f'too little data: {len(t_cmd)} commands, {len(t_odom)} states '
                         f'(need {min_samples} of each)')
    grid, thrust, cos_tilt = specific_thrust(t_odom, np.asarray(v_W, dtype=float),
                                             np.asarray(R_W_B, dtype=float))
    flown = np.ones(len(grid), dtype=bool) if windows is None else np.zeros(len(grid), bool)
    for t_start, t_end in windows or ():
        flown |= (grid >= t_start) & (grid <= t_end)
    best = None
    for lag in lags:
        inside = (grid - lag >= t_cmd[0]) & (grid - lag <= t_cmd[-1]) & \
            (cos_tilt > np.cos(MAX_TILT)) & flown
        x = np.interp(grid - lag, t_cmd, x_cmd)
        use = inside & (x > THROTTLE_RANGE[0]) & (x < THROTTLE_RANGE[1])
        if use.sum() < min_samples:
            continue
        xs, ts = x[use], thrust[use]
        k = float(xs @ ts / (xs @ xs))
        res = float(np.std(ts - k * xs))
        if best is None or res < best[2]:
            best = (k, float(lag), res, int(use.sum()))
    if best is None or best[0] <= 0.0:
        raise ValueError('no usable samples (throttle inside (0.05, 0.95), tilt < 0.5 rad, '
                         'commands overlapping the states, flown by the autopilot)')
    k, lag, res, n = best
    return HoverFit(hover_throttle=GRAVITY / k, gain=k, lag=lag, residual_std=res, samples=n)


__all__ = ['HoverFit', 'fit_hover_throttle', 'specific_thrust']
