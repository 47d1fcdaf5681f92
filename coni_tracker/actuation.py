"""Online identification of the vehicle's body-rate response: the setpoint-to-actuation delay.

Between a setpoint and the vehicle's motion stand the link, the autopilot's rate loop and the
motors. From the commanded body rates (each setpoint at its control tick) and the measured ones
(the vehicle's gyro, at their sample times), resampled on the control grid dt, the estimator
fits per roll and pitch axis a first-order response with dead time, as an output-error model:

    y[k+1] = a y[k] + (1 - a) c[k - n],   a = e^(-dt / tau),   w ~ g y (+ the initial decay)

simulated from the commands alone for every dead time n = 0..n_max and time constant tau on a
grid, the gain g by least squares, and keeps the pair of the least residual over both axes.
(An equation-error fit, w[k+1] regressed on w[k] and c, is biased in closed loop, where the
commands depend on the rates, and by a second-order rate loop.) The effective delay of such a
response is its mean delay, n dt + tau: what a predictor that takes the setpoints as flown at
once has to bridge (`latency.py`). A fit is made once per `period` over the last `window` of
samples, only when the commands move (their standard deviation above `MIN_EXCITATION`) and the
fit explains most of the response (R^2 >= `MIN_R2`); accepted fits are averaged with weight
`gain`.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np
from scipy.signal import lfilter

MIN_EXCITATION = 0.05
"""[rad/s] standard deviation of the commanded roll and pitch rates a fit needs."""
MIN_R2 = 0.8
"""Share of the measured rates' variance a fit must explain to be taken."""
TAU_GRID = np.geomspace(0.005, 0.4, 24)
"""[s] the time constants tried (9 % apart)."""
WARM_UP = 1.0
"""[s] of commands filtered before the window, so that the model's state has settled."""


class ActuationEstimator:
    """The mean delay of the body-rate response (see the module docstring); `delay` [s] is
    None until the first accepted fit."""

    def __init__(self, dt: float, window: float = 4.0, period: float = 2.0,
                 max_delay: float = 0.15, gain: float = 0.3):
        self.dt, self.window, self.period, self.gain = dt, window, period, gain
        self.n_max = max(1, round(max_delay / dt))
        span = window + max_delay + 1.0
        self._commands: deque[tuple[float, float, float]] = deque(maxlen=round(span / dt) + 2)
        self._measured: deque[tuple[float, float, float]] = deque(maxlen=round(4 * span / dt))
        self._next_fit: float | None = None
        self.delay: float | None = None
        """Mean delay n dt + tau of the response [s], averaged over the accepted fits."""
        self.dead_time = self.tau = self.r2 = float('nan')
        """The last accepted fit's n dt [s], tau [s] and R^2."""
        self.fits = self.rejected = 0

    def command(self, t: float, rates_A) -> None:
        """A setpoint's body rates (FLU) [rad/s] at its control tick t [s]."""
        self._commands.append((t, float(rates_A[0]), float(rates_A[1])))

    def measurement(self, t: float, rates_A) -> None:
        """The vehicle's measured body rates (FLU) [rad/s] at their sample time t [s]."""
        if not self._measured or t > self._measured[-1][0]:
            self._measured.append((t, float(rates_A[0]), float(rates_A[1])))

    def update(self, now: float) -> bool:
        """Fit when due; True when a fit was accepted."""
        if self._next_fit is None:
            self._next_fit = now + self.window
        if now < self._next_fit:
            return False
        self._next_fit = now + self.period
        fit = self._fit()
        if fit is None:
            self.rejected += 1
            return False
        n, tau, r2 = fit
        self.dead_time, self.tau, self.r2 = n * self.dt, tau, r2
        mean_delay = n * self.dt + tau
        self.delay = mean_delay if self.delay is None else (
            self.delay + self.gain * (mean_delay - self.delay))
        self.fits += 1
        return True

    def _fit(self):
        """(n, tau, R^2) of the best dead time over the window, or None."""
        if len(self._measured) < 10 or len(self._commands) < self.n_max + 10:
            return None
        cmd = np.array(self._commands)
        meas = np.array(self._measured)
        t_end = min(cmd[-1, 0], meas[-1, 0])
        grid = np.arange(t_end - self.window, t_end, self.dt)
        lead = self.n_max + round(WARM_UP / self.dt)     # the filters settle before the window
        if grid[0] - lead * self.dt < cmd[0, 0] or grid[0] < meas[0, 0]:
            return None
        # commands hold until the next one, on the grid from `lead` periods before the window
        full = np.concatenate([grid[0] + self.dt * np.arange(-lead, 0), grid])
        index = np.searchsorted(cmd[:, 0], full + 1e-9, side='right') - 1
        c = cmd[np.maximum(index, 0), 1:]
        if c[lead:].std(axis=0).min() < MIN_EXCITATION:
            return None
        w = np.stack([np.interp(grid, meas[:, 0], meas[:, i]) for i in (1, 2)], axis=1)
        w_var = float(np.sum((w - w.mean(axis=0)) ** 2))
        w_sq = np.sum(w * w, axis=0)

        def residuals(tau: float) -> np.ndarray:
            """Least residual per dead time n (n_max + 1,), the gain fitted per axis: the
            response to commands delayed by n is the undelayed response, delayed by n."""
            a = math.exp(-self.dt / tau)
            y = lfilter([0.0, 1.0 - a], [1.0, -a], c, axis=0)          # (lead + k, axis)
            total = np.zeros(self.n_max + 1)
            for i in (0, 1):
                yw = np.correlate(y[:, i], w[:, i], mode='valid')[::-1]    # shift 0..lead
                cum = np.concatenate([[0.0], np.cumsum(y[:, i] ** 2)])
                s = lead - np.arange(self.n_max + 1)                    # window starts
                yy = cum[s + len(grid)] - cum[s]
                total += w_sq[i] - yw[:self.n_max + 1] ** 2 / np.maximum(yy, 1e-12)
            return total

        best = None
        coarse = TAU_GRID[::3]
        for taus in (coarse, None):
            if taus is None:                        # refine around the coarse optimum
                k = int(np.searchsorted(TAU_GRID, best[2]))
                taus = TAU_GRID[max(k - 2, 0):k + 3]
            for tau in taus:
                res = residuals(float(tau))
                n = int(np.argmin(res))
                if best is None or res[n] < best[0]:
                    best = (float(res[n]), n, float(tau))
        residual, n, tau = best
        r2 = 1.0 - residual / w_var
        return (n, tau, r2) if r2 >= MIN_R2 else None


__all__ = ['ActuationEstimator']
