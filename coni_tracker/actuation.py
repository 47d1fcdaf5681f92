"""Online identification of the vehicle's body-rate response: the setpoint-to-actuation delay.

Between a setpoint and the vehicle's motion stand the link, the autopilot's rate loop and the
motors. From the commanded body rates (each setpoint at its control tick) and the measured ones
(the vehicle's gyro, at their sample times), resampled on the control grid dt, the estimator
fits per body axis of its group (roll and pitch together; yaw, a slower loop, on its own) the
impulse response h of the commands to the rates,

    w[k] = sum_{j=0}^{M-1} h_j c[k - j],   h_j >= 0      (a finite impulse response over M dt)

by non-negative least squares (a rate loop's response does not reverse: the constraint keeps
the gyro's noise out of the far taps, which the moment below weighs most). The mean delay of
the response is its first
moment, D = dt (sum j h_j / sum h_j - 1/2) (the half period is the zero-order hold's): what a
predictor that takes the setpoints as flown at once has to bridge (`latency.py`). It needs no
model order (PX4's rate loop is second order, a delay and a lag together), and it is not
biased in closed loop, where the commands depend on the rates, as long as the commands move
on their own too (the controller's response to the relative state does that).

A fit is made once per `period` over the last `window` of samples, only when the commands move
(their standard deviation above `MIN_EXCITATION`) and the impulse responses explain most of
the rates (R^2 >= `MIN_R2`) with a plausible gain; the estimate is the median of the last
`FITS` accepted fits (one bad window, e.g. a manoeuvre that saturates the rates, does not move
it).
"""
from __future__ import annotations

from collections import deque

import numpy as np
from scipy.optimize import nnls

MIN_EXCITATION = 0.05
"""[rad/s] standard deviation of the commanded rates (each axis of the group) a fit needs."""
MIN_R2 = 0.8
"""Share of the measured rates' variance a fit must explain to be taken ..."""
GAIN_RANGE = (0.5, 2.0)
"""... and the static gain sum h it must find (1: the rates follow the commands)."""
FITS = 5
"""Accepted fits the estimate is the median of."""


class _Ring:
    """The last `capacity` rows of width `width`, oldest first in `rows()` (numpy storage:
    the fit reads them without building arrays from Python tuples)."""

    def __init__(self, capacity: int, width: int):
        self._data = np.empty((capacity, width))
        self._next = self._size = 0

    def __len__(self) -> int:
        return self._size

    def append(self, row) -> None:
        self._data[self._next] = row
        self._next = (self._next + 1) % len(self._data)
        self._size = min(self._size + 1, len(self._data))

    def last(self) -> np.ndarray:
        return self._data[self._next - 1]

    def rows(self) -> np.ndarray:
        if self._size < len(self._data):
            return self._data[:self._size]
        return np.concatenate([self._data[self._next:], self._data[:self._next]])


class ActuationEstimator:
    """The mean delay of the body-rate response (see the module docstring); `delay` [s] is
    None until the first accepted fit."""

    def __init__(self, dt: float, axes: tuple[int, ...] = (0, 1), window: float = 4.0,
                 period: float = 2.0, max_delay: float = 0.5, phase: float = 0.0):
        """`axes`: the body axes (0 x roll, 1 y pitch, 2 z yaw) whose responses share one
        delay; `phase` [s]: the first fit comes `window` + `phase` after the first update
        (estimators side by side fit in different periods)."""
        self.dt, self.axes, self.window, self.period = dt, tuple(axes), window, period
        self.phase = phase
        self.taps = max(2, round(max_delay / dt))
        """M: the impulse response's length in periods (max_delay [s])."""
        span = window + max_delay + 1.0
        width = 1 + len(self.axes)             # (t, rates of the axes)
        self._commands = _Ring(round(span / dt) + 2, width)
        self._measured = _Ring(round(4 * span / dt), width)
        self._next_fit: float | None = None
        self.delay: float | None = None
        """Mean delay of the response [s], the median of the last accepted fits."""
        self._delays: deque[float] = deque(maxlen=FITS)
        self.last_delay = self.static_gain = self.r2 = float('nan')
        """The last accepted fit's mean delay [s], static gain and R^2."""
        self.fits = self.rejected = 0

    def command(self, t: float, rates_A) -> None:
        """A setpoint's body rates (FLU) [rad/s] at its control tick t [s]."""
        self._commands.append((t, *(rates_A[i] for i in self.axes)))

    def measurement(self, t: float, rates_A) -> None:
        """The vehicle's measured body rates (FLU) [rad/s] at their sample time t [s]."""
        if not self._measured or t > self._measured.last()[0]:
            self._measured.append((t, *(rates_A[i] for i in self.axes)))

    def update(self, now: float) -> bool:
        """Fit when due; True when a fit was accepted."""
        if self._next_fit is None:
            self._next_fit = now + self.window + self.phase
        if now < self._next_fit:
            return False
        self._next_fit = now + self.period
        fit = self._fit()
        if fit is None:
            self.rejected += 1
            return False
        self.last_delay, self.static_gain, self.r2 = fit
        self._delays.append(self.last_delay)
        self.delay = float(np.median(self._delays))
        self.fits += 1
        return True

    def _fit(self):
        """(mean delay, static gain, R^2) over the window, or None."""
        if len(self._measured) < 10 or len(self._commands) < self.taps + 10:
            return None
        cmd = self._commands.rows()
        meas = self._measured.rows()
        t_end = min(cmd[-1, 0], meas[-1, 0])
        grid = np.arange(t_end - self.window, t_end, self.dt)
        m = self.taps
        if grid[0] - m * self.dt < cmd[0, 0] or grid[0] < meas[0, 0]:
            return None
        # commands hold until the next one, on the grid from M periods before the window
        full = np.concatenate([grid[0] + self.dt * np.arange(-m, 0), grid])
        index = np.searchsorted(cmd[:, 0], full + 1e-9, side='right') - 1
        c = cmd[np.maximum(index, 0), 1:]
        if c[m:].std(axis=0).min() < MIN_EXCITATION:
            return None
        n_axes = len(self.axes)
        w = np.stack([np.interp(grid, meas[:, 0], meas[:, 1 + i]) for i in range(n_axes)],
                     axis=1)
        lags = np.arange(m)
        rows = m + np.arange(len(grid))[:, None] - lags[None, :]         # c[k - j]
        moments, gains, residual, total = [], [], 0.0, 0.0
        for i in range(n_axes):
            X = c[rows, i]                                                # (k, M)
            h, norm = nnls(X, w[:, i])
            residual += norm * norm
            total += float(np.sum((w[:, i] - w[:, i].mean()) ** 2))
            gains.append(float(h.sum()))
            moments.append(float(lags @ h))
        gain = sum(gains) / n_axes
        r2 = 1.0 - residual / total
        if r2 < MIN_R2 or not GAIN_RANGE[0] <= gain <= GAIN_RANGE[1]:
            return None
        delay = self.dt * (sum(moments) / sum(gains) - 0.5)
        return max(delay, 0.0), gain, r2


__all__ = ['ActuationEstimator']
