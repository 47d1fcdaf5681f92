"""Process set-up for real-time use: single-threaded BLAS, start-up work done before the loop.

The controller's matrices are small (<= 75 x 75); multi-threaded BLAS on them costs more in
thread hand-off than it gains, and on a loaded 2-core computer it was measured 7x slower
(scipy's DARE: 5.0 ms vs 0.7 ms). Entry points call `limit_blas_threads` and `die_with_parent`
once at start-up and `settle_before_loop` once the nodes are built; `run_realtime` puts every
thread of the process ahead of every normal process.
"""
import argparse
import ctypes
import gc
import inspect
import os
import signal
import sys
import threading

import numpy  # noqa: F401  (load numpy's and scipy's BLAS before limiting them)
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_info, threadpool_limits


def limit_blas_threads(n: int = 1) -> list[int]:
    """Limit every loaded BLAS/OpenMP pool of this process to `n` threads; returns the limits."""
    threadpool_limits(limits=n)
    return [pool['num_threads'] for pool in threadpool_info()]


def settle_before_loop() -> None:
    """What start-up would otherwise leave to the first control ticks, done once the nodes
    are built: collect once and move every object alive now (modules, message classes, the
    nodes) to the permanent generation (`gc.freeze`), so later collections scan only what the
    loop allocates (a full collection of a ROS process's start-up heap takes 20-50 ms on a
    2-core x86 computer, several ticks); and fill `inspect`'s module cache, which rclpy's
    logger walks at its first message (0.1 s)."""
    inspect.getframeinfo(inspect.currentframe())
    gc.collect()
    gc.freeze()


RT_PRIORITY_MAX = 98
"""Highest SCHED_FIFO priority a node may take: 99 is left to the kernel's own watchdogs."""


def add_rt_priority_argument(parser, whose: str = 'every thread (callbacks, middleware)') -> None:
    """`--rt-priority N` (0..RT_PRIORITY_MAX, default 0: the normal policy) on `parser`: the
    option of every node process and of the launcher that passes it on."""
    def priority(text: str) -> int:
        value = int(text)
        if not 0 <= value <= RT_PRIORITY_MAX:
            raise argparse.ArgumentTypeError(f'{value} is not in [0, {RT_PRIORITY_MAX}]')
        return value
    parser.add_argument('--rt-priority', type=priority, default=0, metavar='N',
                        help=f'run {whose} under SCHED_FIFO at priority N, ahead of every normal '
                             f'process (1..{RT_PRIORITY_MAX}; needs root, CAP_SYS_NICE or an '
                             'rtprio limit; default 0: the normal policy)')


def run_realtime(priority: int) -> int:
    """Run every thread of this process under SCHED_FIFO at `priority` (1..RT_PRIORITY_MAX);
    returns how many threads were moved.

    A thread then runs the moment it is ready (a timer due, a message in), ahead of every
    normal process however busy the computer is, and keeps the CPU until it waits again. All
    threads, not only the executor's: a message reaches a callback through the middleware's
    receive threads, and a receive thread left at the normal policy would wait for a CPU
    behind the other processes while the executor's timers go on. Threads started later
    inherit the policy. Raises PermissionError without root, CAP_SYS_NICE or an rtprio limit
    (limits.conf) of at least `priority`."""
    if not 1 <= priority <= RT_PRIORITY_MAX:
        raise ValueError(f'real-time priority {priority}: not in [1, {RT_PRIORITY_MAX}]')
    param = os.sched_param(priority)
    os.sched_setscheduler(0, os.SCHED_FIFO, param)        # the caller first: refusals raise
    moved = 1
    own = threading.get_native_id()
    for name in os.listdir('/proc/self/task'):
        tid = int(name)
        if tid == own:
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            moved += 1
        except ProcessLookupError:                       # the thread ended meanwhile
            pass
    return moved


FASTDDS_TRANSPORTS_ENV = 'FASTDDS_BUILTIN_TRANSPORTS'
REALTIME_TRANSPORTS = 'UDPv4'
_FASTDDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def realtime_transports() -> str | None:
    """Before rclpy.init in a process that will run under SCHED_FIFO: Fast DDS (the Jazzy
    default middleware) on its UDP transport only, unless FASTDDS_BUILTIN_TRANSPORTS is set
    already; returns the transports chosen, None when nothing was changed (another
    middleware, or the user's own choice).

    Fast DDS's shared-memory transport shares ports and segments between processes under
    inter-process locks; a process at the normal policy that holds one while it waits for a
    CPU stalls the real-time process that needs it (publish calls of a SCHED_FIFO node
    blocked for a third of a second while other ROS processes started beside busy loops;
    none on UDP: `benchmarks/bench_dds_stall.py`). Loopback UDP costs a few tens of
    microseconds per message at the controller's rates."""
    if os.environ.get('RMW_IMPLEMENTATION', '') not in _FASTDDS_RMWS or \
            FASTDDS_TRANSPORTS_ENV in os.environ:
        return None
    os.environ[FASTDDS_TRANSPORTS_ENV] = REALTIME_TRANSPORTS
    return REALTIME_TRANSPORTS


PARENT_ENV = 'CONI_TRACKER_PARENT_PID'
"""Set by `coni_tracker.tools.launcher.ProcessGroup` for the node processes it starts."""
_PR_SET_PDEATHSIG = 1


def die_with_parent() -> bool:
    """In a process started by a ProcessGroup (PARENT_ENV set), have the kernel send SIGTERM
    when the parent dies, however it dies (SIGKILL included), and exit now if it is gone
    already; True when armed. Linux only (prctl); elsewhere, and without PARENT_ENV, nothing."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith('linux'):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return False
    if str(os.getppid()) != parent:          # the parent died before the prctl
        os._exit(0)
    return True
