"""The autopilot's state from its telemetry, as sent (NED/FRD; the conversion to ENU/FLU is
the node's): ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ODOMETRY, EXTENDED_SYS_STATE into
`VehicleState`, and a simulated autopilot's ground truth (HIL_STATE_QUATERNION around its
GPS_GLOBAL_ORIGIN, `geo.py`) into `GroundTruth`.

ODOMETRY, when it arrives, alone gives the vehicle state; LOCAL_POSITION_NED with the latest
ATTITUDE_QUATERNION serve an autopilot without it. Sample times are on the `now` clock from
the autopilot's own stamps: `AutopilotClock` maps them onto the `wall` clock, and a sample's
time on the `now` clock is `now` less its age on `wall`. Ground truth carries no time: it is
stamped on arrival. A message with a non-finite value or a quaternion far from unit norm is
dropped and counted (`stats.bad_messages`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from coni_tracker.frames import quat_to_rot
from coni_tracker.px4 import mav
from coni_tracker.px4.clock import AutopilotClock
from coni_tracker.px4.geo import local_ned

mavlink = mav.mavlink


@dataclass
class VehicleState:
    """What the autopilot last told us (NED/FRD as received; None: not heard yet)."""
    heartbeat_t: float | None = None
    custom_mode: int = 0
    mode: str = 'UNKNOWN'
    armed: bool = False
    system_status: int = 0
    landed: bool | None = None            # EXTENDED_SYS_STATE (None: not reported)
    q_NED_FRD: np.ndarray | None = None
    rates_FRD: np.ndarray | None = None
    attitude_t: float | None = None       # sample time (now clock)
    p_NED: np.ndarray | None = None
    v_NED: np.ndarray | None = None
    position_t: float | None = None       # sample time (now clock)
    positions: int = 0                    # ODOMETRY or LOCAL_POSITION_NED messages taken
    odometry: bool = False                # ODOMETRY arrives: it alone gives the state

    @property
    def offboard(self) -> bool:
        return mav.px4_mode(self.custom_mode)[0] == mav.MAIN_OFFBOARD


@dataclass
class GroundTruth:
    """A simulated vehicle's true state (HIL_STATE_QUATERNION) in the autopilot's local NED
    frame, FRD body; None: not heard yet."""
    origin: tuple[float, float, float] | None = None      # GPS_GLOBAL_ORIGIN lat, lon, alt
    q_NED_FRD: np.ndarray | None = None
    rates_FRD: np.ndarray | None = None
    p_NED: np.ndarray | None = None
    v_NED: np.ndarray | None = None
    t: float | None = None                # arrival on the `now` clock
    samples: int = 0


class Telemetry:
    """The decoders of the state messages over one `vehicle` and one `truth`; `stats` is the
    bridge's `BridgeStats` (bad messages are counted there)."""

    def __init__(self, stats) -> None:
        self.stats = stats
        self.vehicle = VehicleState()
        self.truth = GroundTruth()
        self.clock = AutopilotClock()
        self.origin_wanted = False             # ground truth arrives, its origin not yet

    def handle(self, kind: str, now: float, wall: float, m) -> bool:
        """Take message `m` of type `kind` if it is a state message; False if it is not."""
        handler = self._HANDLERS.get(kind)
        if handler is None:
            return False
        handler(self, now, wall, m)
        return True

    def _on_attitude(self, now: float, wall: float, m) -> None:
        if self.vehicle.odometry:
            return
        q, rates = self._attitude(m.q1, m.q2, m.q3, m.q4, m)
        if q is None:
            return
        v = self.vehicle
        v.q_NED_FRD, v.rates_FRD = q, rates
        v.attitude_t = self.sample_time(m.time_boot_ms * 1e-3, now, wall)

    def _attitude(self, w, x, y, z, m):
        """(unit q, rates) of a message with a quaternion and roll/pitch/yawspeed, or (None,
        None) counted as bad."""
        q = np.array([w, x, y, z], dtype=float)
        rates = np.array([m.rollspeed, m.pitchspeed, m.yawspeed], dtype=float)
        n = float(np.linalg.norm(q))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(rates))) or not 0.5 < n < 2.0:
            self.stats.bad_messages += 1
            return None, None
        return q / n, rates

    def _on_local_position(self, now: float, wall: float, m) -> None:
        if self.vehicle.odometry:
            return
        p = np.array([m.x, m.y, m.z], dtype=float)
        vel = np.array([m.vx, m.vy, m.vz], dtype=float)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(vel))):
            self.stats.bad_messages += 1
            return
        v = self.vehicle
        v.p_NED, v.v_NED = p, vel
        v.position_t = self.sample_time(m.time_boot_ms * 1e-3, now, wall)
        v.positions += 1

    def _on_odometry(self, now: float, wall: float, m) -> None:
        """ODOMETRY in MAV_FRAME_LOCAL_NED, velocity in it or in the body (FRD)."""
        if m.frame_id != mavlink.MAV_FRAME_LOCAL_NED or m.child_frame_id not in (
                mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD):
            self.stats.bad_messages += 1
            return
        q, rates = self._attitude(*m.q, m)
        p = np.array([m.x, m.y, m.z], dtype=float)
        vel = np.array([m.vx, m.vy, m.vz], dtype=float)
        if q is None or not (np.all(np.isfinite(p)) and np.all(np.isfinite(vel))):
            if q is not None:
                self.stats.bad_messages += 1
            return
        if m.child_frame_id == mavlink.MAV_FRAME_BODY_FRD:
            vel = quat_to_rot(q) @ vel
        v = self.vehicle
        v.odometry = True
        v.p_NED, v.v_NED, v.q_NED_FRD, v.rates_FRD = p, vel, q, rates
        v.position_t = v.attitude_t = self.sample_time(m.time_usec * 1e-6, now, wall)
        v.positions += 1

    def sample_time(self, t_ap: float, now: float, wall: float) -> float:
        """The sample time on the `now` clock of an autopilot stamp t_ap [s] just received."""
        return now - (wall - self.clock.observe(t_ap, wall))

    def _on_hil_state(self, now: float, wall: float, m) -> None:
        """HIL_STATE_QUATERNION: lat/lon 1e-7 deg, alt mm, velocity cm/s, NED/FRD."""
        q, rates = self._attitude(*m.attitude_quaternion, m)
        tr = self.truth
        if tr.origin is None:
            self.origin_wanted = True
        if q is None or tr.origin is None:
            return
        n, e, d = local_ned(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3, tr.origin)
        tr.p_NED = np.array([n, e, d])
        tr.v_NED = np.array([m.vx, m.vy, m.vz], dtype=float) * 0.01
        tr.q_NED_FRD, tr.rates_FRD, tr.t = q, rates, now
        tr.samples += 1

    def _on_origin(self, now: float, wall: float, m) -> None:
        self.truth.origin = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)

    def _on_extended_sys_state(self, now: float, wall: float, m) -> None:
        states = (mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_IN_AIR,
                  mavlink.MAV_LANDED_STATE_TAKEOFF, mavlink.MAV_LANDED_STATE_LANDING)
        if m.landed_state in states:
            self.vehicle.landed = m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND

    _HANDLERS: ClassVar[dict] = {'ATTITUDE_QUATERNION': _on_attitude,
                                 'LOCAL_POSITION_NED': _on_local_position,
                                 'ODOMETRY': _on_odometry,
                                 'HIL_STATE_QUATERNION': _on_hil_state,
                                 'GPS_GLOBAL_ORIGIN': _on_origin,
                                 'EXTENDED_SYS_STATE': _on_extended_sys_state}
