"""Tracking metrics of section 5.3 (and the settling time of 5.4.2) over recorded runs."""
from __future__ import annotations

import itertools

import numpy as np


def tracking_metrics(t, p_G_A, p_ref_G, u_G, violated, compute_ms, settle_band: float = 0.05,
                     events=()) -> dict:
    """Metrics of one closed-loop run.

    t (N,), p_G_A (N,3) true relative position, p_ref_G (3,) or (N,3), u_G (N,3) the MPC input,
    violated (N,) bool (constraint violated or solve failed), compute_ms (N,) controller time.
    `settle_time` is, over the given event times (e.g. UGV acceleration steps), the longest
    time after an event until the error is back inside `settle_band` for good (before the
    next event); 0 when it never leaves the band.
    """
    t = np.asarray(t, dtype=float)
    err = np.linalg.norm(np.asarray(p_G_A) - np.asarray(p_ref_G), axis=-1)
    half = len(err) // 2
    du = np.linalg.norm(np.diff(np.asarray(u_G), axis=0), axis=1)
    compute_ms = np.asarray(compute_ms, dtype=float)
    bounds = [*sorted(e for e in events if t[0] <= e < t[-1]), t[-1] + 1.0]
    settle = 0.0
    for start, stop in itertools.pairwise(bounds):
        window = (t >= start) & (t < stop)
        outside = window & (err > settle_band)
        if np.any(outside):
            settle = max(settle, float(t[outside][-1] - start))
    return {
        'rmse': float(np.sqrt(np.mean(err ** 2))),
        'ss_rmse': float(np.sqrt(np.mean(err[half:] ** 2))),
        'max_error': float(np.max(err)),
        'u_smoothness': float(np.mean(du)) if len(du) else 0.0,
        'violations': float(np.mean(np.asarray(violated, dtype=bool))),
        'solve_ms': {'median': float(np.median(compute_ms)),
                     'p99': float(np.percentile(compute_ms, 99))},
        'settle_time': settle,
    }
