"""The console-script body of every node: init, one executor, spin in slices, clean shutdown on
SIGINT/SIGTERM, an exit watchdog for a teardown stuck in rclpy or DDS.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from coni_tracker.nodes.params import StartupError


def make_executor(context=None):
    """rclpy's EventsExecutor (rclpy.experimental: callbacks dispatched from middleware events,
    far less Python per message than the SingleThreadedExecutor)."""
    from rclpy.experimental.events_executor import EventsExecutor
    return EventsExecutor(context=context)


def process_args(prog: str, args=None, add=None) -> argparse.Namespace:
    """The node process's own command-line arguments (outside --ros-args): `--rt-priority N`
    (every thread of the process under SCHED_FIFO at N once the nodes are built, `run_realtime`;
    0: the normal policy) and what `add(parser)` declares."""
    from coni_tracker.runtime import add_rt_priority_argument
    p = argparse.ArgumentParser(prog=prog, epilog='ROS arguments follow --ros-args.')
    add_rt_priority_argument(p)
    if add is not None:
        add(p)
    argv = remove_ros_args(sys.argv if args is None else args)
    return p.parse_args(argv[1:])


def run(node_factory, args=None, name: str | None = None,
        options: argparse.Namespace | None = None) -> int:
    """The console-script body: init, build the node(s), spin, clean shutdown on SIGINT/SIGTERM.

    `node_factory()` returns one node or a list of them (one executor for all,
    `make_executor`). When the last node has a `finished` future (the
    simulator) the executor spins until it completes. SIGINT/SIGTERM end the spin (within
    SPIN_SLICE); the executor and the nodes are torn down before the context is shut down,
    so no callback runs on a dead context. Start-up errors (bad parameter, bad config) are
    logged as FATAL without a traceback under `name` (default: the factory's NODE_NAME);
    exit code 2. `options` are the process's own arguments (`process_args`; default: parsed
    from `args`).
    """
    from coni_tracker.runtime import (
        die_with_parent,
        limit_blas_threads,
        realtime_transports,
        run_realtime,
        settle_before_loop,
    )
    logger = name or getattr(node_factory, 'NODE_NAME', 'coni_tracker')
    if options is None:
        options = process_args(f'{logger}_node' if name is None else name, args)
    die_with_parent()
    transports = realtime_transports() if options.rt_priority else None
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stopping = StopRequest()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stopping.on_signal)
    cleaned_up = _start_exit_watchdog(rclpy.get_default_context(), logger, stopping)
    limit_blas_threads()
    executor = make_executor()
    nodes = []
    code = 0
    try:
        built = node_factory()
        nodes = list(built) if isinstance(built, (list, tuple)) else [built]
        for node in nodes:
            executor.add_node(node)
        settle_before_loop()
        if options.rt_priority:
            try:
                threads = run_realtime(options.rt_priority)
                rclpy.logging.get_logger(logger).info(
                    f'callbacks and middleware ({threads} threads) under SCHED_FIFO at '
                    f'priority {options.rt_priority}'
                    + (f', Fast DDS on {transports} only' if transports else ''))
            except PermissionError:
                rclpy.logging.get_logger(logger).warning(
                    f'--rt-priority {options.rt_priority} refused (needs root, CAP_SYS_NICE or '
                    'an rtprio limit): the normal scheduling policy')
        spin(executor, getattr(nodes[-1], 'finished', None), stopping)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, ParameterException) as exc:
        rclpy.logging.get_logger(logger).fatal(str(exc))
        code = 2
    except Exception:
        if rclpy.ok() and not stopping.requested:
            raise
        # a signal during start-up, or the context shut down by another party: a clean stop
    finally:
        stopping.requested = True
        ignore_signals()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        cleaned_up.set()
    return code


SHUTDOWN_GRACE = 3.0
"""Wall seconds a process may take to finish after it was asked to stop (signal, end of the
run, context shut down) before it exits anyway: a teardown stuck in rclpy or DDS must not
keep the process."""


class StopRequest:
    """A stop asked for by a signal. The handler only sets a flag: it runs between two
    bytecodes of whatever the main thread is doing, so a handler that took a lock (as
    threading.Event.set does) could wait forever for the lock held by the code it
    interrupted, a second signal arriving inside the first one's Event.set. The spin loop and
    the exit watchdog poll the flag."""

    def __init__(self):
        self.requested = False

    def on_signal(self, signum, frame) -> None:
        self.requested = True


def _start_exit_watchdog(context, logger: str, stopping: StopRequest) -> threading.Event:
    """A thread that exits the process with 0 if it still runs SHUTDOWN_GRACE after
    `stopping` was set or `context` shut down and the returned event is not set (set it when
    the clean-up is done). The node's work is over by then, and the clean-up ignores further
    signals. Says so on stderr, without the logging machinery, which the stuck code may
    hold."""
    cleaned_up = threading.Event()

    def watch() -> None:
        while context.ok() and not stopping.requested:
            if cleaned_up.wait(0.25):
                return
        if not cleaned_up.wait(SHUTDOWN_GRACE):
            os.write(2, f'[WARN] [{logger}]: still running {SHUTDOWN_GRACE:g} s after '
                        f'the stop (stuck in rclpy or DDS): exiting\n'.encode())
            os._exit(0)
    threading.Thread(target=watch, name='exit-watchdog', daemon=True).start()
    return cleaned_up


SPIN_SLICE = 0.25
"""Wall seconds per spin call of `spin` (how soon a shutdown is noticed at the latest)."""


def spin(executor, future=None, stopping: StopRequest | None = None) -> None:
    """Spin until `future` completes (None: until shutdown) or `stopping` is set, in slices
    of SPIN_SLICE.

    The slices matter for the EventsExecutor of rclpy 7.1: its `spin()` and an unbounded
    `spin_until_future_complete` neither return on SIGINT/SIGTERM nor sleep while idle.
    """
    future = future if future is not None else Future()
    while not future.done() and not (stopping is not None and stopping.requested):
        executor.spin_until_future_complete(future, timeout_sec=SPIN_SLICE)
        if not executor.context.ok():
            raise ExternalShutdownException()


def spin_for(executor, seconds: float) -> None:
    """Run callbacks for `seconds` of wall time (works for both executors of `make_executor`;
    the EventsExecutor of rclpy 7.1 has no working `spin_once`)."""
    executor.spin_until_future_complete(Future(), timeout_sec=seconds)


def ignore_signals() -> None:
    """While shutting down, a second Ctrl-C or SIGTERM must not interrupt the clean-up."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
