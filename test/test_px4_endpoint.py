"""Px4Endpoint against a pymavlink peer on loopback: what a companion computer sees of PX4.

The peer listens like a companion (udpin on a free port); the endpoint sends to it (udpout),
as PX4 SITL does. Time is injected, so every timing rule is checked on a synthetic clock.
"""
import math
import socket
import time

import numpy as np
import pytest
from mavlink_support import free_port

pytest.importorskip('pymavlink')

from coni_tracker.frames import GRAVITY, rot_to_quat, rpy_to_rot
from coni_tracker.px4.mav import (
    AUTO_LAND,
    AUTO_LOITER,
    MAIN_AUTO,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    is_armed,
    mavlink,
    mavutil,
    px4_custom_mode,
)
from sim_bridge.px4_endpoint import FORCE_DISARM, Px4Endpoint
from sim_bridge.uav import UavTruth

R = mavlink
KEY = bytes(range(32))


def uav_truth(p=(0.0, 0.0, 1.5), v=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    R_W_A = rpy_to_rot(*rpy)
    return UavTruth(p_W_A=np.array(p, float), v_W_A=np.array(v, float), a_W_A=np.zeros(3),
                    q_W_A=rot_to_quat(R_W_A), R_W_A=R_W_A, omega_A=np.array(omega, float),
                    thrust=GRAVITY, thrust_cmd=GRAVITY, rates_cmd=np.zeros(3), saturated=False)


class Link:
    """A companion-side pymavlink peer and the endpoint under test, pumped together."""

    def __init__(self, peer_key=None, **kwargs):
        port = free_port()
        self.peer = mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=1,
                                               source_component=R.MAV_COMP_ID_ONBOARD_COMPUTER)
        if peer_key is not None:
            self.peer.setup_signing(peer_key, sign_outgoing=True)
        self.ep = Px4Endpoint(f'udpout:127.0.0.1:{port}', **kwargs)
        self.now = 0.0
        self.ep.poll(self.now)                  # the first HEARTBEAT: the peer learns our port
        self.expect('HEARTBEAT')

    def close(self):
        self.ep.close()
        self.peer.close()

    def expect(self, kind, timeout=2.0, cond=None):
        """Pump both sides until the peer receives a `kind` message (matching cond)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.ep.poll(self.now)
            m = self.peer.recv_match(type=kind, blocking=False)
            if m is not None and (cond is None or cond(m)):
                return m
            if m is None:
                time.sleep(0.001)
        raise AssertionError(f'no {kind} within {timeout} s')

    def settle(self, wall=0.05):
        """Let everything in flight arrive at the endpoint."""
        deadline = time.monotonic() + wall
        while time.monotonic() < deadline:
            self.ep.poll(self.now)
            time.sleep(0.002)

    def command(self, cmd, p1=0.0, p2=0.0, p3=0.0, target=1):
        self.peer.mav.command_long_send(target, 1, cmd, 0, p1, p2, p3, 0, 0, 0, 0)
        return self.expect('COMMAND_ACK', cond=lambda m: m.command == cmd).result

    def set_mode(self, main, sub=0):
        return self.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            main, sub)

    def setpoint(self, throttle=0.5, rates=(0.0, 0.0, 0.0), mask=128, stamp=None, target=1,
                 q=(1.0, 0.0, 0.0, 0.0)):
        ms = round((self.now if stamp is None else stamp) * 1e3)
        self.peer.mav.set_attitude_target_send(ms, target, 1, mask, q, *rates, throttle)

    def stream(self, t_end, rate=50.0, **kwargs):
        """Valid setpoints at `rate` on the synthetic clock until t_end."""
        while self.now < t_end - 1e-9:
            self.now = round(self.now + 1.0 / rate, 9)
            self.setpoint(**kwargs)
            self.settle(0.002)


@pytest.fixture
def link():
    lk = Link()
    yield lk
    lk.close()


def test_heartbeat_is_a_px4_quadrotor_with_custom_modes(link):
    link.ep.send_heartbeat()
    hb = link.expect('HEARTBEAT')
    assert (hb.type, hb.autopilot) == (R.MAV_TYPE_QUADROTOR, R.MAV_AUTOPILOT_PX4)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == R.MAV_COMP_ID_AUTOPILOT1
    assert hb.base_mode & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not is_armed(hb.base_mode)
    assert hb.custom_mode == px4_custom_mode(MAIN_AUTO, AUTO_LOITER) == 3 << 24 | 4 << 16
    assert hb.system_status == R.MAV_STATE_STANDBY
    link.stream(1.2)
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == R.MAV_RESULT_ACCEPTED
    link.ep.send_heartbeat()
    hb = link.expect('HEARTBEAT', cond=lambda m: is_armed(m.base_mode))
    assert hb.custom_mode == 393216 and hb.system_status == R.MAV_STATE_ACTIVE


def test_heartbeat_is_sent_at_1_hz_of_the_wall_clock_given(link):
    link.settle()
    while link.peer.recv_match(blocking=False) is not None:
        pass
    n = 0
    for k in range(1, 31):     # 3 s of a 10 Hz polling loop
        link.ep.poll(0.0, wall=k * 0.1)
        time.sleep(0.002)
        while link.peer.recv_match(type='HEARTBEAT', blocking=False) is not None:
            n += 1
    assert n == 3


def test_telemetry_is_the_world_truth_in_ned_and_frd(link):
    # ENU position (1, 2, 3), velocity (0.1, 0.2, 0.3); yawed 30 deg left (towards north),
    # pitched nose-down 0.1 rad (FLU pitch +0.1 is nose down); FLU rates (0.1, 0.2, 0.3).
    truth = uav_truth(p=(1.0, 2.0, 3.0), v=(0.1, 0.2, 0.3), rpy=(0.0, 0.1, math.radians(30)),
                      omega=(0.1, 0.2, 0.3))
    link.now = 1.234
    assert link.ep.send_telemetry(link.now, truth)
    assert not link.ep.send_telemetry(link.now + 0.001, truth)     # not due on the 50 Hz grid
    att = link.expect('ATTITUDE_QUATERNION')
    pos = link.expect('LOCAL_POSITION_NED')
    assert att.time_boot_ms == pos.time_boot_ms == 1234
    assert (pos.x, pos.y, pos.z) == pytest.approx((2.0, 1.0, -3.0), abs=1e-6)
    assert (pos.vx, pos.vy, pos.vz) == pytest.approx((0.2, 0.1, -0.3), abs=1e-6)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.1, -0.2, -0.3),
                                                                           abs=1e-6)
    # FRD -> NED: heading 60 deg east of north (ENU yaw 30), pitch 0.1 rad nose down -> the
    # aeronautical pitch is -0.1 (nose up positive), roll 0
    from scipy.spatial.transform import Rotation
    q = [att.q2, att.q3, att.q4, att.q1]
    yaw, pitch, roll = Rotation.from_quat(q).as_euler('ZYX')
    assert (roll, pitch, yaw) == pytest.approx((0.0, -0.1, math.radians(60)), abs=1e-5)


def test_offboard_needs_more_than_a_second_of_stream(link):
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_TEMPORARILY_REJECTED   # no stream
    link.stream(0.9)
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_TEMPORARILY_REJECTED   # 0.88 s of it
    # a gap longer than 0.5 s starts the stream over
    link.now += 0.6
    link.setpoint()
    link.stream(link.now + 0.9)
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_TEMPORARILY_REJECTED
    link.stream(link.now + 0.2)
    assert link.ep.stream_age(link.now) > 1.0
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
    assert link.ep.mode == 'OFFBOARD'


def test_a_2_hz_stream_is_enough_and_a_slower_one_is_not(link):
    link.stream(1.5, rate=2.5)
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
    other = Link()
    try:
        other.stream(3.0, rate=1.5)
        assert other.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_TEMPORARILY_REJECTED
    finally:
        other.close()


def test_arming_rules_and_ack_results(link):
    assert link.set_mode(MAIN_AUTO, AUTO_LAND) == R.MAV_RESULT_ACCEPTED
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == \
        R.MAV_RESULT_TEMPORARILY_REJECTED                         # not in AUTO.LAND
    assert link.set_mode(MAIN_POSCTL) == R.MAV_RESULT_ACCEPTED
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == R.MAV_RESULT_ACCEPTED
    assert link.ep.armed
    link.ep.command(link.now, uav_truth())                        # airborne at 1.5 m
    assert not link.ep.landed
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0.0) == \
        R.MAV_RESULT_TEMPORARILY_REJECTED                         # in the air
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM) == \
        R.MAV_RESULT_ACCEPTED
    assert not link.ep.armed
    assert link.command(R.MAV_CMD_NAV_LAND) == R.MAV_RESULT_ACCEPTED
    assert link.ep.mode == 'AUTO.LAND'
    assert link.set_mode(MAIN_AUTO, AUTO_LOITER) == R.MAV_RESULT_ACCEPTED
    assert link.set_mode(1) == R.MAV_RESULT_DENIED                 # MANUAL: not flown here
    assert link.command(R.MAV_CMD_DO_SET_MODE, 0.0, MAIN_POSCTL) == R.MAV_RESULT_DENIED
    assert link.command(R.MAV_CMD_DO_SET_HOME) == R.MAV_RESULT_UNSUPPORTED
    assert link.ep.mode == 'AUTO.LOITER'
    # arming in OFFBOARD needs a live stream
    link.stream(link.now + 1.2)
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == R.MAV_RESULT_ACCEPTED


def test_hover_throttle_parameter(link):
    other = Link(hover_throttle=0.42)
    try:
        other.peer.mav.param_request_read_send(1, 1, b'MPC_THR_HOVER', -1)
        pv = other.expect('PARAM_VALUE')
        assert pv.param_id == 'MPC_THR_HOVER' and pv.param_type == R.MAV_PARAM_TYPE_REAL32
        assert pv.param_value == pytest.approx(0.42)
    finally:
        other.close()


def test_setpoint_frd_rates_and_throttle_become_flu_rates_and_thrust(link):
    other = Link(hover_throttle=0.4, start_armed=True, start_mode='POSCTL')
    try:
        other.stream(1.2)
        assert other.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
        other.setpoint(throttle=0.6, rates=(0.1, 0.2, -0.3), stamp=1.25)
        other.settle()
        sp = other.ep.setpoint
        assert other.ep.setpoint_stamp == pytest.approx(1.25)
        assert sp.thrust == pytest.approx(GRAVITY * 0.6 / 0.4, rel=1e-6)
        assert sp.rates_A == pytest.approx([0.1, -0.2, 0.3], abs=1e-7)
        cmd = other.ep.command(other.now, uav_truth())
        assert cmd.thrust == pytest.approx(sp.thrust) and cmd.rates_A == pytest.approx(sp.rates_A)
    finally:
        other.close()


def test_a_setpoint_is_flown_only_when_armed_in_offboard(link):
    link.stream(1.2, throttle=0.9)
    assert link.ep.command(link.now, uav_truth()).thrust == 0.0            # disarmed
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == R.MAV_RESULT_ACCEPTED
    hold = link.ep.command(link.now, uav_truth())                          # AUTO.LOITER
    assert hold.thrust == pytest.approx(GRAVITY, rel=1e-3)
    assert link.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
    assert link.ep.command(link.now, uav_truth()).thrust == pytest.approx(GRAVITY * 0.9 / 0.5)


@pytest.mark.parametrize('bad', [
    {'rates': (float('nan'), 0.0, 0.0)},
    {'q': (float('nan'), 0.0, 0.0, 0.0)},
    {'mask': 0},                 # attitude not ignored
    {'mask': 128 | 1},           # roll rate ignored
    {'mask': 128 | 64},          # thrust ignored
    {'throttle': 1.2},
    {'throttle': -0.1},
])
def test_bad_setpoints_are_rejected_and_counted(link, bad):
    link.setpoint(**bad)
    link.settle()
    assert link.ep.counters['setpoints rejected'] == 1
    assert link.ep.counters['setpoints accepted'] == 0 and link.ep.setpoint is None
    link.setpoint()
    link.settle()
    assert link.ep.counters['setpoints accepted'] == 1


def test_messages_for_another_system_are_ignored(link):
    link.setpoint(target=7)
    link.peer.mav.command_long_send(7, 1, R.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    link.settle(0.1)
    assert link.ep.counters['foreign system'] == 2
    assert link.ep.setpoint is None and link.ep.mode == 'AUTO.LOITER'
    assert link.peer.recv_match(type='COMMAND_ACK', blocking=False) is None


@pytest.mark.parametrize('action, mode', [('hold', 'AUTO.LOITER'), ('land', 'AUTO.LAND')])
def test_offboard_loss_failsafe(action, mode):
    lk = Link(loss_action=action, start_armed=True, start_mode='POSCTL')
    try:
        lk.stream(1.2)
        assert lk.set_mode(MAIN_OFFBOARD) == R.MAV_RESULT_ACCEPTED
        lk.now += 0.45
        lk.settle()
        assert lk.ep.mode == 'OFFBOARD'
        lk.now += 0.1                     # 0.55 s without a setpoint > COM_OF_LOSS_T 0.5 s
        text = lk.expect('STATUSTEXT')
        assert 'offboard' in text.text.lower() and mode in text.text
        assert lk.ep.mode == mode and lk.ep.counters['failsafes'] == 1 and lk.ep.armed
        # the built-in controller flies now: hover at the latched point, or descend
        cmd = lk.ep.command(lk.now, uav_truth())
        if action == 'hold':
            assert cmd.thrust == pytest.approx(GRAVITY, rel=1e-3)
        else:
            assert cmd.thrust < GRAVITY - 1.0
    finally:
        lk.close()


def test_hold_controller_pulls_back_to_the_latched_point(link):
    assert link.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == R.MAV_RESULT_ACCEPTED
    link.ep.command(0.0, uav_truth(p=(0.0, 0.0, 1.5)))              # latches (0, 0, 1.5)
    low = link.ep.command(0.0, uav_truth(p=(0.0, 0.0, 1.0)))
    assert low.thrust > GRAVITY + 1.0                                # climbs back
    east = link.ep.command(0.0, uav_truth(p=(1.0, 0.0, 1.5)))
    assert east.rates_A[1] < -0.5          # pitch up (negative FLU pitch rate) to fly west


def test_land_descends_and_disarms_on_the_ground():
    lk = Link(start_armed=True, start_mode='AUTO.LAND')
    try:
        cmd = lk.ep.command(0.0, uav_truth(p=(0.0, 0.0, 1.5)))
        assert cmd.thrust < GRAVITY                                      # starts descending
        held = lk.ep.command(0.5, uav_truth(p=(0.0, 0.0, 1.2), v=(0.0, 0.0, -0.5)))
        assert held.thrust == pytest.approx(GRAVITY, rel=0.05)          # at the land speed
        lk.ep.command(2.0, uav_truth(p=(0.0, 0.0, 0.05)))
        assert lk.ep.landed and not lk.ep.armed
        assert lk.ep.command(2.1, uav_truth(p=(0.0, 0.0, 0.05))).thrust == 0.0
    finally:
        lk.close()


def test_signing_rejects_unsigned_and_foreign_keys_and_accepts_the_right_one():
    lk = Link(peer_key=KEY, signing_key=KEY)           # the peer verifies our signatures too
    try:
        assert lk.peer.mav.signing.goodsig_count > 0 and lk.peer.mav.signing.badsig_count == 0
        lk.setpoint()
        lk.settle()
        assert lk.ep.counters['setpoints accepted'] == 1
        lk.peer.setup_signing(bytes(32), sign_outgoing=True)            # wrong key
        lk.setpoint()
        lk.settle()
        lk.peer.disable_signing()                                       # unsigned
        lk.setpoint()
        lk.settle()
        assert lk.ep.counters['bad signature'] == 2
        assert lk.ep.counters['setpoints accepted'] == 1
    finally:
        lk.close()


def test_without_a_key_unsigned_setpoints_are_accepted(link):
    assert not link.ep.signing
    link.setpoint()
    link.settle()
    assert link.ep.counters['setpoints accepted'] == 1 and link.ep.counters['bad signature'] == 0


def test_garbage_is_counted_never_raised(link):
    addr = ('127.0.0.1', link.ep.conn.port.getsockname()[1])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b'\x00garbage', addr)
        msg = bytearray(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(
            mavlink.MAVLink(None, 1, 1)))
        msg[-1] ^= 0xFF                                                   # bad CRC
        s.sendto(bytes(msg), addr)
        s.sendto(b'\xfd\x09' + bytes(30), addr)
    link.settle(0.1)
    assert link.ep.counters['bad packets'] >= 2
    link.setpoint()
    link.settle()
    assert link.ep.counters['setpoints accepted'] == 1
