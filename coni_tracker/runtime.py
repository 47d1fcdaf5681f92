"""Process set-up for real-time use: single-threaded BLAS, a settled heap.

The controller's matrices are small (<= 75 x 75); multi-threaded BLAS on them costs more in
thread hand-off than it gains, and on a loaded 2-core computer it was measured 7x slower
(scipy's DARE: 5.0 ms vs 0.7 ms). Entry points call `limit_blas_threads` once at start-up
and `settle_heap` once the nodes are built.
"""
import gc

import numpy  # noqa: F401  (load numpy's and scipy's BLAS before limiting them)
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_info, threadpool_limits


def limit_blas_threads(n: int = 1) -> list[int]:
    """Limit every loaded BLAS/OpenMP pool of this process to `n` threads; returns the limits."""
    threadpool_limits(limits=n)
    return [pool['num_threads'] for pool in threadpool_info()]


def settle_heap() -> None:
    """Collect once and move every object alive now (modules, message classes, the nodes) to
    the permanent generation (`gc.freeze`): later collections scan only what the loop itself
    allocates. A full collection of a ROS process's start-up heap takes 20-50 ms on this
    class of computer, a stall of several control ticks."""
    gc.collect()
    gc.freeze()
