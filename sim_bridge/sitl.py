"""coni-tracker-sitl: a PX4 SITL stand-in, one simulated UAV behind a Px4Endpoint in real time.

    coni-tracker-sitl [--url udpout:127.0.0.1:14540] [--hover-throttle 0.5]
                      [--scenario px4_drive] [--realtime-factor 1] [--loss-action hold]

A standalone process (no ROS) for the hybrid job (`coni-tracker-demo --mavlink URL`) when PX4
SITL is not available: it integrates one `UavModel` (the scenario's `uav:` section) at its
`physics_rate` on the wall clock, with ground contact (`UavModel.ground_contact`, ground plane
z = 0), and puts it behind `Px4Endpoint` on `--url` (by default where PX4 SITL's offboard link
sends: the companion listens with udpin:127.0.0.1:14540). It starts on the ground at its local
origin (yaw 0, i.e. facing east = the scenario's world frame W), disarmed, in AUTO.LOITER.

    sitl = Sitl(load_scenario('px4_drive').uav, url, hover_throttle=0.49)
    sitl.advance(now, wall)        # poll the link, integrate up to `now`, send telemetry
    sitl.run(stop)                 # the same on the wall clock until stop() is true
    sitl.close()

Time: `now` = simulated seconds since start = `realtime_factor` x wall seconds since start;
telemetry `time_boot_ms` and every endpoint timer (offboard stream, loss, land detector) use
it, HEARTBEAT the wall clock. The endpoint's command (setpoint in OFFBOARD, its own hold or
land controller otherwise, zero thrust disarmed) is re-evaluated at `control_rate` and at the
first step after a new setpoint, and held between (PX4's rate loop runs at a few hundred Hz).
docs/px4_endpoint.md lists how this differs from PX4 SITL.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time

import numpy as np

from sim_bridge.px4_endpoint import LOSS_ACTIONS, Px4Endpoint
from sim_bridge.uav import UavModel

DEFAULT_URL = 'udpout:127.0.0.1:14540'
MAX_LAG = 0.5
"""Simulated seconds the integration may fall behind `now` before it skips ahead (counted)."""


class Sitl:
    """One UAV with ground contact behind a Px4Endpoint (see the module docstring).

    `t` is the integrated simulated time [s], `uav` the UavModel, `endpoint` the Px4Endpoint;
    `skipped` counts the times the integration fell more than MAX_LAG behind and jumped.
    """

    def __init__(self, uav_cfg, url: str = DEFAULT_URL, *, hover_throttle: float = 0.5,
                 realtime_factor: float = 1.0, loss_action: str = 'hold',
                 control_rate: float = 250.0, log=None):
        if not realtime_factor > 0.0:
            raise ValueError(f'realtime_factor {realtime_factor}: must be positive')
        self.uav = UavModel(uav_cfg, np.zeros(3), np.zeros(3), (1.0, 0.0, 0.0, 0.0),
                            np.zeros(3), 0.0)
        self.h = 1.0 / uav_cfg.physics_rate
        self.control_every = max(1, round(uav_cfg.physics_rate / control_rate))
        self.realtime_factor = float(realtime_factor)
        self.endpoint = Px4Endpoint(url, hover_throttle=hover_throttle, start_armed=False,
                                    start_mode='AUTO.LOITER', ground_z=0.0,
                                    loss_action=loss_action)
        self.t = 0.0
        self.steps = 0
        self.skipped = 0
        self._log = log or (lambda text: None)
        self._state = (self.endpoint.mode, self.endpoint.armed)

    def advance(self, now: float, wall: float | None = None) -> None:
        """Read the link, integrate from `t` up to `now` [s], then send telemetry when due."""
        ep = self.endpoint
        fresh = bool(ep.poll(now, wall))        # a new setpoint is flown from the next step
        if now - self.t > MAX_LAG:
            self.skipped += 1
            self._log(f'{now:8.3f} s: {now - self.t:.2f} s behind the clock, skipping ahead')
            self.t = now - self.h
        uav = self.uav
        while self.t + self.h <= now + 1e-9:
            if fresh or self.steps % self.control_every == 0:
                cmd = ep.command(self.t, uav.truth())
                uav.set_command(cmd.thrust, cmd.rates_A)
                self._report()
                fresh = False
            uav.step(self.h)
            uav.ground_contact(0.0)
            self.steps += 1
            self.t += self.h
        ep.send_telemetry(self.t, uav.truth())
        self._report()

    def _report(self) -> None:
        ep = self.endpoint
        state = (ep.mode, ep.armed)
        if state != self._state:
            self._state = state
            z = self.uav.pose()[0][2]
            self._log(f'{self.t:8.3f} s: {ep.mode}, {"armed" if ep.armed else "disarmed"} '
                      f'(z {z:.2f} m)')

    def run(self, stop, tick: float = 0.002) -> None:
        """advance() every `tick` wall seconds on the wall clock until stop() is true."""
        wall0 = time.monotonic()
        while not stop():
            wall = time.monotonic()
            self.advance((wall - wall0) * self.realtime_factor, wall)
            time.sleep(max(0.0, tick - (time.monotonic() - wall)))

    def close(self) -> None:
        self.endpoint.close()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='coni-tracker-sitl', description=__doc__.splitlines()[0])
    p.add_argument('--url', default=DEFAULT_URL,
                   help=f'the endpoint\'s MAVLink connection (default {DEFAULT_URL}, like PX4 '
                        'SITL\'s offboard link)')
    p.add_argument('--hover-throttle', type=float, default=0.5,
                   help='the vehicle\'s true hover throttle, reported as MPC_THR_HOVER '
                        '(default 0.5)')
    p.add_argument('--scenario', default='px4_drive',
                   help='scenario YAML or shipped name whose uav: section is flown '
                        '(default px4_drive: PX4 SITL\'s SIH quadrotor as measured)')
    p.add_argument('--realtime-factor', type=float, default=1.0,
                   help='simulated seconds per wall second (default 1); match sim_node\'s')
    p.add_argument('--loss-action', choices=tuple(LOSS_ACTIONS), default='hold',
                   help='offboard-loss failsafe (COM_OBL_RC_ACT): hold or land (default hold)')
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from coni_tracker.params import ConfigError
    from sim_bridge.scenario import load_scenario
    try:
        cfg = load_scenario(args.scenario).uav
        if not 0.0 < args.hover_throttle < 1.0:
            raise ValueError(f'--hover-throttle {args.hover_throttle}: must lie in (0, 1)')
        if not args.realtime_factor > 0.0 or not math.isfinite(args.realtime_factor):
            raise ValueError(f'--realtime-factor {args.realtime_factor}: must be positive')
    except (ConfigError, ValueError) as exc:
        print(f'coni-tracker-sitl: error: {exc}', file=sys.stderr)
        return 2

    def log(text: str) -> None:
        print(f'coni-tracker-sitl: {text}', flush=True)

    stop = {'signal': None}

    def on_signal(signum, frame):
        stop['signal'] = signum
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    sitl = Sitl(cfg, args.url, hover_throttle=args.hover_throttle,
                realtime_factor=args.realtime_factor, loss_action=args.loss_action,
                log=log)
    log(f'{args.url}, hover throttle {args.hover_throttle:g}, physics '
        f'{cfg.physics_rate:g} Hz, realtime factor {args.realtime_factor:g}: on the ground, '
        f'{sitl.endpoint.mode}, disarmed')
    from coni_tracker.runtime import limit_blas_threads, settle_before_loop
    limit_blas_threads()
    settle_before_loop()
    try:
        sitl.run(lambda: stop['signal'] is not None)
    finally:
        sitl.close()
    p = sitl.uav.pose()[0]
    why = signal.Signals(stop['signal']).name if stop['signal'] else 'error'
    ep = sitl.endpoint
    log(f'stopped at {sitl.t:.2f} s ({why}): {ep.mode}, {"armed" if ep.armed else "disarmed"}, '
        f'p_W ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m, {sitl.skipped} skips, '
        f'{ep.counters["setpoints accepted"]} setpoints')
    return 0


if __name__ == '__main__':
    sys.exit(main())
