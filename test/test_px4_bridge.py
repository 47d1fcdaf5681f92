"""The MAVLink bridge core against a scripted pymavlink autopilot on loopback (random ports)."""
from __future__ import annotations

import random
import time

import numpy as np
import pytest
from mavlink_support import (
    LONG_HEADER,
    OFFBOARD,
    Autopilot,
    Sender,
    frame,
    free_port,
    heartbeat_frame,
)

from coni_tracker.frames import GRAVITY, attitude_flu_enu_to_frd_ned, rot_to_quat, rpy_to_rot
from coni_tracker.params import ConfigError, load
from coni_tracker.px4 import mav
from coni_tracker.px4.bridge import Px4Bridge
from coni_tracker.px4.config import BridgeConfig

mavlink = mav.mavlink
KEY = bytes(range(32))


class Rig:
    """Bridge + autopilot on a free port; `now` is a fake clock advanced by `step`. The
    bridge asks for no telemetry unless `stream_rates` says so (the scripted autopilot answers
    only the commands a test expects)."""

    def __init__(self, key_bridge=None, key_ap=None, ap_system=1, **cfg):
        self.port = port = free_port()
        self.logs: list[tuple[str, str]] = []
        cfg = {'url': f'udpin:127.0.0.1:{port}', 'stream_rates': [], **cfg}
        self.bridge = Px4Bridge(load(BridgeConfig, cfg),
                                log=lambda lvl, txt: self.logs.append((lvl, txt)),
                                signing_key=key_bridge)
        self.ap = Autopilot(port, ap_system, key_ap)
        self.now = 0.0

    def spin(self, dt: float = 0.01):
        """Let datagrams cross loopback, then one bridge cycle at now += dt."""
        time.sleep(0.002)
        self.now += dt
        self.bridge.spin_once(self.now)

    def connect(self):
        self.ap.heartbeat()
        self.spin()
        assert self.bridge.link == 'up'

    def stream(self, seconds: float, thrust=GRAVITY, rates=(0.0, 0.0, 0.0), on_tick=None):
        """Setpoints at 100 Hz for `seconds` (heartbeat at 1 Hz); on_tick(rig) each tick."""
        for k in range(round(seconds / 0.01)):
            if k % 100 == 0:
                self.ap.heartbeat()
            self.bridge.forward(self.now, self.now, thrust, rates)
            self.spin()
            if on_tick is not None:
                on_tick(self)

    def close(self):
        self.bridge.close()
        self.ap.close()


@pytest.fixture
def rig_factory():
    rigs = []

    def make(**kw):
        rigs.append(Rig(**kw))
        return rigs[-1]
    yield make
    for r in rigs:
        r.close()


def test_setpoint_contents_frames_and_throttle(rig_factory):
    rig = rig_factory(hover_throttle=0.4)
    rig.connect()
    hb = rig.ap.read('HEARTBEAT')
    assert hb and hb[0].type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert (hb[0].get_srcSystem(), hb[0].get_srcComponent()) == (1, 191)
    assert rig.bridge.forward(rig.now, 12.345, 1.5 * GRAVITY, [0.1, 0.2, -0.3])
    time.sleep(0.005)
    (m,) = rig.ap.read('SET_ATTITUDE_TARGET')
    assert m.get_msgbuf()[0] == 0xFD                      # MAVLink 2 framing
    assert m.type_mask == 128 and list(m.q) == [1.0, 0.0, 0.0, 0.0]
    assert (m.target_system, m.target_component) == (1, 1)
    np.testing.assert_allclose([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate],
                               [0.1, -0.2, 0.3], atol=1e-6)   # FLU -> FRD
    assert m.thrust == pytest.approx(0.6, abs=1e-6)           # 0.4 * 1.5
    assert m.time_boot_ms == 12345


def test_invalid_setpoints_are_never_sent_and_throttle_is_clipped(rig_factory):
    rig = rig_factory(throttle_max=0.8)
    rig.connect()
    rig.ap.read()
    bad = [(float('nan'), [0, 0, 0]), (GRAVITY, [0, float('inf'), 0]), (-1.0, [0, 0, 0]),
           (GRAVITY, [20.0, 0, 0]), (1e4, [0, 0, 0])]
    for thrust, rates in bad:
        assert not rig.bridge.forward(rig.now, 1.0, thrust, rates)
    assert not rig.bridge.forward(rig.now, float('nan'), GRAVITY, [0, 0, 0])
    assert rig.bridge.stats.invalid == 6
    assert rig.bridge.forward(rig.now, 1.0, 40.0, [0, 0, 0])      # 2.04 -> clipped to 0.8
    time.sleep(0.005)
    (m,) = rig.ap.read('SET_ATTITUDE_TARGET')
    assert m.thrust == pytest.approx(0.8)
    assert rig.bridge.stats.throttle_clipped == 1


def test_nothing_is_sent_before_the_autopilot_is_heard(rig_factory):
    rig = rig_factory()
    assert not rig.bridge.forward(0.0, 0.0, GRAVITY, [0, 0, 0])
    assert rig.bridge.stats.not_forwarded == 1 and rig.bridge.link == 'waiting'


def _autopilot_script(replies):
    """on_tick handler answering COMMAND_LONGs with the next reply of `replies[command]`.

    A reply is a MAV_RESULT, or None for silence; ACCEPTED also changes the state that the
    next heartbeat reports.
    """
    def on_tick(rig):
        for m in rig.ap.read('COMMAND_LONG'):
            result = replies[m.command].pop(0)
            if result is None:
                continue
            rig.ap.ack(m.command, result)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                if m.command == mavlink.MAV_CMD_DO_SET_MODE:
                    rig.ap.custom_mode = mav.px4_custom_mode(int(m.param2), int(m.param3))
                elif m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                    rig.ap.armed = m.param1 == 1.0
                rig.ap.heartbeat()
    return on_tick


def test_offboard_then_arm_with_refusal_and_retry(rig_factory):
    rig = rig_factory(auto_offboard=True, auto_arm=True, command_timeout=0.3)
    rig.connect()
    replies = {mavlink.MAV_CMD_DO_SET_MODE: [mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
                                             mavlink.MAV_RESULT_ACCEPTED],
               mavlink.MAV_CMD_COMPONENT_ARM_DISARM: [None, mavlink.MAV_RESULT_ACCEPTED]}
    first_request = []

    def on_tick(r):
        if not first_request and any(m.get_type() == 'COMMAND_LONG' for m in r.ap.received):
            first_request.append(r.now)
        _autopilot_script(replies)(r)
    rig.stream(1.0, on_tick=on_tick)
    assert not first_request                       # precondition: > offboard_stream_time
    rig.stream(3.0, on_tick=on_tick)
    assert first_request[0] >= 1.2
    assert rig.bridge.engage == 'engaged'
    assert rig.bridge.vehicle.offboard and rig.bridge.vehicle.armed
    cmds = [m for m in rig.ap.received if m.get_type() == 'COMMAND_LONG']
    assert [m.command for m in cmds] == [mavlink.MAV_CMD_DO_SET_MODE] * 2 + \
        [mavlink.MAV_CMD_COMPONENT_ARM_DISARM] * 2
    assert cmds[1].param1 == mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and cmds[1].param2 == 6
    assert cmds[3].param1 == 1.0 and cmds[3].confirmation == 1     # a resend counts up
    assert rig.bridge.stats.commands_refused == 1
    # a pilot switches to position mode: the bridge lets go and does not fight it
    rig.ap.custom_mode = mav.px4_custom_mode(mav.MAIN_POSCTL)
    rig.ap.heartbeat()
    rig.spin()
    assert rig.bridge.engage == 'released'
    rig.stream(2.0, on_tick=_autopilot_script(replies))
    assert not rig.ap.read('COMMAND_LONG')


def test_engagement_gives_up_after_bounded_retries(rig_factory):
    rig = rig_factory(auto_offboard=True, command_timeout=0.2, command_retries=2)
    rig.connect()
    replies = {mavlink.MAV_CMD_DO_SET_MODE: [mavlink.MAV_RESULT_DENIED] * 10}
    rig.stream(3.0, on_tick=_autopilot_script(replies))
    sent = [m for m in rig.ap.received if m.get_type() == 'COMMAND_LONG']
    assert len(sent) == 3 and rig.bridge.engage == 'failed'
    assert any(lvl == 'error' and 'gave up' in txt for lvl, txt in rig.logs)


def test_accepted_but_never_shown_is_retried(rig_factory):
    rig = rig_factory(auto_offboard=True, command_timeout=0.2, confirm_timeout=0.5,
                      command_retries=1)

    def lying(r):                                  # ACK ACCEPTED, heartbeat says otherwise
        for m in r.ap.read('COMMAND_LONG'):
            r.ap.ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
    rig.connect()
    rig.stream(4.0, on_tick=lying)
    assert len([m for m in rig.ap.received if m.get_type() == 'COMMAND_LONG']) == 2
    assert rig.bridge.engage == 'failed'


def test_watchdog_stop(rig_factory):
    rig = rig_factory(setpoint_timeout=0.1)
    rig.connect()
    rig.stream(0.5)
    rig.ap.read()
    for _ in range(30):
        rig.spin()
    assert rig.bridge.watchdog == 'stopped' and rig.bridge.stats.watchdog_trips == 1
    assert not rig.ap.read('SET_ATTITUDE_TARGET')
    rig.stream(0.1)                                # setpoints back: forwarding resumes
    assert rig.bridge.watchdog == 'ok' and len(rig.ap.read('SET_ATTITUDE_TARGET')) == 10


def test_a_stalled_bridge_is_not_a_lost_setpoint_stream(rig_factory):
    """The bridge's own process stalls for 0.3 s (its queue holds the setpoints meanwhile):
    the first call after the stall does not trip the watchdog; the setpoints that waited are
    forwarded and the stream goes on. A stream that really stops still trips it."""
    rig = rig_factory(setpoint_timeout=0.1)
    rig.connect()
    rig.stream(0.3)
    rig.spin(0.3)                                   # the stall
    assert rig.bridge.watchdog == 'ok' and rig.bridge.stats.watchdog_trips == 0
    rig.stream(0.2)
    assert rig.bridge.stats.watchdog_trips == 0
    for _ in range(30):                             # no more setpoints, the bridge running
        rig.spin()
    assert rig.bridge.watchdog == 'stopped' and rig.bridge.stats.watchdog_trips == 1


def test_watchdog_descend_levels_and_is_bounded(rig_factory):
    rig = rig_factory(setpoint_timeout=0.1, watchdog_action='descend', descend_duration=0.5,
                      hover_throttle=0.5, descend_throttle_factor=0.8)
    rig.connect()
    # rolled right by 0.2 rad: +0.2 about x in FLU/ENU and also in FRD/NED
    q = attitude_flu_enu_to_frd_ned(rot_to_quat(rpy_to_rot(0.2, 0.0, 0.0)))
    rig.ap.conn.mav.attitude_quaternion_send(0, *q, 0.0, 0.0, 0.0)
    rig.stream(0.3)
    rig.ap.read()
    for _ in range(100):
        rig.spin()
    sent = rig.ap.read('SET_ATTITUDE_TARGET')
    assert 40 <= len(sent) <= 52                   # ~0.5 s at the 100 Hz spin, then silence
    assert all(m.thrust == pytest.approx(0.4) for m in sent)
    # levelling: -k * roll = -0.6 rad/s about FRD x
    assert all(m.body_roll_rate == pytest.approx(-0.6, abs=1e-5)
               and abs(m.body_pitch_rate) < 1e-6 for m in sent)
    assert rig.bridge.watchdog == 'stopped'


def test_link_loss_reset_and_reconnection(rig_factory):
    rig = rig_factory(link_timeout=1.0, heartbeat_period=0.2, auto_offboard=True)
    rig.ap.custom_mode, rig.ap.armed = OFFBOARD, True
    rig.connect()
    assert rig.bridge.vehicle.armed
    for _ in range(120):
        rig.spin()
    assert rig.bridge.link == 'lost' and rig.bridge.stats.link_losses == 1
    assert not rig.bridge.vehicle.armed and rig.bridge.vehicle.mode == 'UNKNOWN'
    assert any(lvl == 'warn' and 'link lost' in txt for lvl, txt in rig.logs)
    rig.connect()
    assert rig.bridge.vehicle.armed


def test_foreign_system_ids_are_ignored_and_counted(rig_factory):
    rig = rig_factory(ap_system=42)
    for _ in range(3):
        rig.ap.heartbeat()
        rig.spin()
    assert rig.bridge.link == 'waiting' and rig.bridge.stats.foreign == 3
    rig2 = rig_factory(ap_system=42, target_system=42, allowed_systems=[42])
    rig2.connect()


def test_allowed_systems_must_include_the_target():
    with pytest.raises(ConfigError, match='allowed_systems'):
        load(BridgeConfig, {'target_system': 3, 'allowed_systems': [1]})


@pytest.mark.parametrize('bridge_key, ap_key, connects', [
    (KEY, KEY, True), (KEY, None, False), (KEY, bytes(32), False), (None, None, True)])
def test_signing(rig_factory, bridge_key, ap_key, connects):
    rig = rig_factory(key_bridge=bridge_key, key_ap=ap_key)
    for _ in range(3):
        rig.ap.heartbeat()
        rig.spin()
    assert (rig.bridge.link == 'up') == connects
    if not connects:
        assert rig.bridge.stats.bad_messages == 3
    if bridge_key is not None and ap_key == bridge_key:
        rig.bridge.forward(rig.now, 0.0, GRAVITY, [0, 0, 0])
        time.sleep(0.005)
        (m,) = rig.ap.read('SET_ATTITUDE_TARGET')
        assert m.get_signed()                       # our outgoing messages are signed


def test_hover_throttle_from_the_autopilot(rig_factory):
    rig = rig_factory(hover_throttle_source='autopilot', auto_offboard=True)
    rig.connect()
    rig.spin()
    (req,) = rig.ap.read('PARAM_REQUEST_READ')
    assert req.param_id == 'MPC_THR_HOVER'
    rig.stream(2.0)                                # no value yet: no OFFBOARD request
    assert not rig.ap.read('COMMAND_LONG')
    rig.ap.conn.mav.param_value_send(b'MPC_THR_HOVER', 0.42,
                                     mavlink.MAV_PARAM_TYPE_REAL32, 1, 0)
    rig.spin()
    assert rig.bridge.thrust_model.hover_throttle == pytest.approx(0.42)
    assert rig.bridge.throttle(GRAVITY) == pytest.approx(0.42)
    rig.stream(0.1)
    assert rig.ap.read('COMMAND_LONG')


def test_signing_key_file_formats(tmp_path):
    raw = tmp_path / 'raw.key'
    raw.write_bytes(KEY)
    hexf = tmp_path / 'hex.key'
    hexf.write_text(KEY.hex() + '\n')
    phrase = tmp_path / 'phrase.key'
    phrase.write_text('correct horse\n')
    assert mav.load_signing_key(raw) == KEY == mav.load_signing_key(hexf)
    assert len(mav.load_signing_key(phrase, passphrase=True)) == 32
    with pytest.raises(ValueError, match='neither 32 raw bytes nor 64 hex digits'):
        mav.load_signing_key(phrase)                  # a passphrase only when asked for
    corrupt = tmp_path / 'corrupt.key'
    corrupt.write_bytes(bytes(range(200, 237)))       # 37 random-looking bytes
    with pytest.raises(ValueError, match='37 bytes'):
        mav.load_signing_key(corrupt)
    with pytest.raises(ValueError, match='not UTF-8'):
        mav.load_signing_key(corrupt, passphrase=True)
    (tmp_path / 'empty').write_text('')
    with pytest.raises(ValueError, match='empty'):
        mav.load_signing_key(tmp_path / 'empty')
    with pytest.raises(ValueError, match='missing'):
        mav.load_signing_key(tmp_path / 'missing')


def test_a_flapping_stream_does_not_flood_the_log(rig_factory):
    rig = rig_factory(setpoint_timeout=0.05)
    rig.connect()
    for _ in range(6):                             # 0.1 s on, 0.1 s off, six times
        rig.stream(0.1)
        for _ in range(10):
            rig.spin()
    assert rig.bridge.stats.watchdog_trips == 6
    lines = [txt for _, txt in rig.logs if 'setpoint' in txt]
    assert len(lines) == 1 and 'stopped forwarding' in lines[0]


def test_odometry_sample_time_frames_and_landed_state(rig_factory):
    rig = rig_factory()
    rig.connect()
    b = rig.bridge
    assert b.vehicle.landed is None and not b.engaged
    q_ENU_FLU = rot_to_quat(rpy_to_rot(0.0, 0.0, 0.3))
    q = attitude_flu_enu_to_frd_ned(q_ENU_FLU)
    R_NED_FRD = mav_rot(q)
    v_body = np.array([1.0, -0.5, 0.2])
    # the autopilot's clock runs 100 s ahead of ours; the second sample arrives 30 ms late
    for k, late in ((0, 0.0), (1, 0.03)):
        t_ap = 100.5 + 0.01 * k
        rig.now = t_ap - 100.0 - 0.01 + late       # spin adds 0.01
        rig.ap.conn.mav.odometry_send(round(t_ap * 1e6), mavlink.MAV_FRAME_LOCAL_NED,
                                      mavlink.MAV_FRAME_BODY_FRD, 1.0, 2.0, -3.0, q,
                                      *v_body, 0.1, 0.2, 0.3, [float('nan')] * 21,
                                      [float('nan')] * 21, 0, mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT,
                                      100)
        rig.spin()
        v = b.vehicle
        assert v.odometry and v.positions == k + 1
        assert v.position_t == pytest.approx(t_ap - 100.0, abs=2e-3)   # its sample time
    assert rig.now - v.position_t == pytest.approx(0.03, abs=2e-3)      # the measured age
    np.testing.assert_allclose(v.p_NED, [1.0, 2.0, -3.0])
    np.testing.assert_allclose(v.v_NED, R_NED_FRD @ v_body, atol=1e-6)   # body -> NED
    np.testing.assert_allclose(v.rates_FRD, [0.1, 0.2, 0.3], atol=1e-6)
    # once ODOMETRY arrives, LOCAL_POSITION_NED no longer moves the state
    rig.ap.conn.mav.local_position_ned_send(600, 9.0, 9.0, 9.0, 0.0, 0.0, 0.0)
    rig.spin()
    np.testing.assert_allclose(v.p_NED, [1.0, 2.0, -3.0])
    rig.ap.conn.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED,
                                            mavlink.MAV_LANDED_STATE_ON_GROUND)
    rig.spin()
    assert v.landed is True
    rig.ap.conn.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED,
                                            mavlink.MAV_LANDED_STATE_IN_AIR)
    rig.spin()
    assert v.landed is False
    rig.ap.custom_mode, rig.ap.armed = OFFBOARD, True
    rig.ap.heartbeat()
    rig.spin()
    assert b.engaged


def mav_rot(q):
    from coni_tracker.frames import quat_to_rot
    return quat_to_rot(q)


def test_telemetry_is_requested_until_it_arrives_at_the_rate_asked(rig_factory):
    rig = rig_factory(stream_rates=['ODOMETRY:50', 'ATTITUDE:0'])
    rig.connect()
    sent = [m for m in rig.ap.read('COMMAND_LONG')
            if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert sorted((int(m.param1), m.param2) for m in sent) == [
        (mavlink.MAVLINK_MSG_ID_ATTITUDE, -1.0), (mavlink.MAVLINK_MSG_ID_ODOMETRY, 20000.0)]

    def serve(r):                                # ODOMETRY at 50 Hz, nothing else
        if round(r.now * 100) % 2 == 0:
            r.ap.conn.mav.odometry_send(round(r.now * 1e6), mavlink.MAV_FRAME_LOCAL_NED,
                                        mavlink.MAV_FRAME_LOCAL_NED, 0, 0, 0, [1, 0, 0, 0],
                                        0, 0, 0, 0, 0, 0, [float('nan')] * 21,
                                        [float('nan')] * 21, 0, 0, 100)
    rig.stream(6.0, on_tick=serve)
    assert rig.bridge.stream_rates['ODOMETRY'] == pytest.approx(50.0, rel=0.15)
    # served since the first check: asked once at link-up and never again
    again = [m for m in rig.ap.read('COMMAND_LONG')
             if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert rig.bridge.stats.stream_requests == 2 and not again


def test_an_unserved_stream_is_asked_a_bounded_number_of_times(rig_factory):
    from coni_tracker.px4.bridge import STREAM_ATTEMPTS, STREAM_CHECK_PERIOD
    rig = rig_factory(stream_rates=['ODOMETRY:100'])
    rig.connect()
    rig.stream((STREAM_ATTEMPTS + 4) * STREAM_CHECK_PERIOD)
    assert rig.bridge.stats.stream_requests == STREAM_ATTEMPTS
    warnings = [text for lvl, text in rig.logs if 'ODOMETRY' in text and lvl == 'warn']
    assert len(warnings) == 1                            # said once, not at every check


def test_stream_rates_are_checked():
    for bad in (['ODOMETRY'], ['ODOMETRY:fast'], ['ODOMETRY:-1'], ['NO_SUCH_MESSAGE:10']):
        with pytest.raises(ConfigError, match='stream_rates'):
            load(BridgeConfig, {'stream_rates': bad})


def test_an_accepted_engagement_counts_before_the_heartbeat_shows_it(rig_factory):
    """PX4 flies the setpoints from the moment it accepts OFFBOARD (armed) or the arming
    (in OFFBOARD); its HEARTBEAT shows it up to a second later."""
    rig = rig_factory(auto_offboard=True, auto_arm=True)
    rig.connect()
    states = []

    def on_tick(r):
        for m in r.ap.read('COMMAND_LONG'):
            r.ap.ack(m.command, mavlink.MAV_RESULT_ACCEPTED)   # no heartbeat until later
        states.append(r.bridge.engaged)
    rig.ap.armed = True                                        # airborne in a hold mode
    rig.ap.heartbeat()
    rig.stream(1.6, on_tick=on_tick)
    assert rig.bridge.vehicle.mode == 'AUTO.LOITER'            # the heartbeat has not told
    assert rig.bridge.engaged and states[-1] and not states[0]
    rig.bridge.pending = None                                  # (as if confirmed)
    rig.ap.custom_mode = OFFBOARD
    rig.ap.heartbeat()
    rig.spin()
    assert rig.bridge.engaged
    assert rig.bridge.command(rig.now, 'hold') == ''
    rig.spin()
    rig.ap.read()
    rig.ap.ack(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_ACCEPTED)
    rig.spin()
    assert not rig.bridge.engaged                              # released on the ACK


def test_sample_times_follow_a_node_clock_that_starts_late(rig_factory):
    """Under use_sim_time the node clock is 0 until /clock arrives, then jumps: the autopilot
    stamps are mapped on the steady wall clock, so the sample times follow at once."""
    rig = rig_factory()
    wall = 500.0
    rig.ap.heartbeat()
    time.sleep(0.002)
    rig.bridge.spin_once(0.0, wall)
    for k in range(300):                          # 3 s: the node clock is 0 for the first 1 s
        wall += 0.01
        now = 0.0 if k < 100 else 40.0 + (k - 100) * 0.01
        t_ap = 7.0 + 0.01 * k
        rig.ap.conn.mav.odometry_send(round(t_ap * 1e6), mavlink.MAV_FRAME_LOCAL_NED,
                                      mavlink.MAV_FRAME_LOCAL_NED, 0, 0, 0, [1, 0, 0, 0],
                                      0, 0, 0, 0, 0, 0, [float('nan')] * 21,
                                      [float('nan')] * 21, 0, 0, 100)
        if k % 100 == 0:
            rig.ap.heartbeat()
        time.sleep(0.002)
        rig.bridge.spin_once(now, wall)
        if k > 105:
            assert now - rig.bridge.vehicle.position_t == pytest.approx(0.0, abs=3e-3)


NAN21 = [float('nan')] * 21


def odometry_message(t: float):
    return mavlink.MAVLink_odometry_message(
        round(t * 1e6), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED, 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, NAN21, NAN21, 0,
        mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT, 100)


@pytest.mark.parametrize('source', ['another socket', 'the autopilot address'])
def test_truncated_frames_do_not_break_the_link(rig_factory, source):
    """Each truncated frame ends with its datagram: the autopilot's next datagram parses.
    From another socket the datagrams are dropped unparsed; from the autopilot's own address
    (a link that corrupts datagrams) they are parsed and counted as bad."""
    rig = rig_factory()
    rig.connect()
    attacker = Sender(rig.port)
    if source == 'another socket':
        send = attacker.send
    else:
        send = rig.ap.conn.write
    cut = [LONG_HEADER, heartbeat_frame()[:15], frame(odometry_message(1.0))[:60]]
    flown = []

    def on_tick(r):                  # before every autopilot datagram truncated frames
        send(cut[round(r.now * 100) % len(cut)])
        send(LONG_HEADER)
        r.ap.conn.mav.send(odometry_message(r.now))
        flown.extend(r.ap.read('SET_ATTITUDE_TARGET'))
    rig.stream(5.0, on_tick=on_tick)
    time.sleep(0.01)
    flown.extend(rig.ap.read('SET_ATTITUDE_TARGET'))
    b = rig.bridge
    assert b.link == 'up' and b.stats.link_losses == 0
    assert len(flown) >= 0.99 * 500 and b.stats.forwarded >= 0.99 * 500
    assert b.vehicle.positions >= 0.99 * 500         # the autopilot's ODOMETRY parsed
    counted = b.stats.foreign_address if source == 'another socket' else b.stats.bad_messages
    assert counted >= 0.99 * 1000                    # and each truncated frame counted
    assert attacker.received() == 0
    attacker.close()


def test_a_flood_of_junk_from_many_ports(rig_factory):
    rig = rig_factory()
    rig.connect()
    rng = random.Random(7)
    senders = [Sender(rig.port) for _ in range(300)]
    junk = [rng.randbytes(rng.randrange(1, 300)) for _ in range(60)]
    junk += [LONG_HEADER, heartbeat_frame(kind=mavlink.MAV_TYPE_GCS,
                                          autopilot=mavlink.MAV_AUTOPILOT_INVALID)]
    flown = []

    def read(r):
        flown.extend(r.ap.read('SET_ATTITUDE_TARGET'))

    def flood(r):
        for _ in range(20):
            rng.choice(senders).send(rng.choice(junk))
        read(r)
    rig.stream(1.0, on_tick=read)
    before = np.median(rig.bridge.take_latencies())
    forwarded = rig.bridge.stats.forwarded
    rig.stream(3.0, on_tick=flood)                  # 6000 junk datagrams from 300 ports
    during = rig.bridge.stats.forwarded - forwarded
    rig.bridge.take_latencies()
    rig.stream(1.0, on_tick=read)
    after = np.median(rig.bridge.take_latencies())
    time.sleep(0.01)
    read(rig)
    b = rig.bridge
    assert b.link == 'up' and b.stats.link_losses == 0
    assert during >= 0.99 * 300 and len(flown) >= 0.99 * 500
    assert sum(s.received() for s in senders) == 0
    assert after <= 4.0 * before + 0.3              # ms: one datagram per setpoint again
    assert b.stats.foreign_address >= 0.9 * 6000
    for s in senders:
        s.close()


def test_only_the_autopilot_hears_the_bridge(rig_factory):
    """Before the autopilot's HEARTBEAT nothing is sent; then only to its address. Another
    local socket's datagrams, a forged autopilot HEARTBEAT among them, are dropped."""
    rig = rig_factory()
    other = Sender(rig.port)
    gcs = heartbeat_frame(kind=mavlink.MAV_TYPE_GCS, autopilot=mavlink.MAV_AUTOPILOT_INVALID)
    for _ in range(20):
        other.send(gcs)
        other.send(b'\xfd\x09junk')
        rig.spin()
    assert rig.bridge.link == 'waiting'
    assert other.received() == 0 and not rig.ap.read()
    rig.connect()
    rig.stream(0.1)
    forged = frame(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        OFFBOARD, mavlink.MAV_STATE_ACTIVE, 3))
    dropped = rig.bridge.stats.foreign_address

    def on_tick(r):
        other.send(gcs)
        other.send(forged)
    rig.stream(1.0, on_tick=on_tick)
    rig.spin()
    b = rig.bridge
    assert b.vehicle.mode == 'AUTO.LOITER' and not b.vehicle.armed
    assert b.stats.foreign_address - dropped == 200
    assert other.received() == 0
    assert len(rig.ap.read('SET_ATTITUDE_TARGET')) >= 100
    other.close()


def test_the_lock_moves_to_a_new_autopilot_address_after_link_loss(rig_factory):
    """A restarted autopilot on a new port is heard once the old one's link is lost."""
    rig = rig_factory(link_timeout=1.0, heartbeat_period=0.2)
    rig.connect()
    old, new = rig.ap, Autopilot(rig.port)

    def tick(k):
        if k % 10 == 0:
            new.heartbeat()
        rig.bridge.forward(rig.now, rig.now, GRAVITY, (0.0, 0.0, 0.0))
        rig.spin()
    for k in range(50):                  # 0.5 s: the link to the old address still holds
        tick(k)
    assert rig.bridge.link == 'up' and not new.read()
    assert len(old.read('SET_ATTITUDE_TARGET')) == 50
    k = 50
    while rig.bridge.link == 'up' and k < 200:
        tick(k)
        k += 1
    assert rig.bridge.link == 'lost' and not new.read()
    old.read()
    for _ in range(20):
        tick(k)
        k += 1
    assert rig.bridge.link == 'up'
    assert new.read('SET_ATTITUDE_TARGET') and not old.read()
    new.close()
