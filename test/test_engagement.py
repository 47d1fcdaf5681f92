"""Engagement and take-off (coni_tracker/engagement.py) in closed loop with a UAV on the ground.

The UGV stands still with G = W, so the relative state is the UAV's world state. The UAV model
(`sim_bridge.uav.UavModel` with ground contact) flies the supervisor's setpoints only while the
simulated autopilot is engaged; before that it gets nothing (PX4 flies nothing before OFFBOARD
and armed), as a slow engagement several seconds after the first setpoint.
"""
import math

import numpy as np
import pytest

from coni_tracker.config import ControllerConfig
from coni_tracker.controller import CgsMpcController
from coni_tracker.engagement import MIN_JERK_PEAK, FlightSupervisor, quintic_path, wrap
from coni_tracker.frames import E3, GRAVITY, quat_to_rot, rot_to_quat, rpy_to_rot, yaw_of
from coni_tracker.types import PlatformEstimate, RelativeState
from sim_bridge.scenario import load_scenario
from sim_bridge.uav import UavModel

UAV = load_scenario('px4_handover').uav
DT = 0.01
P_REF = np.array([0.0, 0.0, 1.5])
STATIC = PlatformEstimate(0.0, np.zeros(3), np.zeros(3), GRAVITY * E3, P=1e-4 * np.eye(9))


def fly(engage_at, duration, start=(0.4, -0.3, 0.0), yaw0=math.pi / 2, landed_report=True,
        disengage_at=None):
    """Run the supervisor against the UAV; returns per-step arrays and the supervisor."""
    cfg = ControllerConfig()
    ctrl = CgsMpcController(cfg, P_REF, 0.0)
    sup = FlightSupervisor(ctrl, require_engagement=True)
    uav = UavModel(UAV, start, np.zeros(3), rot_to_quat(rpy_to_rot(0.0, 0.0, yaw0)),
                   np.zeros(3), 0.0)
    sub = round(UAV.physics_rate * DT)
    h = DT / sub
    out = {k: [] for k in ('t', 'p', 'yaw', 'thrust', 'rates', 'phase', 'tilt')}
    engaged = False
    for k in range(round(duration / DT)):
        t = k * DT
        p, v, q = uav.pose()
        ctrl.set_relative_state(RelativeState(t, p, v, q))
        ctrl.set_platform(PlatformEstimate(t, STATIC.omega_G, STATIC.alpha_G, STATIC.a_app_G,
                                           STATIC.P))
        now_engaged = engage_at <= t and (disengage_at is None or t < disengage_at)
        if now_engaged != engaged or k % 20 == 0:      # the bridge's state, as it changes
            landed = None if not landed_report else bool(p[2] < 0.01 and t < engage_at + 0.2)
            sup.set_autopilot(now_engaged, landed)
            engaged = now_engaged
        sp = sup.step(t)
        assert np.isfinite(sp.thrust) and np.all(np.isfinite(sp.rates_A))
        R = quat_to_rot(q)
        out['t'].append(t)
        out['p'].append(p)
        out['yaw'].append(yaw_of(R))
        out['thrust'].append(sp.thrust)
        out['rates'].append(sp.rates_A)
        out['phase'].append(sup.phase)
        out['tilt'].append(math.acos(min(1.0, R[2, 2])))
        if engaged:
            uav.set_command(sp.thrust, sp.rates_A)
        else:
            uav.set_command(0.0, np.zeros(3))           # disarmed: nothing flown
        for _ in range(sub):
            uav.step(h)
            uav.ground_contact(0.0)
    return {k: np.asarray(v) for k, v in out.items()}, sup


def test_quintic_path_and_angle_wrap():
    p0, p1, v0 = np.zeros(3), np.array([1.0, 0.0, 2.0]), np.array([0.0, 0.0, 0.7])
    T = 3.0
    ts = np.linspace(0.0, T, 3001)
    path = np.array([quintic_path(p0, v0, p1, T, t) for t in ts])
    vel = np.gradient(path, ts, axis=0)
    acc = np.gradient(vel, ts, axis=0)
    np.testing.assert_allclose(path[0], p0, atol=1e-12)
    np.testing.assert_allclose(path[-1], p1, atol=1e-12)
    np.testing.assert_allclose(vel[0], v0, atol=1e-3)          # starts with the climb rate
    np.testing.assert_allclose(vel[-1], 0.0, atol=1e-3)        # arrives at rest
    np.testing.assert_allclose(acc[[1, -2]], 0.0, atol=2e-2)
    np.testing.assert_allclose(quintic_path(p0, v0, p1, T, 5.0), p1)
    rest = np.array([quintic_path(p0, np.zeros(3), p1, T, t) for t in ts])   # minimum jerk
    peak = np.max(np.linalg.norm(np.gradient(rest, ts, axis=0), axis=1))
    assert peak == pytest.approx(MIN_JERK_PEAK * np.linalg.norm(p1) / T, rel=1e-3)
    assert wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


def test_nothing_winds_up_before_a_slow_engagement():
    s, sup = fly(engage_at=5.0, duration=5.0)
    idle = s['t'] < 5.0
    assert set(s['phase'][idle]) == {'idle'}
    assert np.all(s['thrust'][idle] == ControllerConfig().takeoff.idle_thrust)
    assert np.all(s['rates'][idle] == 0.0)
    assert not sup.controller.filter.initialized      # the MPC's filter never ran


def test_it_takes_off_aligns_yaw_and_hands_over_smoothly():
    s, _ = fly(engage_at=3.0, duration=14.0)
    cfg = ControllerConfig()
    phases = list(dict.fromkeys(s['phase']))
    assert phases == ['idle', 'spool', 'approach', 'track']
    spool = s['phase'] == 'spool'
    assert np.all(np.abs(s['rates'][spool][:, :2]) == 0.0)   # level on the ground
    assert np.all(np.diff(s['thrust'][spool]) > 0.0)         # a ramp
    assert s['t'][spool][-1] - 3.0 < cfg.takeoff.spool_time + 0.5   # lift-off soon after hover
    flying = s['t'] >= 3.0
    # no rate command at its limit, no tumble, no overshoot through the reference
    assert np.max(np.abs(s['rates'][flying][:, :2])) < 0.8 * cfg.vehicle.rate_max_rp
    assert np.max(s['tilt']) < 0.35
    assert np.max(s['p'][:, 2]) < P_REF[2] + 0.1
    end = s['t'] >= 11.0
    assert set(s['phase'][end]) == {'track'}
    assert np.max(np.linalg.norm(s['p'][end] - P_REF, axis=1)) < 0.05
    assert np.max(np.abs([wrap(y) for y in s['yaw'][end]])) < 0.05   # heading 90 deg -> 0


def test_without_a_landed_report_it_hands_over_in_the_air_from_the_ground():
    s, _ = fly(engage_at=1.0, duration=10.0, landed_report=False)
    assert 'spool' not in set(s['phase'])
    assert np.max(np.abs(s['rates'][s['t'] >= 1.0][:, :2])) < 6.0
    assert np.linalg.norm(s['p'][-1] - P_REF) < 0.05


def test_leaving_offboard_returns_to_idle_and_restarts_afresh():
    s, sup = fly(engage_at=1.0, duration=12.0, disengage_at=9.0)
    after = s['t'] >= 9.0 + DT
    assert set(s['phase'][after]) == {'idle'}
    # in the air: a level hover (what the autopilot would fly if it engaged again)
    np.testing.assert_allclose(s['thrust'][after], GRAVITY, rtol=1e-3)
    assert np.max(np.abs(s['rates'][after])) < 0.05
    assert not sup.controller.filter.initialized


def test_idle_in_the_air_is_a_level_hover():
    """Not engaged, but airborne (a pilot's hold mode): should the autopilot switch to
    OFFBOARD before we learn of it, it flies a level hover, not a drop."""
    cfg = ControllerConfig()
    ctrl = CgsMpcController(cfg, P_REF, 0.0)
    sup = FlightSupervisor(ctrl, require_engagement=True)
    tilted = rot_to_quat(rpy_to_rot(0.2, -0.1, 1.0))
    ctrl.set_relative_state(RelativeState(0.0, np.array([0.3, 0.0, 1.2]), np.zeros(3), tilted))
    sup.set_autopilot(False, landed=False)
    sp = sup.step(0.0)
    assert sup.phase == 'idle'
    assert sp.thrust == pytest.approx(GRAVITY * quat_to_rot(tilted)[2, 2], rel=1e-6)
    assert sp.rates_A[0] < 0.0 and sp.rates_A[1] > 0.0     # levelling: roll back, pitch up
    assert abs(sp.rates_A[2]) < 0.1                         # the heading held (tilt coupling)
    sup.set_autopilot(False, landed=True)
    sp = sup.step(0.01)
    assert sp.thrust == cfg.takeoff.idle_thrust and not np.any(sp.rates_A)


def test_engaged_before_the_first_relative_state_it_waits_idle():
    cfg = ControllerConfig()
    ctrl = CgsMpcController(cfg, P_REF, 0.0)
    sup = FlightSupervisor(ctrl, require_engagement=True)
    sup.set_autopilot(True, landed=True)
    for k in range(5):                       # flown, but nothing to start from yet
        sp = sup.step(k * DT)
        assert sup.phase == 'idle' and sp.thrust == cfg.takeoff.idle_thrust
    ctrl.set_relative_state(RelativeState(0.05, np.zeros(3), np.zeros(3),
                                          np.array([1.0, 0.0, 0.0, 0.0])))
    sup.step(0.06)
    assert sup.phase == 'spool'              # on the ground: the take-off begins
