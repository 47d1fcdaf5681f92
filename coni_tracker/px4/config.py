"""Typed configuration of the MAVLink bridge (config/mavlink_bridge.yaml mirrors the defaults)."""
from __future__ import annotations

from dataclasses import dataclass

from coni_tracker.params import param

WATCHDOG_ACTIONS = ('stop', 'descend')
SETPOINT_MODES = ('rates', 'attitude')
HOVER_SOURCES = ('parameter', 'autopilot')


@dataclass(frozen=True)
class BridgeConfig:
    """The link to PX4, the thrust model, the setpoint watchdog and automatic engagement."""
    url: str = param('udpin:127.0.0.1:14540',
                     doc='pymavlink connection string: udpin:HOST:PORT (PX4 SITL offboard '
                         'link; locks onto the autopilot\'s address at its first HEARTBEAT), '
                         'udpout:, tcp:, or a serial device as DEVICE,BAUD')
    source_system: int = param(1, 1, 255, doc='our MAVLink system id (the vehicle\'s, as '
                                              'for an onboard computer)')
    source_component: int = param(191, 1, 255, doc='our component id (191: '
                                                   'MAV_COMP_ID_ONBOARD_COMPUTER)')
    target_system: int = param(1, 1, 255, doc='the autopilot\'s system id (PX4 MAV_SYS_ID)')
    target_component: int = param(1, 0, 255, doc='the autopilot\'s component id')
    allowed_systems: tuple[int, ...] = param(
        (1,), 1, 255, doc='source system ids whose messages are read (must include '
                          'target_system); messages from any other id are ignored and counted')
    signing_key_file: str = param('', doc='MAVLink 2 signing key file (32 raw bytes or 64 hex '
                                          'digits); empty: no signing')
    signing_passphrase: bool = param(False, doc='the signing key file holds a passphrase '
                                                'whose SHA-256 is the key (MAVProxy\'s '
                                                'signing setup) instead of the key itself')
    signing_allow_unsigned: bool = param(False, doc='with a key: also accept unsigned '
                                                    'messages (migration only)')
    heartbeat_period: float = param(1.0, 0.1, 5.0, 's', 'our HEARTBEAT period')
    link_timeout: float = param(3.0, 0.5, 60.0, 's', 'no autopilot HEARTBEAT for this long: '
                                                   'link lost, state reset')
    hover_throttle: float = param(0.5, 0.05, 0.95, '', 'normalized thrust that hovers the '
                                                      'vehicle (PX4 MPC_THR_HOVER)')
    hover_throttle_source: str = param('parameter', choices=HOVER_SOURCES,
                                       doc='parameter: use hover_throttle; autopilot: read '
                                           'MPC_THR_HOVER (PARAM_REQUEST_READ) and use it')
    throttle_min: float = param(0.0, 0.0, 1.0, '', 'lowest normalized thrust sent')
    throttle_max: float = param(1.0, 0.0, 1.0, '', 'highest normalized thrust sent')
    setpoint_mode: str = param(
        'rates', choices=SETPOINT_MODES,
        doc='rates: body rates + thrust (our attitude loop); attitude: the attitude target + '
            'thrust (the autopilot closes the attitude loop at its own rate on its own '
            'attitude), from the setpoint\'s /uav/cmd/attitude of the same stamp and the '
            'autopilot\'s attitude; a setpoint without one (hold, take-off) goes as rates')
    attitude_max_age: float = param(0.1, 0.005, 1.0, 's', 'attitude mode: the autopilot '
                                                         'attitude older than this: send rates')
    rate_limit: float = param(10.0, 0.1, 50.0, 'rad/s', 'a setpoint with a body rate beyond '
                                                       'this is invalid (dropped, counted)')
    thrust_limit: float = param(60.0, 1.0, 500.0, 'm/s^2', 'a setpoint with thrust outside '
                                                          '[0, this] is invalid')
    setpoint_timeout: float = param(0.1, 0.02, 5.0, 's', 'no valid ROS setpoint for this '
                                                       'long: the watchdog acts')
    watchdog_action: str = param('stop', choices=WATCHDOG_ACTIONS,
                                 doc='stop: stop forwarding (PX4\'s offboard-loss failsafe, '
                                     'COM_OF_LOSS_T / COM_OBL_RC_ACT, takes over); descend: '
                                     'send a level, slowly descending setpoint for '
                                     'descend_duration, then stop')
    descend_duration: float = param(2.0, 0.1, 30.0, 's', 'watchdog descend: how long')
    descend_throttle_factor: float = param(0.85, 0.3, 1.0, '', 'watchdog descend: thrust as '
                                                               'a fraction of hover')
    descend_level_gain: float = param(3.0, 0.0, 20.0, '1/s', 'watchdog descend: roll/pitch '
                                                            'rate per rad of tilt')
    descend_rate_max: float = param(1.0, 0.1, 10.0, 'rad/s', 'watchdog descend: rate limit')
    auto_offboard: bool = param(False, doc='request OFFBOARD once the setpoint stream has run '
                                           'offboard_stream_time (off for real vehicles)')
    auto_arm: bool = param(False, doc='arm once the autopilot reports OFFBOARD (off for real '
                                      'vehicles)')
    offboard_stream_time: float = param(1.2, 1.0, 10.0, 's', 'setpoint stream before the '
                                                            'OFFBOARD request (PX4: > 1 s)')
    command_timeout: float = param(1.0, 0.1, 10.0, 's', 'wait for a COMMAND_ACK')
    confirm_timeout: float = param(2.5, 0.5, 10.0, 's', 'wait after an ACCEPTED ack for the '
                                                       'HEARTBEAT that shows the change')
    command_retries: int = param(3, 0, 20, doc='resends of a command that times out or is '
                                               'refused')
    stream_rates: tuple[str, ...] = param(
        ('ODOMETRY:100', 'EXTENDED_SYS_STATE:5', 'ATTITUDE:0', 'ATTITUDE_QUATERNION:0',
         'LOCAL_POSITION_NED:0', 'GLOBAL_POSITION_INT:0', 'HIGHRES_IMU:0', 'ALTITUDE:0',
         'VFR_HUD:0', 'ATTITUDE_TARGET:0', 'POSITION_TARGET_LOCAL_NED:0'),
        doc='telemetry the bridge asks the autopilot for (MAV_CMD_SET_MESSAGE_INTERVAL) as '
            'NAME:HZ, 0 turns a stream off (what PX4 streams by default and the bridge does '
            'not read is parsed for nothing); asked again while the measured rate differs. '
            'ODOMETRY (pose, velocity and body rates of one sample, with its sample time) is '
            'what the bridge flies on; from an autopilot without it, LOCAL_POSITION_NED and '
            'ATTITUDE_QUATERNION (ask for them here)')

    def validate(self):
        if self.throttle_min >= self.throttle_max:
            raise ValueError('throttle_min must be below throttle_max')
        if not self.throttle_min < self.hover_throttle < self.throttle_max:
            raise ValueError('hover_throttle must lie inside (throttle_min, throttle_max)')
        if self.target_system not in self.allowed_systems:
            raise ValueError('allowed_systems must include target_system')
        if self.link_timeout <= self.heartbeat_period:
            raise ValueError('link_timeout must exceed heartbeat_period')
        parse_stream_rates(self.stream_rates)


def parse_stream_rates(entries) -> dict[str, float]:
    """{'ODOMETRY': 100.0, ...} from NAME:HZ entries; ValueError naming a bad one."""
    from coni_tracker.px4.mav import mavlink
    out = {}
    for entry in entries:
        name, sep, rate = str(entry).partition(':')
        name = name.strip().upper()
        try:
            hz = float(rate)
        except ValueError:
            hz = float('nan')
        if not sep or not 0.0 <= hz <= 1000.0:
            raise ValueError(f'stream_rates: {entry!r} is not NAME:HZ with HZ in [0, 1000]')
        if f'MAVLINK_MSG_ID_{name}' not in vars(mavlink):
            raise ValueError(f'stream_rates: {name!r} is not a MAVLink message')
        out[name] = hz
    return out


__all__ = ['HOVER_SOURCES', 'SETPOINT_MODES', 'WATCHDOG_ACTIONS', 'BridgeConfig',
           'parse_stream_rates']
