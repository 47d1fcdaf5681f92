"""Online estimate of a sensor's white-noise level from second differences of its samples.

For z_k = s(t_k) + n_k with white n (std sigma) sampled every h, the second difference
d_k = z_k - 2 z_{k-1} + z_{k-2} has variance 6 sigma^2 plus (h^2 s'')^2: at 100-200 Hz the
signal part is orders of magnitude below the noise, so mean(d^2) / 6 estimates sigma^2 without
any model of the motion. The estimate starts as a running mean (the prior sigma0 is replaced
by the first samples); after `warmup` samples each contribution is clipped at `clip` times the
running estimate, so single large d_k from steps in the signal (a UGV launching) barely move it.
"""
from __future__ import annotations

import math

import numpy as np


class NoiseMonitor:
    """Running white-noise std of a vector signal (mean over its components)."""

    def __init__(self, sigma0: float, tau_s: float = 2.0, clip: float = 9.0,
                 max_ratio: float = 1.2):
        self.var = sigma0 ** 2
        self.tau_s = tau_s
        self.clip = clip
        self.max_ratio = max_ratio
        self._hist: list[tuple[float, list[float]]] = []
        self.samples = 0
        self.warmup = 20

    @property
    def sigma(self) -> float:
        return math.sqrt(self.var)

    def update(self, t: float, z: np.ndarray) -> None:
        """Add a sample; irregular spacing (ratio of intervals > max_ratio) restarts the triple.

        Scalar code on the few components (numpy's per-call cost dominates at length 3); up to
        8 components the sum runs in numpy's order, so results are np.mean's to the bit."""
        hist = self._hist
        hist.append((t, np.asarray(z, dtype=float).ravel().tolist()))
        if len(hist) > 3:
            hist.pop(0)
        if len(hist) < 3:
            return
        (t0, z0), (t1, z1), (t2, z2) = hist
        h0, h1 = t1 - t0, t2 - t1
        if not (h0 > 0.0 and h1 > 0.0) or max(h0, h1) > self.max_ratio * min(h0, h1):
            del hist[:-1]
            return
        sq = 0.0
        for y0, y1, y2 in zip(z0, z1, z2, strict=True):
            d = y2 - 2.0 * y1 + y0
            sq += d * d
        v = sq / len(z2) / 6.0
        # a plain running mean until tau_s worth of samples is in (fast, unbiased start-up),
        # then the exponential average with outliers clipped
        a = max(1.0 / (self.samples + 1), 1.0 - math.exp(-h1 / self.tau_s))
        if self.samples >= self.warmup:
            v = min(v, self.clip * self.var)
        self.var += a * (v - self.var)
        self.samples += 1

    def scale(self, sigma_nominal: float, lo: float = 0.25, hi: float = 100.0) -> float:
        """(sigma / sigma_nominal)^2, clipped: the factor on a nominal noise variance."""
        return min(max(self.var / sigma_nominal ** 2, lo), hi)
