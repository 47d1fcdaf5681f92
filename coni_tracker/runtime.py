"""Process set-up for real-time use: single-threaded BLAS.

The controller's matrices are small (<= 75 x 75); multi-threaded BLAS on them costs more in
thread hand-off than it gains, and on a loaded 2-core computer it was measured 7x slower
(scipy's DARE: 5.0 ms vs 0.7 ms). Entry points call this once at start-up.
"""
import numpy  # noqa: F401  (load numpy's and scipy's BLAS before limiting them)
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_info, threadpool_limits


def limit_blas_threads(n: int = 1) -> list[int]:
    """Limit every loaded BLAS/OpenMP pool of this process to `n` threads; returns the limits."""
    threadpool_limits(limits=n)
    return [pool['num_threads'] for pool in threadpool_info()]
