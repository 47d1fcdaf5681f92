"""The PX4 SITL stand-in (sim_bridge/sitl.py) against a pymavlink companion on loopback.

In-process the clock is synthetic (`Sitl.advance(now)` in 10 ms steps, one setpoint each, like a
100 Hz companion), so the flight checks run faster than real time; one test runs the
`coni-tracker-sitl` process itself on the wall clock.
"""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip('pymavlink')

from mavlink_support import free_port

from coni_tracker.frames import GRAVITY, quat_multiply
from coni_tracker.px4.mav import MAIN_OFFBOARD, is_armed, mavlink, mavutil, px4_mode_name
from sim_bridge.scenario import load_scenario
from sim_bridge.sitl import Sitl
from sim_bridge.uav import UavModel

R = mavlink
HOVER = 0.5
UAV = load_scenario('px4_handover').uav


class Companion:
    """A companion computer (udpin) flying the stand-in (udpout) on a synthetic clock."""

    def __init__(self, hover=HOVER, **sitl_options):
        port = free_port()
        self.conn = mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=1,
                                               source_component=R.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.sitl = Sitl(UAV, f'udpout:127.0.0.1:{port}', hover_throttle=hover, **sitl_options)
        self.now = 0.0
        self.log = []            # every message received, in order
        self.advance(0.01)       # the first HEARTBEAT tells the companion the stand-in's port
        self.conn.mav.heartbeat_send(R.MAV_TYPE_ONBOARD_CONTROLLER, R.MAV_AUTOPILOT_INVALID,
                                     0, 0, R.MAV_STATE_ACTIVE)

    def close(self):
        self.sitl.close()
        self.conn.close()

    def read(self):
        while (m := self.conn.recv_match(blocking=False)) is not None:
            if m.get_type() != 'BAD_DATA':
                self.log.append(m)

    def advance(self, t_end, throttle=None, rates=(0.0, 0.0, 0.0), dt=0.01):
        """Run the stand-in to t_end; with `throttle`, one setpoint per dt before each step."""
        while self.now < t_end - 1e-9:
            if throttle is not None and self.log:
                ms = round(self.now * 1e3)
                self.conn.mav.set_attitude_target_send(ms, 1, 1, 128, (1.0, 0.0, 0.0, 0.0),
                                                       *rates, throttle)
                time.sleep(0.0002)           # loopback delivery before the stand-in polls
            self.now = round(self.now + dt, 9)
            self.sitl.advance(self.now, wall=self.now)
            self.read()

    def command(self, cmd, p1=0.0, p2=0.0, p3=0.0, **stream):
        self.conn.mav.command_long_send(1, 1, cmd, 0, p1, p2, p3, 0, 0, 0, 0)
        n = len(self.log)
        for _ in range(50):
            self.advance(self.now + 0.01, **stream)
            acks = [m for m in self.log[n:] if m.get_type() == 'COMMAND_ACK'
                    and m.command == cmd]
            if acks:
                return acks[0].result
        raise AssertionError(f'no COMMAND_ACK for {cmd}')

    def set_offboard(self, **stream):
        return self.command(R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            MAIN_OFFBOARD, **stream)

    def last(self, kind):
        return next(m for m in reversed(self.log) if m.get_type() == kind)

    def z(self):
        """Height from the last LOCAL_POSITION_NED (NED z down -> up)."""
        return -self.last('LOCAL_POSITION_NED').z


@pytest.fixture
def companion():
    c = Companion()
    yield c
    c.close()


def _stream_rates(c, seconds=2.0):
    """{message: (count per second, median stamp spacing [ms])} over the next `seconds`."""
    n = len(c.log)
    c.advance(c.now + seconds, dt=0.002)         # the process advances every 2 ms too
    c.read()
    out = {}
    for kind in ('ATTITUDE', 'ATTITUDE_QUATERNION', 'LOCAL_POSITION_NED', 'ODOMETRY',
                 'EXTENDED_SYS_STATE'):
        msgs = [m for m in c.log[n:] if m.get_type() == kind]
        stamps = [m.time_usec * 1e-3 if kind == 'ODOMETRY' else getattr(m, 'time_boot_ms', 0)
                  for m in msgs]
        out[kind] = (len(msgs) / seconds, float(np.median(np.diff(stamps))) if msgs else None)
    return out


def test_telemetry_streams_as_px4s_onboard_link_and_as_asked():
    """PX4's defaults (measured on PX4 SITL): ATTITUDE 100 Hz, ATTITUDE_QUATERNION 50,
    LOCAL_POSITION_NED and ODOMETRY 30, EXTENDED_SYS_STATE 5; MAV_CMD_SET_MESSAGE_INTERVAL
    changes a rate, -1 turns a stream off, ODOMETRY stops at PX4's 125 Hz."""
    c = Companion()
    try:
        rates = _stream_rates(c)
        for kind, hz in (('ATTITUDE', 100), ('ATTITUDE_QUATERNION', 50),
                         ('LOCAL_POSITION_NED', 30), ('ODOMETRY', 30)):
            assert rates[kind][0] == pytest.approx(hz, abs=1.0), kind
            assert rates[kind][1] == pytest.approx(1e3 / hz, abs=2.0), kind
        assert rates['EXTENDED_SYS_STATE'][0] == pytest.approx(5, abs=1.0)
        for msg_id, interval in ((R.MAVLINK_MSG_ID_ODOMETRY, 1e6 / 100),
                                 (R.MAVLINK_MSG_ID_ATTITUDE, -1.0),
                                 (R.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / 500)):
            assert c.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval) == \
                R.MAV_RESULT_ACCEPTED
        assert c.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_GPS_RAW_INT,
                         1e4) == R.MAV_RESULT_UNSUPPORTED        # not a stream it has
        rates = _stream_rates(c)
        assert rates['ODOMETRY'][0] == pytest.approx(100, abs=1.0)
        assert rates['ATTITUDE'][0] == 0.0
        assert rates['LOCAL_POSITION_NED'][0] == pytest.approx(250, abs=2.0)   # PX4's loop
        assert c.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ODOMETRY,
                         1e6 / 500) == R.MAV_RESULT_ACCEPTED
        assert _stream_rates(c)['ODOMETRY'][0] == pytest.approx(125, abs=1.0)  # its cap
    finally:
        c.close()


def take_off(c, throttle=0.6, until=3.0):
    c.advance(c.now + 1.3, throttle=throttle)                    # > 1 s of stream
    assert c.set_offboard(throttle=throttle) == R.MAV_RESULT_ACCEPTED
    assert c.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, throttle=throttle) == \
        R.MAV_RESULT_ACCEPTED
    c.advance(c.now + until, throttle=throttle)


def test_ground_contact_stops_sinking_and_rests_level_with_its_yaw():
    free, grounded = (UavModel(UAV, np.zeros(3), np.zeros(3), (1.0, 0.0, 0.0, 0.0),
                               np.zeros(3), 0.0) for _ in range(2))
    for _ in range(1000):                                  # 1 s at zero thrust
        free.step(1e-3)
        grounded.step(1e-3)
        grounded.ground_contact(0.0)
    assert free.pose()[0][2] == pytest.approx(-0.5 * GRAVITY, rel=0.1)   # no ground: falls
    p, v, _ = grounded.pose()
    assert p[2] == 0.0 and np.all(v == 0.0)
    # tilted (0.3 rad roll, yaw 1 rad) with thrust below weight: settles level, yaw kept
    yaw, roll = 1.0, 0.3
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    m = UavModel(UAV, np.zeros(3), np.zeros(3), quat_multiply(qz, qx), (0.0, 1.0, 0.0),
                 0.5 * GRAVITY)
    m.set_command(0.5 * GRAVITY, (0.0, 1.0, 0.0))
    m.step(1e-3)
    assert m.ground_contact(0.0)
    t = m.truth()
    assert np.allclose(t.omega_A, 0.0) and t.R_W_A[2, 2] == pytest.approx(1.0)
    assert math.atan2(t.R_W_A[1, 0], t.R_W_A[0, 0]) == pytest.approx(yaw, abs=1e-3)
    # thrust above weight: it leaves the ground, upwards only
    m.set_command(1.5 * GRAVITY, (0.0, 0.0, 0.0))
    for _ in range(300):
        m.step(1e-3)
        m.ground_contact(0.0)
    assert m.pose()[0][2] > 0.05 and m.pose()[1][2] > 0.0
    assert not m.ground_contact(0.0)


def test_disarmed_it_rests_on_the_ground_and_reports_so(companion):
    c = companion
    c.advance(3.0)
    hb = c.last('HEARTBEAT')
    assert not is_armed(hb.base_mode) and px4_mode_name(hb.custom_mode) == 'AUTO.LOITER'
    assert c.last('EXTENDED_SYS_STATE').landed_state == R.MAV_LANDED_STATE_ON_GROUND
    pos = c.last('LOCAL_POSITION_NED')
    assert (pos.x, pos.y, pos.z, pos.vx, pos.vy, pos.vz) == (0.0,) * 6      # no sinking
    assert pos.time_boot_ms == pytest.approx(3000, abs=25)                  # time since start
    att = c.last('ATTITUDE_QUATERNION')
    assert (att.q1, att.q2, att.q3, att.q4) == pytest.approx((0.5 ** 0.5, 0.0, 0.0, 0.5 ** 0.5))
    n_pos = sum(m.get_type() == 'LOCAL_POSITION_NED' for m in c.log)
    assert n_pos == pytest.approx(30 * 3.0, abs=3)                # PX4's 30 Hz by default
    assert c.sitl.endpoint.landed and c.sitl.uav.pose()[0][2] == 0.0


def test_offboard_and_arming_are_refused_without_a_setpoint_stream(companion):
    c = companion
    c.advance(1.0)
    assert c.set_offboard() == R.MAV_RESULT_TEMPORARILY_REJECTED
    c.advance(c.now + 0.5, throttle=0.6)                  # half a second is not enough
    assert c.set_offboard(throttle=0.6) == R.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.sitl.endpoint.mode == 'AUTO.LOITER' and not c.sitl.endpoint.armed
    assert c.sitl.uav.pose()[0][2] == 0.0                 # disarmed: the setpoints do nothing


def test_armed_below_hover_it_stays_down_above_hover_it_takes_off(companion):
    c = companion
    take_off(c, throttle=0.45, until=1.0)                 # armed, OFFBOARD, 90 % of weight
    assert c.sitl.endpoint.armed and c.sitl.endpoint.mode == 'OFFBOARD'
    assert c.sitl.uav.pose()[0][2] == 0.0
    c.advance(c.now + 1.5, throttle=0.6)                  # 120 %: ~2 m/s^2 up, minus drag
    z, vz = c.z(), -c.last('LOCAL_POSITION_NED').vz
    assert 1.0 < z < 3.0 and vz > 2.0
    assert c.last('EXTENDED_SYS_STATE').landed_state == R.MAV_LANDED_STATE_IN_AIR
    hb = c.last('HEARTBEAT')
    assert is_armed(hb.base_mode) and px4_mode_name(hb.custom_mode) == 'OFFBOARD'


def test_nav_land_descends_lands_and_disarms(companion):
    c = companion
    take_off(c, throttle=0.6, until=1.5)
    assert c.z() > 1.0
    assert c.command(R.MAV_CMD_NAV_LAND, throttle=0.6) == R.MAV_RESULT_ACCEPTED
    assert c.sitl.endpoint.mode == 'AUTO.LAND'
    t_land = c.now
    c.advance(c.now + 10.0, throttle=0.6)     # the stream goes on; AUTO.LAND ignores it
    ep = c.sitl.endpoint
    assert not ep.armed and ep.landed
    texts = [m.text for m in c.log if m.get_type() == 'STATUSTEXT']
    assert any('disarmed' in t.lower() for t in texts)
    hb = c.last('HEARTBEAT')
    assert not is_armed(hb.base_mode)
    assert c.last('EXTENDED_SYS_STATE').landed_state == R.MAV_LANDED_STATE_ON_GROUND
    pos = c.last('LOCAL_POSITION_NED')
    assert pos.z == 0.0 and pos.vz == 0.0                # on the ground, not below it
    # the descent: the climb is stopped, then down at AUTO.LAND's 0.5 m/s to the ground
    track = [(m.time_boot_ms * 1e-3, -m.z) for m in c.log
             if m.get_type() == 'LOCAL_POSITION_NED' and m.time_boot_ms * 1e-3 > t_land]
    t_peak, z_peak = max(track, key=lambda tz: tz[1])
    t_low = next(t for t, z in track if t > t_peak and z <= 0.3)
    t_high = next(t for t, z in track if t > t_peak and z <= z_peak - 0.5)
    assert (z_peak - 0.8) / (t_low - t_high) == pytest.approx(0.5, abs=0.05)


def start_process(port):
    return subprocess.Popen(
        [sys.executable, '-m', 'sim_bridge.sitl', '--url', f'udpout:127.0.0.1:{port}',
         '--hover-throttle', '0.45'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env={**os.environ, 'PYTHONUNBUFFERED': '1'})


def listen(port):
    return mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=1,
                                      source_component=R.MAV_COMP_ID_ONBOARD_COMPUTER)


def stop_process(proc, sig):
    try:
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert signal.Signals(sig).name in lines[-1]
    return lines


def test_the_process_runs_on_the_wall_clock_prints_mode_changes_and_exits_on_sigint():
    port = free_port()
    conn = listen(port)
    proc = start_process(port)
    try:
        hb = conn.recv_match(type='HEARTBEAT', blocking=True, timeout=10.0)
        assert hb is not None and px4_mode_name(hb.custom_mode) == 'AUTO.LOITER'
        first = conn.recv_match(type='LOCAL_POSITION_NED', blocking=True, timeout=1.0)
        t_first = time.monotonic()
        while time.monotonic() < t_first + 1.5:         # 1.5 s of a 50 Hz stream
            conn.mav.set_attitude_target_send(0, 1, 1, 128, (1.0, 0.0, 0.0, 0.0),
                                              0.0, 0.0, 0.0, 0.3)
            time.sleep(0.02)
            while conn.recv_msg() is not None:         # read on, as a companion does: a
                pass                                   # socket left unread drops datagrams
        conn.mav.command_long_send(1, 1, R.MAV_CMD_DO_SET_MODE, 0,
                                   R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAIN_OFFBOARD,
                                   0, 0, 0, 0, 0)
        ack = conn.recv_match(type='COMMAND_ACK', blocking=True, timeout=2.0)
        assert ack is not None and ack.result == R.MAV_RESULT_ACCEPTED
        pos, quiet = None, time.monotonic() + 1.0
        while time.monotonic() < quiet:  # no more setpoints: offboard loss -> AUTO.LOITER
            m = conn.recv_match(type='LOCAL_POSITION_NED', blocking=True, timeout=0.05)
            pos = m or pos
        elapsed = time.monotonic() - t_first
        # time_boot_ms runs with the wall clock (a little latency)
        assert (pos.time_boot_ms - first.time_boot_ms) * 1e-3 == pytest.approx(elapsed, abs=0.1)
        assert pos.z == 0.0
    finally:
        lines = stop_process(proc, signal.SIGINT)
        conn.close()
    assert 'AUTO.LOITER, disarmed' in lines[0]
    assert any('OFFBOARD, disarmed' in ln for ln in lines)
    assert any('AUTO.LOITER, disarmed' in ln for ln in lines[1:])          # the failsafe


def test_the_process_exits_cleanly_on_sigterm():
    port = free_port()
    conn = listen(port)
    proc = start_process(port)
    try:
        assert conn.recv_match(type='HEARTBEAT', blocking=True, timeout=10.0) is not None
    finally:
        stop_process(proc, signal.SIGTERM)
        conn.close()


def test_the_stand_ins_vehicle_predicts_px4_sitls_recorded_responses():
    """benchmarks/px4_fit.py replays PX4 SITL's recorded rate doublets and throttle steps
    (test/data/px4_sih_responses.npz) through px4_drive's uav section, the vehicle
    coni-tracker-sitl flies by default: the rates within a few % of their variance; the
    thrust to the noise of PX4's IMU (1.4 m/s^2 std against steps of 2 m/s^2)."""
    root = __import__('pathlib').Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / 'benchmarks' / 'px4_fit.py')],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    r2 = {line.split()[0]: float(line.split()[-1]) for line in out.splitlines()}
    assert min(r2['roll'], r2['pitch'], r2['yaw']) > 0.95, r2
    assert r2['thrust'] > 0.4, r2
    from sim_bridge.sitl import build_parser
    assert build_parser().get_default('scenario') == 'px4_drive'
