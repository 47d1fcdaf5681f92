"""The offboard bridge to PX4 over MAVLink 2, without ROS: setpoints out, vehicle state in.

    bridge = Px4Bridge(BridgeConfig(url='udpin:127.0.0.1:14540'), log=print)
    bridge.spin_once(now, wall)                  # read the link, heartbeat, watchdog, engage
    bridge.forward(now, stamp, thrust, rates_A)  # one controller setpoint, sent at once

Out: a HEARTBEAT every `heartbeat_period` (MAV_TYPE_ONBOARD_CONTROLLER) and one
SET_ATTITUDE_TARGET per valid setpoint: type_mask ATTITUDE_IGNORE (128), identity quaternion
in the ignored field, body rates FLU -> FRD (p, -q, -r), normalized thrust from the
`ThrustModel`, time_boot_ms = the setpoint's stamp in ms (PX4 does not use it; the simulator's
PX4 stand-in paces its lockstep with it). With `setpoint_mode` attitude, a setpoint that
carries an attitude target R_A_Ad (relative to the UAV's attitude) goes as the quaternion
q_NED_FRD(autopilot attitude) * R_A_Ad (in FRD) with type_mask BODY_RATES_IGNORE (7) and
the same thrust: the autopilot closes the attitude loop. In: HEARTBEAT (mode, armed, link liveness),
COMMAND_ACK, PARAM_VALUE (MPC_THR_HOVER), and the state messages that `telemetry.Telemetry`
decodes into `vehicle` and `truth` (ODOMETRY or LOCAL_POSITION_NED with ATTITUDE_QUATERNION,
EXTENDED_SYS_STATE, a simulated autopilot's HIL_STATE_QUATERNION; GPS_GLOBAL_ORIGIN is
requested while ground truth arrives without it). The telemetry it needs it asks for
(`stream_rates`, MAV_CMD_SET_MESSAGE_INTERVAL), again while the measured rate differs.

The link (`link.connect`): over UDP, each datagram is parsed on its own, and the link locks
onto the address of the autopilot's first HEARTBEAT (sending only there, dropping and counting
datagrams from elsewhere) until the link is lost; serial and TCP links are pymavlink's.

Two injected time bases: `now` is the node's clock (simulated time under use_sim_time), on which
the setpoint stream lives (watchdog, stream duration before OFFBOARD, state stamps); `wall` is a
monotonic wall clock for everything the autopilot times (heartbeats, link timeout, command
timeouts). Nothing here sleeps or spawns threads.

One module for one object: the link, the setpoint watchdog, the pending command and the
automatic engagement are one state machine (a HEARTBEAT confirms a command and may release
the engagement, a lost link resets them all, the engagement waits on the watchdog's stream),
and they read best together; the state decoding is in `telemetry.py`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from coni_tracker.frames import (
    GRAVITY,
    quat_multiply,
    quat_normalize,
    quat_to_rot,
    rot_to_quat,
    rot_to_rpy,
)
from coni_tracker.px4 import link, mav
from coni_tracker.px4.clock import AutopilotClock
from coni_tracker.px4.config import BridgeConfig, parse_stream_rates
from coni_tracker.px4.telemetry import GroundTruth, Telemetry, VehicleState
from coni_tracker.px4.thrust import ThrustModel

mavlink = mav.mavlink

ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE   # 128
BODY_RATES_IGNORE = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                     | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                     | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)   # 7
IDENTITY_Q = (1.0, 0.0, 0.0, 0.0)
_FRD_CONJUGATE = np.array([[1.0, -1.0, -1.0], [-1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]])
"""R_FRD_FLU R R_FRD_FLU (R_FRD_FLU = diag(1, -1, -1)) as an elementwise factor."""
MAX_MESSAGES_PER_SPIN = 500
HOVER_PARAM = 'MPC_THR_HOVER'
WATCHDOG_LOG_PERIOD = 5.0   # s (node clock), least time between two watchdog log lines
STREAM_CHECK_PERIOD = 2.0   # s (wall clock) between two checks of the telemetry rates
STREAM_TOLERANCE = 0.3      # a stream within this fraction of its requested rate is served
STREAM_ATTEMPTS = 5         # requests per stream before the bridge reports it unserved


@dataclass
class PendingCommand:
    """A COMMAND_LONG awaiting its ACK, then the HEARTBEAT that confirms it."""
    name: str
    command: int
    params: tuple[float, ...]
    confirm: object                       # VehicleState -> bool
    sent_t: float = 0.0
    attempts: int = 0
    acked_t: float | None = None
    retry_t: float | None = None          # refused: resend at this time


@dataclass
class BridgeStats:
    setpoints_in: int = 0
    forwarded: int = 0
    attitude_targets: int = 0             # of those, sent as an attitude target
    invalid: int = 0
    invalid_attitude: int = 0             # an attitude target that is no rotation: rates sent
    not_forwarded: int = 0                # valid but no link (or watchdog stop) at the time
    throttle_clipped: int = 0
    descend_sent: int = 0
    messages_in: int = 0
    foreign: int = 0
    bad_messages: int = 0                 # CRC, framing or signature errors
    foreign_address: int = 0              # UDP datagrams from another address than the
                                          # autopilot's, dropped unparsed
    send_errors: int = 0                  # UDP datagrams the socket refused to send
    link_losses: int = 0
    watchdog_trips: int = 0
    commands_sent: int = 0
    commands_refused: int = 0
    stream_requests: int = 0
    latency_ms: list[float] = field(default_factory=list)


class Px4Bridge:
    """One MAVLink link to one PX4 autopilot (see the module docstring)."""

    def __init__(self, cfg: BridgeConfig, conn=None, log=None, signing_key: bytes | None = None):
        """`conn`: an open pymavlink connection (default: `link.connect(cfg.url, ...)`);
        `log(level, text)` with level 'info' | 'warn' | 'error'; `signing_key`: the key bytes
        (the node reads `cfg.signing_key_file`)."""
        self.cfg = cfg
        self.conn = conn if conn is not None else link.connect(
            cfg.url, cfg.source_system, cfg.source_component)
        self._udp = self.conn if isinstance(self.conn, link.UdpLink) else None
        self._log = log or (lambda level, text: None)
        self.signing = signing_key is not None
        if signing_key is not None:
            allow = (lambda _mav, _msg_id: True) if cfg.signing_allow_unsigned else None
            self.conn.setup_signing(signing_key, sign_outgoing=True,
                                    allow_unsigned_callback=allow)
        self.thrust_model = ThrustModel(cfg.hover_throttle, cfg.throttle_min, cfg.throttle_max)
        self.hover_from_autopilot: float | None = None
        self.stats = BridgeStats()
        self.telemetry = Telemetry(self.stats)
        self._next_origin_request = -math.inf
        self.link = 'waiting'              # waiting | up | lost
        self.engage = 'off' if not (cfg.auto_offboard or cfg.auto_arm) else 'waiting'
        self.watchdog = 'idle'             # idle (no stream yet) | ok | descend | stopped
        self.pending: PendingCommand | None = None
        self._next_heartbeat = -math.inf
        self._next_param_request = -math.inf
        self._stream_start: float | None = None
        self._last_valid: float | None = None
        self._last_spin: float | None = None
        self._descend_until = 0.0
        self._watchdog_logged = -math.inf
        self._watchdog_muted = 0
        self._last_stamp_ms = 0
        self.streams = parse_stream_rates(cfg.stream_rates)
        self.stream_rates: dict[str, float] = {}      # measured over the last check period
        self._stream_counts: dict[str, int] = dict.fromkeys(self.streams, 0)
        self._stream_attempts: dict[str, int] = dict.fromkeys(self.streams, 0)
        self._next_stream_check = -math.inf
        self._stream_check_t: float | None = None
        self._log('info', f'thrust model: {self.thrust_model.describe()} '
                          f'(hover throttle from {cfg.hover_throttle_source})')

    @property
    def vehicle(self) -> VehicleState:
        """What the autopilot last told us (`telemetry.VehicleState`)."""
        return self.telemetry.vehicle

    @property
    def truth(self) -> GroundTruth:
        """A simulated autopilot's ground truth (`telemetry.GroundTruth`)."""
        return self.telemetry.truth

    @property
    def clock(self) -> AutopilotClock:
        """The autopilot's clock mapped onto the wall clock."""
        return self.telemetry.clock

    @property
    def engaged(self) -> bool:
        """The autopilot flies our setpoints: link up, OFFBOARD and armed. A command of ours
        that the autopilot accepted counts at once: its HEARTBEAT shows the change up to a
        second later, and in that second it already flies (or no longer flies) them."""
        v, p = self.vehicle, self.pending
        acked = p.name if p is not None and p.acked_t is not None else None
        offboard = (v.offboard or acked == 'offboard') and acked not in ('hold', 'land')
        armed = (v.armed or acked == 'arm') and acked != 'disarm'
        return self.link == 'up' and offboard and armed

    # -- setpoints ---------------------------------------------------------------------------
    def forward(self, now: float, stamp: float, thrust: float, rates_A,
                received: float | None = None, R_A_Ad=None) -> bool:
        """Validate, convert and send one setpoint at once; False if it was not sent.

        `received`: time.perf_counter() when the setpoint arrived (start of the latency
        measurement; default: now). `R_A_Ad`: the setpoint's attitude target relative to the
        UAV's attitude (FLU, 3x3), used with `setpoint_mode` attitude. Plain floats on this
        path: it runs cold at 100 Hz.
        """
        t0 = time.perf_counter() if received is None else received
        s = self.stats
        s.setpoints_in += 1
        try:
            p, q, r = (float(w) for w in rates_A)
            thrust, stamp = float(thrust), float(stamp)
        except (TypeError, ValueError):
            s.invalid += 1
            return False
        lim = self.cfg.rate_limit
        if not (math.isfinite(stamp) and 0.0 <= thrust <= self.cfg.thrust_limit
                and -lim <= p <= lim and -lim <= q <= lim and -lim <= r <= lim):
            s.invalid += 1                       # NaN fails every comparison
            return False
        if self._stream_start is None or self.watchdog in ('stopped', 'descend'):
            self._stream_start = now
            if self.watchdog in ('stopped', 'descend'):
                self._log_watchdog(now, 'info', 'setpoints back: forwarding again')
        self._last_valid = now
        self.watchdog = 'ok'
        if self.link != 'up':
            s.not_forwarded += 1
            return False
        q_target = (self._attitude_target(now, R_A_Ad)
                    if self.cfg.setpoint_mode == 'attitude' and R_A_Ad is not None else None)
        if q_target is not None:
            self._send_attitude(stamp, self.throttle(thrust), q_target)
            s.attitude_targets += 1
        else:
            self._send_rates(stamp, self.throttle(thrust), (p, -q, -r))   # FLU -> FRD
        s.forwarded += 1
        s.latency_ms.append((time.perf_counter() - t0) * 1e3)
        return True

    def throttle(self, thrust: float) -> float:
        """Normalized thrust for T [m/s^2] with the active thrust model (clips are counted)."""
        x = self.thrust_model.throttle(thrust)
        if x != self.thrust_model.hover_throttle * thrust / GRAVITY:
            self.stats.throttle_clipped += 1
        return x

    def _send_rates(self, stamp: float, throttle: float, rates_FRD) -> None:
        ms = round(stamp * 1e3) % 2 ** 32 if stamp >= 0.0 else self._last_stamp_ms
        self._last_stamp_ms = ms
        self.conn.mav.set_attitude_target_send(
            ms, self.cfg.target_system, self.cfg.target_component, ATTITUDE_IGNORE,
            IDENTITY_Q, float(rates_FRD[0]), float(rates_FRD[1]), float(rates_FRD[2]),
            float(throttle))

    def _attitude_target(self, now: float, R_A_Ad) -> tuple | None:
        """q_NED_FRD of the target: the autopilot's attitude times R_A_Ad in FRD (FRD = FLU
        with y, z negated: R_FRD_FLU R_A_Ad R_FRD_FLU); None without a recent autopilot
        attitude, or (counted) when R_A_Ad is no rotation."""
        v = self.vehicle
        if v.q_NED_FRD is None or v.attitude_t is None or \
                now - v.attitude_t > self.cfg.attitude_max_age:
            return None
        R = np.asarray(R_A_Ad, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)) or \
                not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
            self.stats.invalid_attitude += 1
            return None
        R_frd = R * _FRD_CONJUGATE
        q = quat_normalize(quat_multiply(v.q_NED_FRD, rot_to_quat(R_frd)))
        return tuple(float(c) for c in (q if q[0] >= 0.0 else -q))

    def _send_attitude(self, stamp: float, throttle: float, q_NED_FRD) -> None:
        ms = round(stamp * 1e3) % 2 ** 32 if stamp >= 0.0 else self._last_stamp_ms
        self._last_stamp_ms = ms
        self.conn.mav.set_attitude_target_send(
            ms, self.cfg.target_system, self.cfg.target_component, BODY_RATES_IGNORE,
            q_NED_FRD, 0.0, 0.0, 0.0, float(throttle))

    # -- the periodic part -------------------------------------------------------------------
    def spin_once(self, now: float, wall: float | None = None) -> None:
        """Read what arrived, send the heartbeat, run link, watchdog and engage logic.

        `wall` defaults to `now` (one clock for both). A call more than half the setpoint
        timeout after the previous one finds this process stalled, not the controller: the
        setpoints that arrived meanwhile still wait in its queue, so the watchdog waits for
        the next call.
        """
        wall = now if wall is None else wall
        stalled = (self._last_spin is not None
                   and now - self._last_spin > 0.5 * self.cfg.setpoint_timeout)
        self._last_spin = now
        self._read(now, wall)
        if wall >= self._next_heartbeat:
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                         mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mavlink.MAV_STATE_ACTIVE)
            self._next_heartbeat = wall + self.cfg.heartbeat_period
        self._check_link(wall)
        if not stalled:
            self._run_watchdog(now)
        if self.link == 'up':
            self._request_hover_param(wall)
            self._check_streams(wall)
            self._request_origin(wall)
            self._run_command(wall)
            self._run_engage(now, wall)

    def _read(self, now: float, wall: float) -> None:
        for _ in range(MAX_MESSAGES_PER_SPIN):
            try:
                msg = self.conn.recv_msg()
            except (mavlink.MAVError, ValueError, OSError):
                self.stats.bad_messages += 1
                continue
            if msg is None:
                break
            kind = msg.get_type()
            if kind == 'BAD_DATA':
                self.stats.bad_messages += 1
                continue
            self.stats.messages_in += 1
            if msg.get_srcSystem() not in self.cfg.allowed_systems:
                self.stats.foreign += 1
                continue
            if msg.get_srcSystem() != self.cfg.target_system:
                continue
            if kind in self._stream_counts:
                self._stream_counts[kind] += 1
            handler = self._HANDLERS.get(kind)
            if handler is not None:
                handler(self, now, wall, msg)
            else:
                self.telemetry.handle(kind, now, wall, msg)
        if self._udp is not None:
            self.stats.foreign_address = self._udp.foreign_datagrams
            self.stats.send_errors = self._udp.send_errors

    @property
    def autopilot_address(self) -> str:
        """Where the link talks to: HOST:PORT of a UDP link ('any' until the autopilot's
        HEARTBEAT locks it), else the URL (a serial or TCP link has one peer)."""
        if self._udp is None:
            return self.cfg.url
        peer = self._udp.peer
        return 'any' if peer is None else f'{peer[0]}:{peer[1]}'

    def _on_heartbeat(self, now: float, wall: float, m) -> None:
        if m.autopilot == mavlink.MAV_AUTOPILOT_INVALID or m.type in (
                mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER):
            return                               # not the autopilot (a GCS, another companion)
        v = self.vehicle
        mode, armed = mav.px4_mode_name(m.custom_mode), mav.is_armed(m.base_mode)
        if self.link != 'up':
            if self._udp is not None:
                self._udp.lock(self._udp.last_address)
            self._log('info', f'autopilot {m.get_srcSystem()}/{m.get_srcComponent()} '
                              f'connected at {self.autopilot_address}: {mode}, '
                              f'{"armed" if armed else "disarmed"}')
            self.link = 'up'
        elif mode != v.mode or armed != v.armed:
            self._log('info', f'autopilot: {v.mode} -> {mode}, '
                              f'{"armed" if armed else "disarmed"}')
            if self.engage == 'engaged' and not (armed and mode == 'OFFBOARD'):
                self.engage = 'released'
                self._log('warn', f'autopilot left OFFBOARD/armed ({mode}): not re-engaging '
                                  '(a pilot or failsafe took over)')
        v.heartbeat_t, v.custom_mode, v.mode, v.armed = wall, m.custom_mode, mode, armed
        v.system_status = m.system_status
        p = self.pending
        if p is not None and p.acked_t is not None and p.confirm(v):
            self._log('info', f'{p.name}: confirmed by the autopilot')
            self.pending = None

    def _request_origin(self, wall: float) -> None:
        """GPS_GLOBAL_ORIGIN, while ground truth arrives without it (MAV_CMD_REQUEST_MESSAGE)."""
        if (self.truth.origin is not None or not self.telemetry.origin_wanted
                or wall < self._next_origin_request):
            return
        self.conn.mav.command_long_send(self.cfg.target_system, self.cfg.target_component,
                                        mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                        float(mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN),
                                        0, 0, 0, 0, 0, 0)
        self._next_origin_request = wall + 1.0

    def _on_ack(self, now: float, wall: float, m) -> None:
        p = self.pending
        if p is None or m.command != p.command or p.acked_t is not None:
            return                               # late, duplicate or not ours
        if m.result == mavlink.MAV_RESULT_ACCEPTED:
            p.acked_t = wall
            self._log('info', f'{p.name}: accepted')
            if p.confirm(self.vehicle):
                self.pending = None
        elif m.result == mavlink.MAV_RESULT_IN_PROGRESS:
            p.sent_t = wall
        else:
            self.stats.commands_refused += 1
            result = mavlink.enums['MAV_RESULT'][m.result].name if m.result in \
                mavlink.enums['MAV_RESULT'] else str(m.result)
            self._log('warn', f'{p.name}: refused by the autopilot ({result}), '
                              f'attempt {p.attempts} of {self.cfg.command_retries + 1}')
            self._retry_or_fail(wall, p)

    def _on_param_value(self, now: float, wall: float, m) -> None:
        name = m.param_id.rstrip('\x00') if isinstance(m.param_id, str) else m.param_id
        if name != HOVER_PARAM or not math.isfinite(m.param_value):
            return
        value = float(m.param_value)
        c = self.cfg
        if self.hover_from_autopilot is None or value != self.hover_from_autopilot:
            try:
                model = ThrustModel(value, c.throttle_min, c.throttle_max)
            except ValueError as exc:
                self._log('error', f'{HOVER_PARAM} = {value}: unusable ({exc}); keeping '
                                   f'{self.thrust_model.hover_throttle}')
                self.hover_from_autopilot = value
                return
            if c.hover_throttle_source == 'autopilot':
                self.thrust_model = model
                self._log('info', f'{HOVER_PARAM} = {value:.3f} from the autopilot: '
                                  f'{model.describe()}')
            else:
                self._log('info', f'autopilot {HOVER_PARAM} = {value:.3f}; using the '
                                  f'parameter hover_throttle = {c.hover_throttle:.3f}')
        self.hover_from_autopilot = value

    _HANDLERS: ClassVar[dict] = {'HEARTBEAT': _on_heartbeat, 'COMMAND_ACK': _on_ack,
                                 'PARAM_VALUE': _on_param_value}

    # -- link, watchdog ----------------------------------------------------------------------
    def _check_link(self, wall: float) -> None:
        v = self.vehicle
        if self.link == 'up' and wall - v.heartbeat_t > self.cfg.link_timeout:
            self.link = 'lost'
            self.stats.link_losses += 1
            self._log('warn', f'link lost: no autopilot HEARTBEAT for '
                              f'{wall - v.heartbeat_t:.1f} s from {self.autopilot_address}; '
                              'state reset, waiting for it at any address')
            if self._udp is not None:
                self._udp.release()
            self.telemetry.vehicle = VehicleState()
            self.pending = None
            self.hover_from_autopilot = None
            self._next_param_request = -math.inf
            self._stream_attempts = dict.fromkeys(self.streams, 0)
            self._stream_check_t, self._next_stream_check = None, -math.inf
            if self.engage != 'off':
                self.engage = 'waiting'

    def _run_watchdog(self, now: float) -> None:
        c = self.cfg
        if self.watchdog == 'ok' and now - self._last_valid > c.setpoint_timeout:
            self.stats.watchdog_trips += 1
            self._stream_start = None
            if c.watchdog_action == 'descend':
                self.watchdog = 'descend'
                self._descend_until = now + c.descend_duration
                self._log_watchdog(now, 'warn', f'no valid setpoint for '
                                   f'{c.setpoint_timeout:g} s: level descend for '
                                   f'{c.descend_duration:g} s')
            else:
                self.watchdog = 'stopped'
                self._log_watchdog(now, 'warn', f'no valid setpoint for '
                                   f'{c.setpoint_timeout:g} s: stopped forwarding (PX4 '
                                   'offboard-loss failsafe takes over)')
        if self.watchdog == 'descend':
            if now >= self._descend_until:
                self.watchdog = 'stopped'
                self._log('warn', 'watchdog descend over: stopped forwarding')
            elif self.link == 'up':
                self._send_rates(-1.0, self.thrust_model.hover_throttle
                                 * c.descend_throttle_factor, self._level_rates_FRD())
                self.stats.descend_sent += 1

    def _log_watchdog(self, now: float, level: str, text: str) -> None:
        """Watchdog lines, at most one per WATCHDOG_LOG_PERIOD when the stream flaps."""
        if now - self._watchdog_logged < WATCHDOG_LOG_PERIOD:
            self._watchdog_muted += 1
            return
        if self._watchdog_muted:
            text += f' ({self._watchdog_muted} similar lines muted, ' \
                    f'{self.stats.watchdog_trips} trips in all)'
        self._watchdog_logged, self._watchdog_muted = now, 0
        self._log(level, text)

    def _level_rates_FRD(self) -> np.ndarray:
        """Body rates (FRD) that level the vehicle from its last reported attitude."""
        q = self.vehicle.q_NED_FRD
        if q is None:
            return np.zeros(3)
        roll, pitch, _ = rot_to_rpy(quat_to_rot(q))
        k, lim = self.cfg.descend_level_gain, self.cfg.descend_rate_max
        return np.clip(np.array([-k * roll, -k * pitch, 0.0]), -lim, lim)

    def _check_streams(self, wall: float) -> None:
        """Measure the telemetry rates; ask for each stream that is not as requested."""
        if wall < self._next_stream_check:
            return
        if self._stream_check_t is not None:
            span = wall - self._stream_check_t
            self.stream_rates = {k: n / span for k, n in self._stream_counts.items()}
        for name, hz in self.streams.items():
            measured = self.stream_rates.get(name)
            served = measured is not None and (
                abs(measured - hz) <= STREAM_TOLERANCE * hz if hz > 0.0 else measured == 0.0)
            if served:
                continue
            attempts = self._stream_attempts[name]
            if attempts >= STREAM_ATTEMPTS:
                if attempts == STREAM_ATTEMPTS:
                    self._stream_attempts[name] += 1       # said once
                    self._log('warn', f'{name}: asked for {hz:g} Hz {attempts} times, the '
                                      f'autopilot sends {measured:.1f} Hz')
                continue
            self._stream_attempts[name] = attempts + 1
            interval = -1.0 if hz == 0.0 else 1e6 / hz
            self.conn.mav.command_long_send(
                self.cfg.target_system, self.cfg.target_component,
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                float(getattr(mavlink, f'MAVLINK_MSG_ID_{name}')), interval, 0, 0, 0, 0, 0)
            self.stats.stream_requests += 1
        self._stream_counts = dict.fromkeys(self.streams, 0)
        self._stream_check_t = wall
        self._next_stream_check = wall + STREAM_CHECK_PERIOD

    def _request_hover_param(self, wall: float) -> None:
        if self.hover_from_autopilot is not None or wall < self._next_param_request:
            return
        self.conn.mav.param_request_read_send(self.cfg.target_system,
                                              self.cfg.target_component,
                                              HOVER_PARAM.encode(), -1)
        self._next_param_request = wall + 1.0

    # -- commands and automatic engagement -----------------------------------------------------
    def command(self, wall: float, name: str) -> str:
        """Start a command by name: 'offboard', 'arm', 'disarm', 'land', 'hold' (at `wall`).

        Returns '' when sent, else why not (no link, another command pending).
        """
        if self.link != 'up':
            return 'no autopilot link'
        if self.pending is not None:
            return f'{self.pending.name} is still pending'
        offboard = mav.px4_custom_mode(mav.MAIN_OFFBOARD)
        loiter = mav.px4_custom_mode(mav.MAIN_AUTO, mav.AUTO_LOITER)
        flag = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        table = {
            'offboard': (mavlink.MAV_CMD_DO_SET_MODE, (flag, mav.MAIN_OFFBOARD, 0),
                         lambda v: v.custom_mode == offboard),
            'hold': (mavlink.MAV_CMD_DO_SET_MODE, (flag, mav.MAIN_AUTO, mav.AUTO_LOITER),
                     lambda v: v.custom_mode == loiter),
            'land': (mavlink.MAV_CMD_NAV_LAND, (), lambda v: v.mode == 'AUTO.LAND'
                     or not v.armed),
            'arm': (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), lambda v: v.armed),
            'disarm': (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,), lambda v: not v.armed),
        }
        if name not in table:
            return f'unknown command {name!r} (one of {", ".join(table)})'
        cmd, params, confirm = table[name]
        self.pending = PendingCommand(name, cmd, params, confirm)
        self._send_command(wall, self.pending)
        return ''

    def _send_command(self, wall: float, p: PendingCommand) -> None:
        p.attempts += 1
        p.sent_t, p.acked_t, p.retry_t = wall, None, None
        params = (*p.params, *(0.0,) * (7 - len(p.params)))
        self.conn.mav.command_long_send(self.cfg.target_system, self.cfg.target_component,
                                        p.command, p.attempts - 1, *params)
        self.stats.commands_sent += 1
        self._log('info', f'{p.name}: sent (attempt {p.attempts})')

    def _retry_or_fail(self, wall: float, p: PendingCommand) -> None:
        if p.attempts > self.cfg.command_retries:
            self.pending = None
            self._log('error', f'{p.name}: gave up after {p.attempts} attempts')
            if self.engage not in ('off', 'engaged'):
                self.engage = 'failed'
            return
        p.retry_t = wall + self.cfg.command_timeout

    def _run_command(self, wall: float) -> None:
        p = self.pending
        if p is None:
            return
        c = self.cfg
        if p.retry_t is not None:
            if wall >= p.retry_t:
                self._send_command(wall, p)
        elif p.acked_t is None and wall - p.sent_t > c.command_timeout:
            self._log('warn', f'{p.name}: no COMMAND_ACK within {c.command_timeout:g} s')
            self._retry_or_fail(wall, p)
            if self.pending is p and p.retry_t is not None:
                self._send_command(wall, p)
        elif p.acked_t is not None and wall - p.acked_t > c.confirm_timeout:
            self._log('warn', f'{p.name}: accepted but not shown by the HEARTBEAT within '
                              f'{c.confirm_timeout:g} s')
            self._retry_or_fail(wall, p)

    def _run_engage(self, now: float, wall: float) -> None:
        """auto_offboard / auto_arm: each step only after its precondition holds."""
        if self.engage not in ('waiting', 'offboard', 'arm') or self.pending is not None:
            return
        c, v = self.cfg, self.vehicle
        if c.hover_throttle_source == 'autopilot' and self.hover_from_autopilot is None:
            return                               # do not fly on a guessed thrust scale
        streaming = (self.watchdog == 'ok' and self._stream_start is not None
                     and now - self._stream_start >= c.offboard_stream_time)
        if not v.offboard:
            if self.engage == 'arm':             # left OFFBOARD while we were arming
                self.engage = 'released'
                self._log('warn', 'autopilot left OFFBOARD before arming: not re-engaging')
            elif c.auto_offboard and streaming:
                self.engage = 'offboard'
                self.command(wall, 'offboard')
            return
        if not v.armed:
            if c.auto_arm and self.watchdog == 'ok':
                self.engage = 'arm'
                self.command(wall, 'arm')
            return
        self.engage = 'engaged'
        self._log('info', 'engaged: OFFBOARD and armed, flying the controller\'s setpoints')

    # -- reporting -------------------------------------------------------------------------------
    def take_latencies(self) -> list[float]:
        """Forwarding latencies [ms] since the last call (setpoint in -> datagram written)."""
        out, self.stats.latency_ms = self.stats.latency_ms, []
        return out

    def close(self) -> None:
        self.conn.close()


__all__ = ['BridgeConfig', 'BridgeStats', 'Px4Bridge', 'VehicleState']
