"""Engagement and take-off: what the controller flies before and while it takes over.

An autopilot flies the companion's setpoints only while it is in its offboard mode and armed
(`engaged`); before that the vehicle may stand on the ground. PX4 wants a setpoint stream
before it enters OFFBOARD, so setpoints flow in every phase:

    idle      not engaged: on the ground (or not reported), a low setpoint without rates
              (takeoff.idle_thrust); in the air, a level hover holding the heading (what the
              vehicle flies if the autopilot engages before we learn of it). The MPC and its
              filters do not run: nothing integrates or saturates against a vehicle that does
              not fly the setpoints.
    spool     engaged on the ground (the autopilot reports landed): no roll or pitch rate, the
              yaw turning towards the reference yaw at takeoff.yaw_rate, the thrust ramping from
              idle to hover in takeoff.spool_time and on (up to vehicle.thrust_max) until
              lift-off: the vehicle climbed takeoff.liftoff_height above where it stood (an
              autopilot's land detector is no lift-off signal here: PX4's reports airborne
              as soon as the throttle exceeds MPC_MANTHR_MIN + 0.01 in rate control).
    approach  the MPC, started afresh, on a reference that moves along a minimum-jerk path from
              where it took over to the reference (peak speed takeoff.climb_speed), the yaw at
              takeoff.yaw_rate: climb-out after lift-off, or hand-over in the air.
    track     the MPC on the reference.

Without an autopilot that reports its state (`require_engagement` false: a simulator that flies
every setpoint) the supervisor starts in track. Leaving the engaged state (a pilot, a failsafe
or the landing took over) returns to idle.
"""
from __future__ import annotations

import math

import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.controller import CgsMpcController, StepReport
from coni_tracker.frames import E3, GRAVITY, quat_to_rot, yaw_of
from coni_tracker.types import Setpoint

PHASES = ('idle', 'spool', 'approach', 'track')
MIN_JERK_PEAK = 1.875
"""Peak speed of the minimum-jerk path (10 tau^3 - 15 tau^4 + 6 tau^5) per mean speed."""


def wrap(angle: float) -> float:
    """Angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quintic_path(p0, v0, p1, duration: float, t: float) -> np.ndarray:
    """The quintic from p0 with velocity v0 (and no acceleration) to p1 at rest, at time t in
    [0, duration] (clipped): the minimum-jerk path when v0 = 0."""
    if duration <= 0.0 or t >= duration:
        return np.array(p1, dtype=float)
    tau = max(t, 0.0) / duration
    D, V = np.asarray(p1) - np.asarray(p0), np.asarray(v0) * duration
    c3, c4, c5 = 10.0 * D - 6.0 * V, -15.0 * D + 8.0 * V, 6.0 * D - 3.0 * V
    return p0 + tau * (V + tau * tau * (c3 + tau * (c4 + tau * c5)))


class FlightSupervisor:
    """Runs `controller` once the autopilot flies its setpoints (see the module docstring).

    Feed `set_autopilot` with what the autopilot reports, `set_reference` with the target;
    call `step(t)` every control period instead of the controller's own step.
    """

    def __init__(self, controller: CgsMpcController, require_engagement: bool):
        self.controller = controller
        cfg: ControllerConfig = controller.cfg
        self.cfg, self.vehicle = cfg.takeoff, cfg.vehicle
        self.p_target = np.array(controller.p_ref, dtype=float)
        self.yaw_target = controller.yaw_ref
        self.engaged = not require_engagement
        self.landed: bool | None = None
        self.phase = 'idle' if require_engagement else 'track'
        self.report = StepReport(mode=self.phase)
        self._t0 = 0.0                       # start of the current phase
        self._p0 = self.p_target.copy()      # approach: where the path starts ...
        self._v0 = np.zeros(3)               # ... and its velocity there
        self._yaw0 = self.yaw_target         # spool, approach: heading the yaw ramp starts at
        self._z0 = 0.0                       # spool: height in G at engagement
        self._path_time = 0.0
        self._lead = 0.5 * cfg.mpc.horizon * cfg.mpc.dt
        """The MPC holds its reference over the horizon: it gets the path point this far ahead,
        so that it moves along the path instead of stopping at each point."""
        self._start_pending = False          # engaged: the phase starts at the next step
        self._now = 0.0                      # time of the latest step

    # -- inputs ---------------------------------------------------------------------------
    def set_autopilot(self, engaged: bool, landed: bool | None = None) -> None:
        """The autopilot's state: whether it flies our setpoints, whether it is on the ground
        (None: not reported)."""
        if landed is not None:
            self.landed = bool(landed)
        if engaged and not self.engaged:
            self._start_pending = True
        elif not engaged and self.engaged:
            self._enter('idle', 0.0)
        self.engaged = bool(engaged)

    def set_reference(self, p_ref_G, yaw_ref_G: float = 0.0) -> None:
        """The target; during the approach the path bends to it from where it is now."""
        if not self.controller.valid_reference(p_ref_G, yaw_ref_G):
            self.controller.rejected += 1
            return
        p = np.asarray(p_ref_G, dtype=float)
        if self.phase == 'approach':
            self._p0 = np.array(self.controller.p_ref, dtype=float)
            self._v0 = np.zeros(3)
            self._yaw0 = self.controller.yaw_ref
            self._t0 = self._now
            self._path_time = self._duration(p)
        self.p_target, self.yaw_target = p, float(yaw_ref_G)
        if self.phase == 'track':
            self.controller.set_reference(p, yaw_ref_G)

    # -- the step -------------------------------------------------------------------------
    def step(self, t: float) -> Setpoint:
        """One control period: the phase's setpoint (never non-finite)."""
        self._now = t
        if self._start_pending and self.controller.state is not None:
            self._start_pending = False        # (without a relative state: idle until one)
            self._engage(t)
        if self.phase == 'spool':
            self._check_liftoff(t)
        if self.phase == 'idle':
            return self._idle(t)
        if self.phase == 'spool':
            return self._spool(t)
        if self.phase == 'approach':
            self._follow_path(t)
        sp = self.controller.step(t)
        self.report = self.controller.report
        self.report.phase = self.phase
        return sp

    def _engage(self, t: float) -> None:
        rs = self.controller.state
        if self.landed:
            self._z0 = float(rs.p_G_A[2])
            self._yaw0 = yaw_of(quat_to_rot(rs.q_G_A))
            self._enter('spool', t)
        else:
            self._start_approach(t)

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self._t0 = phase, t
        if phase in ('idle', 'approach'):
            self.controller.reset()

    def _check_liftoff(self, t: float) -> None:
        rs = self.controller.state
        if rs is not None and float(rs.p_G_A[2]) - self._z0 >= self.cfg.liftoff_height:
            self._start_approach(t)

    def _start_approach(self, t: float) -> None:
        rs = self.controller.state           # (there is one: `step` engages only then)
        yaw = self._yaw_command(t) if self.phase == 'spool' else None
        self._enter('approach', t)
        self._v0 = np.zeros(3)
        self._p0 = np.array(rs.p_G_A, dtype=float)
        if yaw is not None:                  # lift-off: the climb the ramp started goes on
            self._v0 = np.array(rs.v_G_A, dtype=float)
        self._yaw0 = yaw if yaw is not None else yaw_of(quat_to_rot(rs.q_G_A))
        self._path_time = self._duration(self.p_target)

    def _duration(self, p_target: np.ndarray) -> float:
        distance = float(np.linalg.norm(p_target - self._p0))
        return MIN_JERK_PEAK * distance / self.cfg.climb_speed

    def _yaw_command(self, t: float) -> float:
        """The yaw ramp from _yaw0 to the target at takeoff.yaw_rate, started at _t0."""
        error = wrap(self.yaw_target - self._yaw0)
        turn = min(self.cfg.yaw_rate * (t - self._t0), abs(error))
        return wrap(self._yaw0 + math.copysign(turn, error))

    def _follow_path(self, t: float) -> None:
        elapsed = t - self._t0
        p = quintic_path(self._p0, self._v0, self.p_target, self._path_time,
                         elapsed + self._lead)
        yaw = self._yaw_command(t)
        if elapsed >= self._path_time and yaw == wrap(self.yaw_target):
            self.phase = 'track'
            p, yaw = self.p_target, self.yaw_target
        self.controller.set_reference(p, yaw)

    def _spool(self, t: float) -> Setpoint:
        hover = GRAVITY
        ramp = (hover - self.cfg.idle_thrust) / self.cfg.spool_time
        thrust = min(self.cfg.idle_thrust + ramp * (t - self._t0), self.vehicle.thrust_max)
        rs = self.controller.state
        yaw_rate = 0.0
        if rs is not None:
            error = wrap(self._yaw_command(t) - yaw_of(quat_to_rot(rs.q_G_A)))
            limit = self.vehicle.rate_max_yaw
            k_yaw = self.controller.mapper.k_att[2]    # the configured or capped yaw gain
            yaw_rate = min(max(k_yaw * error, -limit), limit)
        return self._fixed(t, thrust, yaw_rate)

    def _idle(self, t: float) -> Setpoint:
        rs = self.controller.state
        if self.landed is not False or rs is None:
            return self._fixed(t, self.cfg.idle_thrust, 0.0)
        R_G_A = quat_to_rot(rs.q_G_A)
        est = self.controller.platform
        omega_G = est.omega_G if est is not None else np.zeros(3)
        hover = GRAVITY * E3
        sp = self.controller.mapper.map(t, hover, R_G_A, omega_G, yaw_of(R_G_A)).setpoint
        self.report = StepReport(t=t, mode=self.phase, phase=self.phase)
        return sp

    def _fixed(self, t: float, thrust: float, yaw_rate: float) -> Setpoint:
        """A setpoint outside the MPC: thrust [m/s^2] and a yaw rate, no roll or pitch rate."""
        self.report = StepReport(t=t, mode=self.phase, phase=self.phase)
        return Setpoint(t, float(thrust), np.array([0.0, 0.0, float(yaw_rate)]))


__all__ = ['PHASES', 'FlightSupervisor', 'quintic_path', 'wrap']
