"""Benchmark: per-step compute of the onboard stack and closed-loop speed.

    python benchmarks/bench_controller.py [--scenario high_dynamic] [--repeat 3]

Prints, for the default config (Np = 60): the controller's compute per period (preprocess +
UKF + scheduling + MPC + mapping, i.e. everything between two setpoints) median / p99 / max in
ms; the part of it between the period's data and its setpoint (the IMU samples and `step`;
the QP is prepared after the setpoint, as mpc_node does); its MPC part,
OSQP iterations, and the realtime factor of a full closed-loop scenario (simulator included)
on one core. `--split` adds a pass with the main parts timed in the loop (mean ms per
step; the timers add a few percent). The first line holds host-speed yardsticks (seconds per
10^7 Python additions, microseconds per small numpy call): the same code's step time scales
with the small-numpy figure across hosts, so figures from different machines can be compared.
Current figures: docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import platform
import time
from unittest import mock

import numpy as np

from coni_tracker.runtime import limit_blas_threads


def host_reference() -> tuple[float, float]:
    """Host-speed yardsticks, best of 3: (s for 10^7 pure-Python additions, us per small-numpy
    call: np.cross of 3-vectors, np.clip, a 9x9 Cholesky; what the controller step is made of)."""
    x, y = np.array([0.1, 0.2, 0.3]), np.array([0.3, -0.1, 0.2])
    spd = np.eye(9) * 2.0 + 0.1
    py = small = float('inf')
    for _ in range(3):
        t0 = time.perf_counter()
        total = 0
        for i in range(10_000_000):
            total += i
        py = min(py, time.perf_counter() - t0)
        t0 = time.perf_counter()
        for _ in range(2000):
            np.cross(x, y)
            np.clip(x, 0.0, 0.2)
            np.linalg.cholesky(spd)
        small = min(small, (time.perf_counter() - t0) / 6000 * 1e6)
    return py, small


def split_parts():
    """(label, owner, attribute) of the parts `--split` times; indented labels are inside the
    one above them."""
    from coni_tracker import controller, mpc, preprocessing, scheduling, ukf
    from coni_tracker.mapping import SetpointMapper
    return [
        ('IMU path (per step: 2 samples)', controller.OnboardStack, 'on_imu'),
        ('  preprocessing', preprocessing.ImuPreprocessor, 'update'),
        ('  UKF filter update', ukf.PlatformUkf, '_filter_update'),
        ('UKF preview', ukf.PlatformUkf, 'preview'),
        ('relative-state filter', controller.CgsMpcController, '_filtered_state'),
        ('scheduling', scheduling.GainScheduler, 'next'),
        ('platform model', controller, 'platform_model'),
        ('MPC prepare (after the setpoint)', mpc.LtvMpc, 'prepare'),
        ('  discretisation', mpc, 'discretize'),
        ('  head condensing', mpc.LtvMpc, 'condense'),
        ('  head cost', mpc.LtvMpc, '_cost'),
        ('  held tail', mpc, '_tail_weight'),
        ('MPC finish (in the step)', mpc.LtvMpc, 'finish'),
        ('  direct solve', mpc.LtvMpc, '_direct'),
        ('  OSQP', mpc.LtvMpc, '_osqp'),
        ('mapping', SetpointMapper, 'map'),
    ]


@contextlib.contextmanager
def timed(parts, seconds: dict):
    """Patch each part with a wrapper that adds its wall time to seconds[label]."""
    def wrap(label, f):
        @functools.wraps(f)
        def timer(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                seconds[label] += time.perf_counter() - t0
        return timer

    with contextlib.ExitStack() as stack:
        for label, owner, name in parts:
            seconds[label] = 0.0
            stack.enter_context(mock.patch.object(owner, name, wrap(label, getattr(owner, name))))
        yield


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_dynamic')
    p.add_argument('--repeat', type=int, default=3)
    p.add_argument('--split', action='store_true', help='also time the main parts in the loop')
    args = p.parse_args()
    limit_blas_threads()
    from coni_tracker.config import ControllerConfig
    from coni_tracker.controller import OnboardStack
    from coni_tracker.types import ImuSample
    from sim_bridge.closed_loop import controller_for, run_closed_loop
    from sim_bridge.scenario import load_scenario
    from sim_bridge.simulator import Simulator

    scenario = load_scenario(args.scenario)
    cfg = controller_for(scenario, ControllerConfig())
    py_s, numpy_us = host_reference()
    print(f'machine: {platform.machine()}, python {platform.python_version()}, numpy '
          f'{np.__version__}; host reference: {py_s:.2f} s per 10^7 Python additions, '
          f'{numpy_us:.1f} us per small-numpy call')
    print(f'scenario {scenario.name}: {scenario.duration} s, Np={cfg.mpc.horizon}, '
          f'Nc={cfg.mpc.control_horizon}, IMU {scenario.imu.rate:g} Hz')

    # 1. controller compute per step, on a recorded message stream (simulator excluded)
    sim = Simulator(scenario)
    steps, sp = [], None
    msgs = sim.advance(None, 0.0)
    stack = OnboardStack(cfg, scenario.reference.position, scenario.reference.yaw)
    for _ in range(int(scenario.duration / cfg.mpc.dt)):
        steps.append(msgs)
        for m in msgs:
            (stack.on_imu if isinstance(m, ImuSample) else stack.on_relative_state)(m)
        sp = stack.step(sim.t)
        msgs = sim.advance(sp, cfg.mpc.dt)
    total, critical, mpc_ms, iters = [], [], [], []
    for _ in range(args.repeat):
        stack = OnboardStack(cfg, scenario.reference.position, scenario.reference.yaw)

        for k, batch in enumerate(steps):
            t0 = time.perf_counter()
            for m in batch:
                (stack.on_imu if isinstance(m, ImuSample) else stack.on_relative_state)(m)
            stack.step(k * cfg.mpc.dt)
            t1 = time.perf_counter()
            stack.controller.prepare()
            total.append(1e3 * (time.perf_counter() - t0))
            critical.append(1e3 * (t1 - t0))
            sol = stack.controller.report.solution
            if sol is not None:
                mpc_ms.append(sol.solve_ms)
                iters.append(sol.iterations)

    total = np.array(total[len(steps) // 20:])
    critical = np.array(critical[len(steps) // 20:])
    print(f'controller compute per period [ms]: median {np.median(total):.3f}  p99 '
          f'{np.percentile(total, 99):.3f}  max {total.max():.3f}  (n={len(total)})')
    print(f'  of which data -> setpoint (IMU samples + step): median {np.median(critical):.3f}  '
          f'p99 {np.percentile(critical, 99):.3f}; the rest is the next QP\'s preparation')
    print(f'  of which MPC (prepare + finish): median {np.median(mpc_ms):.3f}  p99 '
          f'{np.percentile(mpc_ms, 99):.3f}; OSQP iterations median {np.median(iters):.0f} '
          f'p99 {np.percentile(iters, 99):.0f}')

    if args.split:
        seconds: dict[str, float] = {}
        stack = OnboardStack(cfg, scenario.reference.position, scenario.reference.yaw)
        with timed(split_parts(), seconds):
            for k, batch in enumerate(steps):
                for m in batch:
                    (stack.on_imu if isinstance(m, ImuSample) else stack.on_relative_state)(m)
                stack.step(k * cfg.mpc.dt)
                stack.controller.prepare()
        print('in-loop split [mean ms per step]:')
        for label, value in seconds.items():
            print(f'  {label:34s} {1e3 * value / len(steps):.3f}')

    # 2. closed loop, simulator included
    t0 = time.perf_counter()
    result = run_closed_loop(scenario, ControllerConfig())
    wall = time.perf_counter() - t0
    print(f'closed loop {scenario.duration:.0f} s scenario: {wall:.2f} s wall, realtime factor '
          f'{scenario.duration / wall:.2f}x, rmse {100 * result.metrics["rmse"]:.2f} cm')


if __name__ == '__main__':
    main()
