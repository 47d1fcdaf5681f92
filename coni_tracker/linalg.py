"""Numerics on the per-step paths: small dense linear algebra by direct LAPACK calls, and the
finiteness check of incoming data.

numpy's `linalg` functions cost ~12 us per call on 9x9 (a 2-core x86 machine), mostly wrapper
overhead; the LAPACK routine itself takes ~2 us.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack


def upper_cholesky(M) -> np.ndarray:
    """Upper S with S' S = M (dpotrf). Raises LinAlgError if M is not positive definite or
    not finite."""
    S, info = lapack.dpotrf(M)
    if info != 0 or not np.isfinite(S).all():
        raise np.linalg.LinAlgError('matrix is not positive definite or not finite')
    return S


def solve_right_spd(B, S) -> np.ndarray:
    """B S^-1 for symmetric positive definite S (dposv); B (m, n) or (n,). Falls back to the
    pseudo-inverse if S is not positive definite."""
    X, info = lapack.dposv(S, B.T)[1:]
    return X.T if info == 0 else B @ np.linalg.pinv(S)


def finite(*values) -> bool:
    """True if every value of every argument (numbers, arrays or sequences) is finite: their
    sum is (NaN and inf propagate; a sum that overflows is refused too: values near the
    dtype's maximum, 1.8e308 for float64, 3.4e38 for float32). One sum per argument: cheaper
    than np.isfinite on 3-vectors."""
    total = 0.0
    for v in values:          # Python floats: inf - inf is NaN without numpy's warning
        total += v if isinstance(v, float) else float(v.sum() if isinstance(v, np.ndarray)
                                                      else np.sum(v))
    return math.isfinite(total)
