"""Soak: the onboard core in lockstep with the simulator for a long run under random faults.

    python benchmarks/soak.py [--minutes 30] [--seed 0] [--scenario high_dynamic]

The scenario's UGV motion repeats for the whole run (high_dynamic returns to rest with no yaw
rate, so its segments chain). Between the simulator and the controller (`OnboardStack`) a
fault injector opens one fault at a time, at random, with quiet gaps of 2-6 s between them:

- blackout: no IMU, no relative state, or neither, for 0.2-2 s;
- loss: each message dropped with probability 0.3 for 3-10 s;
- burst: messages held back for 0.1-0.5 s, then delivered at once, in order;
- garbage: 1-20 random messages per tick (non-finite and absurd values, wrong shapes, stamps
  far off, wrong types) mixed into the valid stream for 1-3 s;
- clock jump: the time base of every stamp and of the control ticks jumps by +-(1-1000) s and
  stays there (a restarted or stepped clock).

It prints, per fault kind, how often it ran, the worst tracking error while it ran, and the
recovery after it ended: the time until the error is back within 10 cm (`--bound`), worst
case and median. Every setpoint is checked: an exception escaping the core, a non-finite
setpoint or one outside the vehicle's limits is counted (the run goes on). The last stdout
line is JSON with the same figures.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace as dc_replace

import numpy as np
from tqdm import tqdm

from coni_tracker.config import load_controller_config
from coni_tracker.controller import OnboardStack
from coni_tracker.frames import GRAVITY
from coni_tracker.params import to_dict
from coni_tracker.types import ImuSample, RelativeState
from sim_bridge.closed_loop import controller_for
from sim_bridge.scenario import from_mapping, load_scenario
from sim_bridge.simulator import Simulator

KINDS = ('blackout', 'loss', 'burst', 'garbage', 'clock jump')


def long_scenario(name: str, minutes: float):
    """`name` with its UGV segments repeated to fill `minutes`."""
    base = load_scenario(name)
    data = to_dict(base)
    reps = math.ceil(60.0 * minutes / base.duration)
    data['ugv']['segments'] = data['ugv']['segments'] * reps
    data['duration'] = 60.0 * minutes
    data['name'] = f'{base.name} x{reps}'
    return from_mapping(data)


def garbage_message(rng: np.random.Generator, t: float):
    """One random bad message (an IMU sample or a relative state)."""
    def value():
        return rng.choice([
            lambda: float(rng.choice([math.nan, math.inf, -math.inf, 1e300, -1e100])),
            lambda: [float(x) for x in rng.normal(0.0, 1e6, rng.integers(0, 6))],
            lambda: np.eye(3), lambda: 'x', lambda: None,
            lambda: [float(x) for x in rng.normal(0.0, 1.0, 3)]])()
    stamp = rng.choice([t, t + 1e6, t - 1e6, math.nan, t + float(rng.normal(0, 10))])
    if rng.random() < 0.5:
        return ImuSample(stamp, value(), value())
    return RelativeState(stamp, value(), value(), value())


class Faults:
    """The fault schedule and what it does to the stream of messages (see the docstring)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.kind: str | None = None
        self.until = 3.0                   # first fault after a quiet start
        self.detail = ''
        self.offset = 0.0                  # the clock jumps so far [s]
        self.held: list = []

    def update(self, t: float) -> tuple[str | None, str | None]:
        """(the fault that ended at t, the fault that started at t), None if none did."""
        if t < self.until:
            return None, None
        rng, ended = self.rng, self.kind
        if self.kind is not None:          # a quiet gap follows every fault
            self.kind, self.until = None, t + rng.uniform(2.0, 6.0)
            return ended, None
        self.kind = str(rng.choice(KINDS))
        length = {'blackout': (0.2, 2.0), 'loss': (3.0, 10.0), 'burst': (0.1, 0.5),
                  'garbage': (1.0, 3.0), 'clock jump': (0.0, 0.0)}[self.kind]
        self.until = t + rng.uniform(*length)
        if self.kind == 'blackout':
            self.detail = str(rng.choice(['imu', 'relative', 'both']))
        elif self.kind == 'clock jump':
            self.offset += float(rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(0.0, 3.0))
        return None, self.kind

    def deliver(self, msgs: list, t: float) -> list:
        """What reaches the controller of this tick's messages (stamps on the jumped clock)."""
        msgs = [dc_replace(m, t=m.t + self.offset) for m in msgs]
        kind, rng = self.kind, self.rng
        if kind == 'blackout':
            drop = {'imu': (ImuSample,), 'relative': (RelativeState,),
                    'both': (ImuSample, RelativeState)}[self.detail]
            return [m for m in msgs if not isinstance(m, drop)]
        if kind == 'loss':
            return [m for m in msgs if rng.random() >= 0.3]
        if kind == 'burst':
            self.held += msgs
            return []
        out, self.held = self.held + msgs, []
        if kind == 'garbage':
            for _ in range(int(rng.integers(1, 21))):
                out.insert(int(rng.integers(0, len(out) + 1)),
                           garbage_message(rng, t + self.offset))
        return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--minutes', type=float, default=30.0, help='simulated minutes (default 30)')
    p.add_argument('--seed', type=int, default=0, help='seed of the fault schedule')
    p.add_argument('--scenario', default='high_dynamic', help='scenario whose motion repeats')
    p.add_argument('--bound', type=float, default=0.10, help='recovered: error below [m]')
    args = p.parse_args(argv)
    if args.minutes <= 0:
        p.error('--minutes must be positive')
    scenario = long_scenario(args.scenario, args.minutes)
    cfg = controller_for(scenario, load_controller_config())
    sim, rng = Simulator(scenario), np.random.default_rng(args.seed)
    ref = scenario.reference
    stack = OnboardStack(cfg, ref.position, ref.yaw)
    faults = Faults(rng)
    dt, n = cfg.mpc.dt, round(scenario.duration / cfg.mpc.dt)
    stats = {k: {'runs': 0, 'worst_error_m': 0.0, 'recovery_s': []} for k in KINDS}
    escaped = bad_setpoints = unrecovered = 0
    open_kind, recovering = None, None          # (kind, since) of a fault waiting for recovery
    p_ref = np.asarray(ref.position)
    settled = []                                # errors outside faults and recoveries
    wall0 = time.perf_counter()
    msgs = sim.advance(None, 0.0)
    for _ in tqdm(range(n), desc='soak', unit='tick', mininterval=2.0, file=sys.stderr):
        t = sim.t
        ended, started = faults.update(t)
        if started:
            stats[started]['runs'] += 1
            if recovering is not None:
                unrecovered += 1               # the next fault came first
            open_kind, recovering = started, None
        if ended:
            open_kind, recovering = None, (ended, t)
        for m in faults.deliver(msgs, t):
            try:
                (stack.on_imu if isinstance(m, ImuSample) else stack.on_relative_state)(m)
            except Exception:
                escaped += 1
        truth = sim.truth()
        stack.controller.set_body_rates(truth.t + faults.offset, truth.uav.omega_A)
        try:
            sp = stack.step(t + faults.offset)
        except Exception:
            escaped += 1
            sp = stack.controller.mapper.hold(t, GRAVITY)
        if not cfg.vehicle.admits(sp.thrust, sp.rates_A):
            bad_setpoints += 1
            sp = stack.controller.mapper.hold(t, GRAVITY)
        sp = dc_replace(sp, t=t)                # the simulator's own time base
        err = float(np.linalg.norm(truth.p_G_A - p_ref))
        if open_kind is not None:
            s = stats[open_kind]
            s['worst_error_m'] = max(s['worst_error_m'], err)
        elif recovering is not None:
            kind, since = recovering
            stats[kind]['worst_error_m'] = max(stats[kind]['worst_error_m'], err)
            if err < args.bound:
                stats[kind]['recovery_s'].append(t - since)
                recovering = None
        else:
            settled.append(err)
        msgs = sim.advance(sp, dt)
    wall = time.perf_counter() - wall0
    summary = {}
    print(f'soak: {scenario.name}, {args.minutes:g} simulated min in {wall / 60:.1f} wall min, '
          f'seed {args.seed}')
    print(f'{"fault":12s} {"runs":>5s} {"worst error":>12s} {"recovery median":>16s} '
          f'{"recovery max":>13s}')
    for kind, s in stats.items():
        rec = s['recovery_s']
        summary[kind] = {'runs': s['runs'], 'worst_error_m': s['worst_error_m'],
                         'recovery_median_s': float(np.median(rec)) if rec else None,
                         'recovery_max_s': float(np.max(rec)) if rec else None}
        print(f'{kind:12s} {s["runs"]:5d} {100 * s["worst_error_m"]:9.1f} cm '
              f'{np.median(rec) if rec else float("nan"):14.2f} s '
              f'{np.max(rec) if rec else float("nan"):11.2f} s')
    settled_rmse = float(np.sqrt(np.mean(np.square(settled)))) if settled else float('nan')
    print(f'exceptions escaping the core: {escaped}; setpoints non-finite or out of limits: '
          f'{bad_setpoints}; faults followed by another before recovery: {unrecovered}; '
          f'RMSE outside faults and recoveries: {100 * settled_rmse:.2f} cm')
    print(json.dumps({'minutes': args.minutes, 'seed': args.seed, 'wall_s': wall,
                      'ticks': n, 'escaped': escaped, 'bad_setpoints': bad_setpoints,
                      'unrecovered': unrecovered, 'settled_rmse_m': settled_rmse,
                      'faults': summary}))
    return 0 if escaped == bad_setpoints == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
