"""A PX4-like offboard MAVLink endpoint: the simulated UAV as a companion computer sees PX4.

    ep = Px4Endpoint('udpout:127.0.0.1:14540', start_armed=True, start_mode='AUTO.LOITER')
    while running:
        ep.poll(now)                                   # commands, setpoints, failsafe
        sim.advance(ep.command(now, sim.uav.truth()), dt)
        ep.send_telemetry(sim.t, sim.uav.truth())      # the streams that are due
    ep.close()

It mirrors PX4's offboard interface closely enough to test the whole MAVLink path without PX4
(docs/px4_endpoint.md lists where it differs). Time is injected: every method takes `now` [s]
(simulated time: sim_node passes it in either mode, coni-tracker-sitl realtime_factor x wall
seconds); HEARTBEAT carries no time, so `poll` may be
given a separate `wall` clock for its 1 Hz schedule.

Frames: the autopilot's local frame is the simulator's world frame W (ENU) sent as NED; the
body is FLU in the simulator and FRD on the wire:

    q_NED_FRD = R_NED_ENU q_W_A R_FLU_FRD,   omega_FRD = (p, -q, -r),   p_NED = (y, x, -z).

SET_ATTITUDE_TARGET (type_mask ATTITUDE_IGNORE, body rates FRD, normalized thrust) becomes a
`Setpoint`: rates back to FLU, thrust T = g * throttle / hover_throttle (`ThrustModel` with the
simulated vehicle's own hover throttle, which may differ from the companion's assumption).
With the body rates ignored instead (type_mask BODY_RATES_IGNORE, a unit quaternion q_NED_FRD)
it is an attitude target, flown as PX4's attitude controller does (`attitude_rates`: thrust
direction first, yaw weighted by MC_YAW_WEIGHT, P gains MC_ROLL_P, MC_PITCH_P, MC_YAW_P).

Telemetry streams as PX4's onboard link does (`PX4_STREAMS`, its defaults; measured on PX4 SITL,
docs/px4_endpoint.md): ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ODOMETRY (pose,
velocity and rates of one sample) and EXTENDED_SYS_STATE, each on its own rate grid, changed by
MAV_CMD_SET_MESSAGE_INTERVAL (interval -1: off, 0: default) up to PX4's caps (`MAX_RATES`).
HIL_STATE_QUATERNION, the simulated vehicle's truth as PX4 SITL with SIH sends it when asked
(off by default; no timestamp; position as latitude and longitude around `ORIGIN`), and
GPS_GLOBAL_ORIGIN on MAV_CMD_REQUEST_MESSAGE complete it.

One module for one object: the endpoint's mode, arming, failsafe, command and telemetry
handling are one state machine standing for PX4's commander, as one piece.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coni_tracker.frames import (
    G_W,
    attitude_flu_enu_to_frd_ned,
    attitude_frd_ned_to_flu_enu,
    cross,
    enu_to_ned,
    flu_to_frd,
    quat_multiply,
    quat_to_rot,
    rot_to_quat,
    rot_to_rpy,
    vee,
    yaw_of,
)
from coni_tracker.mapping import desired_attitude
from coni_tracker.px4.geo import global_position
from coni_tracker.px4.mav import (
    AUTO_LAND,
    AUTO_LOITER,
    MAIN_AUTO,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    connect,
    mavlink,
    px4_custom_mode,
    px4_mode_name,
)
from coni_tracker.px4.thrust import ThrustModel
from coni_tracker.types import Setpoint

ATTITUDE_IGNORE = 128
"""ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE: use body rates + thrust (PX4 rate control)."""
RATE_BITS = 0b111
"""BODY_ROLL/PITCH/YAW_RATE_IGNORE: must be clear for a body-rate setpoint."""
THRUST_BITS = 32 | 64
"""THRUST_BODY_SET and THROTTLE_IGNORE: must be clear (the scalar thrust is the command)."""
FORCE_DISARM = 21196
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that forces disarming in the air (PX4 convention)."""
STREAM_GAP = 0.5
"""Longest gap [s] between valid setpoints that still counts as one stream (>= 2 Hz)."""

MODES = {'POSCTL': (MAIN_POSCTL, 0), 'OFFBOARD': (MAIN_OFFBOARD, 0),
         'AUTO.LOITER': (MAIN_AUTO, AUTO_LOITER), 'AUTO.LAND': (MAIN_AUTO, AUTO_LAND)}
"""The modes this endpoint flies, by PX4 name -> (main, sub)."""
LOSS_ACTIONS = {'hold': 'AUTO.LOITER', 'land': 'AUTO.LAND'}
HOLD_MODES = ('POSCTL', 'AUTO.LOITER')
PX4_STREAMS = {'ATTITUDE': 100.0, 'ATTITUDE_QUATERNION': 50.0, 'LOCAL_POSITION_NED': 30.0,
               'ODOMETRY': 30.0, 'EXTENDED_SYS_STATE': 5.0, 'HIL_STATE_QUATERNION': 0.0}
"""Default rates [Hz] of PX4's onboard MAVLink link (MAVLINK_MODE_ONBOARD) for the streams
emulated here."""
MAX_RATES = {'ODOMETRY': 125.0}
"""PX4 SITL serves ODOMETRY at its estimator's output rate at most (125 Hz measured) ..."""
MAX_RATE = 250.0
"""... and any other stream at its 250 Hz loop at most."""
ORIGIN = (47.397742, 8.545594, 488.0)
"""The local frame's GPS origin (lat, lon [deg], alt [m]): PX4 SITL's default home."""
NAN_COVARIANCE = [float('nan')] * 21
MAX_MESSAGES_PER_POLL = 10000
"""A flood cannot keep `poll` from returning."""
PARAMS = ('MPC_THR_HOVER',)


@dataclass(frozen=True)
class AttitudeGains:
    """PX4's multicopter attitude controller (defaults of PX4's parameters)."""
    k_roll: float = 6.5                   # MC_ROLL_P [1/s]
    k_pitch: float = 6.5                  # MC_PITCH_P
    k_yaw: float = 2.8                    # MC_YAW_P
    yaw_weight: float = 0.4               # MC_YAW_WEIGHT
    rate_max_rp: float = math.radians(220.0)    # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX [rad/s]
    rate_max_yaw: float = math.radians(200.0)   # MC_YAWRATE_MAX


def _conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def attitude_rates(R_W_A: np.ndarray, R_W_Ad: np.ndarray,
                   gains: AttitudeGains = AttitudeGains()) -> np.ndarray:
    """Body rates (FLU) towards attitude R_W_Ad from R_W_A, as PX4's attitude controller
    computes them: the reduced target q_red turns the thrust axis onto the target's by the
    shortest rotation; the yaw about it is blended in with weight yaw_weight; the rates are
    the P gains times twice the vector part of the error quaternion q^-1 q_d (w >= 0)."""
    q, q_d = rot_to_quat(R_W_A), rot_to_quat(R_W_Ad)
    e_z, e_z_d = R_W_A[:, 2], R_W_Ad[:, 2]
    axis, c = cross(e_z, e_z_d), float(e_z @ e_z_d)
    if c > -1.0 + 1e-6:                      # the thrust axes are not opposite
        q_turn = np.array([1.0 + c, *axis])
        q_red = quat_multiply(q_turn / np.linalg.norm(q_turn), q)
        q_mix = quat_multiply(_conj(q_red), q_d)
        q_mix = q_mix if q_mix[0] >= 0.0 else -q_mix
        w, z = min(max(q_mix[0], -1.0), 1.0), min(max(q_mix[3], -1.0), 1.0)
        a = gains.yaw_weight
        q_d = quat_multiply(q_red, np.array([math.cos(a * math.acos(w)), 0.0, 0.0,
                                             math.sin(a * math.asin(z))]))
    q_e = quat_multiply(_conj(q), q_d)
    q_e = q_e if q_e[0] >= 0.0 else -q_e
    rates = 2.0 * q_e[1:] * np.array([gains.k_roll, gains.k_pitch, gains.k_yaw])
    lim = np.array([gains.rate_max_rp, gains.rate_max_rp, gains.rate_max_yaw])
    return np.minimum(np.maximum(rates, -lim), lim)


@dataclass(frozen=True)
class HoldGains:
    """The built-in position hold (AUTO.LOITER, POSCTL, AUTO.LAND) in W.

    a_des = kp (p_hold - p) + kd (v_des - v), horizontal part clipped to a_max_xy and vertical to
    a_max_z; specific force f_W = a_des - g_W; attitude error law rates = -k_att e_R.
    """
    kp: float = 4.0
    kd: float = 3.0
    a_max_xy: float = 5.0
    a_max_z: float = 4.0
    k_att_rp: float = 8.0
    k_att_yaw: float = 3.0
    rate_max: float = 4.0
    land_speed: float = 0.5


class Px4Endpoint:
    """PX4's offboard MAVLink interface in front of a simulated UAV (see the module docstring).

    State: `mode` (PX4 name), `armed`, `landed`; `setpoint` (the last accepted Setpoint, t = its
    stamp time_boot_ms / 1000) and `setpoint_stamp`; counters in `counters`.
    """

    def __init__(self, url: str = 'udpout:127.0.0.1:14540', *, system_id: int = 1,
                 component_id: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
                 signing_key: bytes | None = None, hover_throttle: float = 0.5,
                 streams: dict[str, float] | None = None, offboard_min_stream: float = 1.0,
                 offboard_loss_timeout: float = 0.5, loss_action: str = 'hold',
                 start_armed: bool = False, start_mode: str = 'AUTO.LOITER',
                 ground_z: float = 0.0, gains: HoldGains = HoldGains()):
        if loss_action not in LOSS_ACTIONS:
            raise ValueError(f'loss_action {loss_action!r}: one of {list(LOSS_ACTIONS)}')
        if start_mode not in MODES:
            raise ValueError(f'start_mode {start_mode!r}: one of {list(MODES)}')
        streams = dict(PX4_STREAMS if streams is None else streams)
        unknown = set(streams) - set(PX4_STREAMS)
        if unknown or any(not 0.0 <= hz <= MAX_RATE for hz in streams.values()):
            raise ValueError(f'streams {streams}: rates in [0, {MAX_RATE:g}] Hz of '
                             f'{sorted(PX4_STREAMS)}')
        self.system_id, self.component_id = int(system_id), int(component_id)
        self.thrust_model = ThrustModel(hover_throttle)
        self.default_streams = streams
        self.streams = dict(streams)
        """Rate [Hz] of each telemetry stream now (0: off)."""
        self.offboard_min_stream = float(offboard_min_stream)
        self.offboard_loss_timeout = float(offboard_loss_timeout)
        self.loss_action = loss_action
        self.ground_z = float(ground_z)
        self.gains = gains
        self.conn = connect(url, self.system_id, self.component_id)
        self.conn.mav.robust_parsing = True     # garbage becomes BAD_DATA, never an exception
        self.signing = signing_key is not None
        if self.signing:
            self.conn.setup_signing(bytes(signing_key), sign_outgoing=True,
                                    allow_unsigned_callback=None)
        self.mode = start_mode
        self.armed = bool(start_armed)
        self.landed = not self.armed
        self.setpoint: Setpoint | None = None
        self.setpoint_stamp: float | None = None
        self.attitude_target: np.ndarray | None = None
        """R_W_Ad of the last setpoint when it was an attitude target, else None."""
        self.attitude_gains = AttitudeGains()
        self.peer: tuple[int, int] | None = None
        """(system, component) of the last HEARTBEAT from another component (the companion)."""
        self.counters = dict.fromkeys(
            ('setpoints accepted', 'setpoints rejected', 'foreign system', 'bad signature',
             'bad packets', 'commands', 'commands rejected', 'failsafes', 'peer heartbeats'), 0)
        self._stream_start: float | None = None
        self._last_valid: float | None = None
        self._hold: tuple[np.ndarray, float] | None = None    # (p_W hold point, yaw), latched
        self._mode_since = 0.0
        self._still_since: float | None = None
        self._next_heartbeat: float | None = None
        self._next_sample = dict.fromkeys(PX4_STREAMS, 0)   # next grid index of each stream

    # -- state ------------------------------------------------------------------------------
    @property
    def custom_mode(self) -> int:
        return px4_custom_mode(*MODES[self.mode])

    @property
    def base_mode(self) -> int:
        flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        return flags | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)

    def stream_live(self, now: float) -> bool:
        """A valid setpoint arrived within the last STREAM_GAP seconds."""
        return self._last_valid is not None and now - self._last_valid <= STREAM_GAP

    def stream_age(self, now: float) -> float:
        """How long the current setpoint stream has lasted [s] (0 without a live stream)."""
        return now - self._stream_start if self.stream_live(now) else 0.0

    def status(self) -> dict:
        """Mode, armed and the counters, for diagnostics."""
        return {'mode': self.mode, 'armed': self.armed, 'landed': self.landed,
                **self.counters}

    def _set_mode(self, now: float, mode: str) -> None:
        if mode != self.mode:
            self.mode = mode
            self._hold = None               # latched again at the next command()
            self._mode_since = now
            self._still_since = None

    # -- receive ----------------------------------------------------------------------------
    def poll(self, now: float, wall: float | None = None) -> list[Setpoint]:
        """Handle every pending message; returns the setpoints accepted by this call.

        Also runs the offboard-loss failsafe and sends the 1 Hz HEARTBEAT when due on the
        `wall` clock (default: `now`). Never raises on bad input: it is counted.
        """
        accepted = []
        for _ in range(MAX_MESSAGES_PER_POLL):
            try:
                msg = self.conn.recv_msg()
            except (mavlink.MAVError, OSError, ValueError, IndexError, TypeError):
                self.counters['bad packets'] += 1
                continue
            if msg is None:
                break
            sp = self._handle(now, msg)
            if sp is not None:
                accepted.append(sp)
        self._check_failsafe(now)
        wall = now if wall is None else wall
        if (self._next_heartbeat is None or wall >= self._next_heartbeat
                or wall < self._next_heartbeat - 2.0):     # first, due, or the clock went back
            self.send_heartbeat()
            self._next_heartbeat = wall + 1.0
        return accepted

    def _handle(self, now: float, msg) -> Setpoint | None:
        kind = msg.get_type()
        if kind == 'BAD_DATA':
            reason = str(getattr(msg, 'reason', ''))
            self.counters['bad signature' if 'signature' in reason else 'bad packets'] += 1
            return None
        if kind == 'HEARTBEAT':
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if src != (self.system_id, self.component_id):
                self.peer = src
                self.counters['peer heartbeats'] += 1
            return None
        if kind == 'SET_ATTITUDE_TARGET':
            if not self._for_me(msg):
                return None
            return self._on_setpoint(now, msg)
        if kind == 'COMMAND_LONG':
            if self._for_me(msg):
                self._on_command(now, msg)
        elif kind in ('PARAM_REQUEST_READ', 'PARAM_REQUEST_LIST'):
            if self._for_me(msg):
                self._on_param_request(msg)
        return None

    def _for_me(self, msg) -> bool:
        """Addressed to this system/component (0: broadcast); else counted and ignored."""
        if (msg.target_system in (0, self.system_id)
                and msg.target_component in (0, self.component_id)):
            return True
        self.counters['foreign system'] += 1
        return False

    def _on_setpoint(self, now: float, msg) -> Setpoint | None:
        mask = int(msg.type_mask)
        values = [*msg.q, msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate,
                  msg.thrust, *getattr(msg, 'thrust_body', ())]
        rates_mode = mask & ATTITUDE_IGNORE and not mask & RATE_BITS
        attitude_mode = (not mask & ATTITUDE_IGNORE and mask & RATE_BITS == RATE_BITS
                         and abs(math.fsum(c * c for c in msg.q) - 1.0) < 1e-3)
        ok = ((rates_mode or attitude_mode) and not mask & THRUST_BITS
              and all(math.isfinite(v) for v in values) and 0.0 <= msg.thrust <= 1.0)
        if not ok:
            self.counters['setpoints rejected'] += 1
            return None
        self.counters['setpoints accepted'] += 1
        if not self.stream_live(now):
            self._stream_start = now
        self._last_valid = now
        stamp = msg.time_boot_ms * 1e-3
        if rates_mode:
            rates_A = np.array([msg.body_roll_rate, -msg.body_pitch_rate, -msg.body_yaw_rate])
            self.attitude_target = None
        else:
            rates_A = np.zeros(3)
            self.attitude_target = quat_to_rot(attitude_frd_ned_to_flu_enu(
                np.asarray(msg.q, dtype=float)))
        self.setpoint = Setpoint(t=stamp, thrust=self.thrust_model.thrust(msg.thrust),
                                 rates_A=rates_A)
        self.setpoint_stamp = stamp
        return self.setpoint

    def _on_command(self, now: float, msg) -> None:
        self.counters['commands'] += 1
        cmd = msg.command
        R = mavlink
        if cmd == R.MAV_CMD_DO_SET_MODE:
            result = self._do_set_mode(now, msg)
        elif cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(now, msg)
        elif cmd == R.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == \
                R.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            lat, lon, alt = ORIGIN
            self.conn.mav.gps_global_origin_send(round(lat * 1e7), round(lon * 1e7),
                                                 round(alt * 1e3), round(max(now, 0.0) * 1e6))
            result = R.MAV_RESULT_ACCEPTED
        elif cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(now, msg)
        elif cmd == R.MAV_CMD_NAV_LAND:
            self._set_mode(now, 'AUTO.LAND')
            result = R.MAV_RESULT_ACCEPTED
        else:
            result = R.MAV_RESULT_UNSUPPORTED
        if result != R.MAV_RESULT_ACCEPTED:
            self.counters['commands rejected'] += 1
        self.conn.mav.command_ack_send(cmd, result, 0, 0, msg.get_srcSystem(),
                                       msg.get_srcComponent())

    def _do_set_mode(self, now: float, msg) -> int:
        R = mavlink
        if not int(msg.param1) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return R.MAV_RESULT_DENIED
        main, sub = int(msg.param2), int(msg.param3)
        if main == MAIN_OFFBOARD:
            if not (self.stream_live(now) and self.stream_age(now) > self.offboard_min_stream):
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            mode = 'OFFBOARD'
        elif main == MAIN_POSCTL:
            mode = 'POSCTL'
        elif main == MAIN_AUTO and sub in (AUTO_LOITER, AUTO_LAND):
            mode = px4_mode_name(px4_custom_mode(main, sub))
        else:
            return R.MAV_RESULT_DENIED          # a PX4 mode this endpoint does not fly
        self._set_mode(now, mode)
        return R.MAV_RESULT_ACCEPTED

    def _set_interval(self, now: float, msg) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval [us] (-1 off,
        0 the default); PX4's caps apply."""
        kind = mavlink.mavlink_map.get(int(msg.param1))
        name = kind.msgname if kind is not None else None
        if name not in PX4_STREAMS:
            return mavlink.MAV_RESULT_UNSUPPORTED
        interval = float(msg.param2)
        if interval < 0.0:
            hz = 0.0
        elif interval == 0.0:
            hz = self.default_streams.get(name, 0.0)
        else:
            hz = min(1e6 / interval, MAX_RATES.get(name, MAX_RATE))
        self.streams[name] = hz
        self._next_sample[name] = math.ceil(now * hz - 1e-6) if hz > 0.0 else 0
        return mavlink.MAV_RESULT_ACCEPTED

    def _arm_disarm(self, now: float, msg) -> int:
        R = mavlink
        if msg.param1 == 1.0:
            can = (self.mode in HOLD_MODES
                   or (self.mode == 'OFFBOARD' and self.stream_live(now)))
            if not can:
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            if not self.armed:
                self.armed = True
                self._hold = None
            return R.MAV_RESULT_ACCEPTED
        if msg.param1 == 0.0:
            if not (self.landed or not self.armed or int(msg.param2) == FORCE_DISARM):
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            self.armed = False
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_DENIED

    def _on_param_request(self, msg) -> None:
        if msg.get_type() == 'PARAM_REQUEST_READ':
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            name = name.rstrip('\x00')
            if msg.param_index >= 0 and msg.param_index < len(PARAMS):
                name = PARAMS[msg.param_index]
            if name not in PARAMS:
                return                          # PX4 stays silent about unknown parameters
        self.conn.mav.param_value_send(b'MPC_THR_HOVER', self.thrust_model.hover_throttle,
                                       mavlink.MAV_PARAM_TYPE_REAL32, len(PARAMS), 0)

    def _check_failsafe(self, now: float) -> None:
        if self.mode != 'OFFBOARD':
            return
        last = self._last_valid
        if last is not None and now - last <= self.offboard_loss_timeout:
            return
        mode = LOSS_ACTIONS[self.loss_action]
        self._set_mode(now, mode)
        self.counters['failsafes'] += 1
        self.send_statustext(mavlink.MAV_SEVERITY_WARNING,
                             f'Offboard lost: switching to {mode}')

    # -- what the vehicle flies -------------------------------------------------------------
    def command(self, now: float, uav) -> Setpoint:
        """The command the simulated vehicle gets now; `uav` is its UavTruth (in W).

        OFFBOARD + armed: the last accepted setpoint; POSCTL / AUTO.LOITER + armed: the hold
        controller around the point latched at mode entry; AUTO.LAND: the same, descending at
        `gains.land_speed`, disarming once landed; disarmed: zero thrust and rates.
        """
        self._check_failsafe(now)
        self._update_landed(now, uav)
        if not self.armed:
            return Setpoint(now, 0.0, np.zeros(3))
        if self.mode == 'OFFBOARD' and self.setpoint is not None:
            rates = (self.setpoint.rates_A.copy() if self.attitude_target is None else
                     attitude_rates(uav.R_W_A, self.attitude_target, self.attitude_gains))
            return Setpoint(now, self.setpoint.thrust, rates)
        return self.hold(now, uav, descend=self.mode == 'AUTO.LAND')

    def hold(self, now: float, uav, descend: bool = False) -> Setpoint:
        """Position hold in W: PD on p_W_A, zero velocity (or descent), yaw held."""
        g = self.gains
        if self._hold is None:
            self._hold = (np.array(uav.p_W_A, dtype=float), yaw_of(uav.R_W_A))
        p_hold, yaw = self._hold
        e_p = p_hold - uav.p_W_A
        v_des = np.zeros(3)
        if descend:
            e_p[2] = 0.0
            v_des[2] = -g.land_speed
        a = g.kp * e_p + g.kd * (v_des - uav.v_W_A)
        n_xy = math.hypot(a[0], a[1])
        if n_xy > g.a_max_xy:
            a[:2] *= g.a_max_xy / n_xy
        a[2] = min(max(a[2], -g.a_max_z), g.a_max_z)
        f_W = a - G_W
        R, R_d = uav.R_W_A, desired_attitude(f_W, yaw)
        e_R = vee(R_d.T @ R - R.T @ R_d)
        rates = np.clip(-np.array([g.k_att_rp, g.k_att_rp, g.k_att_yaw]) * e_R,
                        -g.rate_max, g.rate_max)
        thrust = min(max(float(f_W @ R[:, 2]), 0.0), self.thrust_model.thrust(1.0))
        return Setpoint(now, thrust, rates)

    def _update_landed(self, now: float, uav) -> None:
        """Land detector: on the ground plane, or in AUTO.LAND no longer descending for 1 s."""
        low = uav.p_W_A[2] <= self.ground_z + 0.1
        if self.mode == 'AUTO.LAND' and self.armed:
            if uav.v_W_A[2] < -0.1 or now - self._mode_since < 1.0:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = now
            if low or (self._still_since is not None and now - self._still_since >= 1.0):
                self.landed = True
                self.armed = False
                self.send_statustext(mavlink.MAV_SEVERITY_INFO, 'Landing detected, disarmed')
            return
        self.landed = bool(low)

    # -- send -------------------------------------------------------------------------------
    def send_heartbeat(self) -> None:
        R = mavlink
        status = R.MAV_STATE_ACTIVE if self.armed else R.MAV_STATE_STANDBY
        self.conn.mav.heartbeat_send(R.MAV_TYPE_QUADROTOR, R.MAV_AUTOPILOT_PX4, self.base_mode,
                                     self.custom_mode, status)

    def send_statustext(self, severity: int, text: str) -> None:
        self.conn.mav.statustext_send(severity, text.encode()[:50])

    def telemetry_due(self, now: float) -> bool:
        """Some stream has a sample due at `now`."""
        return any(hz > 0.0 and now * hz + 1e-6 >= self._next_sample[name]
                   for name, hz in self.streams.items())

    def send_telemetry(self, now: float, uav, force: bool = False) -> bool:
        """Every stream due at `now` on its own rate grid (or all that are on, with `force`)
        with the state of `uav` (UavTruth); returns whether anything was sent."""
        due = [name for name, hz in self.streams.items() if hz > 0.0
               and (force or now * hz + 1e-6 >= self._next_sample[name])]
        if not due:
            return False
        for name in due:
            self._next_sample[name] = math.floor(now * self.streams[name] + 1e-6) + 1
        ms, R = time_boot_ms(now), mavlink
        q = attitude_flu_enu_to_frd_ned(uav.q_W_A)
        w = flu_to_frd(uav.omega_A)
        p, v = enu_to_ned(uav.p_W_A), enu_to_ned(uav.v_W_A)
        mav = self.conn.mav
        for name in due:
            if name == 'ATTITUDE':
                roll, pitch, yaw = rot_to_rpy(quat_to_rot(q))
                mav.attitude_send(ms, float(roll), float(pitch), float(yaw), *map(float, w))
            elif name == 'ATTITUDE_QUATERNION':
                mav.attitude_quaternion_send(ms, *map(float, q), *map(float, w))
            elif name == 'LOCAL_POSITION_NED':
                mav.local_position_ned_send(ms, *map(float, p), *map(float, v))
            elif name == 'HIL_STATE_QUATERNION':
                lat, lon, alt = global_position(*p, ORIGIN)
                cm = [max(-32768, min(32767, round(100.0 * float(x)))) for x in v]
                mav.hil_state_quaternion_send(0, list(map(float, q)), *map(float, w),
                                              round(lat * 1e7), round(lon * 1e7),
                                              round(alt * 1e3), *cm, 0, 0, 0, 0, 0)
            elif name == 'ODOMETRY':
                mav.odometry_send(round(max(now, 0.0) * 1e6), R.MAV_FRAME_LOCAL_NED,
                                  R.MAV_FRAME_LOCAL_NED, *map(float, p), list(map(float, q)),
                                  *map(float, v), *map(float, w), NAN_COVARIANCE,
                                  NAN_COVARIANCE, 0, R.MAV_ESTIMATOR_TYPE_AUTOPILOT, 100)
            else:                                   # EXTENDED_SYS_STATE
                landed = (R.MAV_LANDED_STATE_ON_GROUND if self.landed else
                          R.MAV_LANDED_STATE_LANDING if self.mode == 'AUTO.LAND' else
                          R.MAV_LANDED_STATE_IN_AIR)
                mav.extended_sys_state_send(R.MAV_VTOL_STATE_UNDEFINED, landed)
        return True

    def close(self) -> None:
        self.conn.close()


def time_boot_ms(now: float) -> int:
    """Seconds -> MAVLink time_boot_ms (uint32, rounded, never negative)."""
    return max(0, round(now * 1e3)) & 0xFFFFFFFF


__all__ = ['LOSS_ACTIONS', 'MAX_RATES', 'MODES', 'ORIGIN', 'PX4_STREAMS', 'HoldGains',
           'Px4Endpoint', 'time_boot_ms']
