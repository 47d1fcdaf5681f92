"""Physics of the simulator: exact UGV kinematics, UAV model, eq. (1.8), IMU lever arm, sensors.

Derivatives are checked against 5-point central differences (truncation error O(h^4), with
h = 1 ms about 1e-8 relative here), so the tolerances below are set by the differences, not by
the simulator, and far below any sign or factor error.
"""
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coni_tracker import dynamics
from coni_tracker.frames import G_W, GRAVITY, quat_multiply, quat_to_rot, vee
from coni_tracker.params import replace
from coni_tracker.types import ImuSample, RelativeState, Setpoint
from sim_bridge.scenario import (
    Segment,
    TerrainConfig,
    UavConfig,
    UgvConfig,
    from_mapping,
    load_scenario,
)
from sim_bridge.sensors import relative_from_world, specific_force_at
from sim_bridge.simulator import Simulator
from sim_bridge.uav import UavModel
from sim_bridge.ugv import UgvTrajectory

H = 1e-3  # s, finite-difference step


def d1(f, h=H):
    """First derivative at the centre of 5 samples f[0..4] spaced h."""
    return (f[0] - 8 * f[1] + 8 * f[3] - f[4]) / (12 * h)


def d2(f, h=H):
    """Second derivative at the centre of 5 samples f[0..4] spaced h."""
    return (-f[0] + 16 * f[1] - 30 * f[2] + 16 * f[3] - f[4]) / (12 * h * h)


def random_ugv(rng, n=10) -> UgvConfig:
    """Random 6-DoF UGV motion: random accel / yaw-accel segments plus terrain roll and pitch."""
    segs = tuple(Segment(duration=float(rng.uniform(0.3, 1.5)),
                         accel=float(rng.uniform(-2.5, 2.5)),
                         yaw_accel=float(rng.uniform(-2.0, 2.0))) for _ in range(n))
    return UgvConfig(speed=1.0, yaw_rate=0.3, yaw=float(rng.uniform(-3, 3)),
                     position=(1.0, -2.0, 0.3), segments=segs,
                     terrain=TerrainConfig(roll=0.1, pitch=0.08, frequency=0.7))


def random_scenario(seed, **extra):
    rng = np.random.default_rng(seed)
    ugv = random_ugv(rng)
    mapping = {'ugv': {'speed': ugv.speed, 'yaw_rate': ugv.yaw_rate, 'yaw': ugv.yaw,
                       'position': list(ugv.position),
                       'segments': [s.__dict__ for s in ugv.segments],
                       'terrain': ugv.terrain.__dict__},
               'reference': {'position': [0.7, -0.4, 1.5], 'yaw': 0.4},
               'imu': {'lever_arm': [0.3, -0.1, 0.2], 'mount_rpy': [0.1, -0.2, 1.0]},
               'noise': {'scale': 0.0}}
    for k, v in extra.items():
        mapping.setdefault(k, {}).update(v)
    return from_mapping(mapping)


def window_times(traj, t0, n=5, h=H):
    """t0 + k h, moved later if the window would straddle a segment boundary."""
    while np.any((traj.starts > t0 - 1e-9) & (traj.starts < t0 + (n - 1) * h + 1e-9)):
        t0 += 0.01
    return t0 + h * np.arange(n)


# -- UGV kinematics --------------------------------------------------------------------------

@pytest.mark.parametrize('seed', [0, 1, 2])
def test_ugv_rates_and_accelerations_match_finite_differences(seed):
    """omega_G = vee(R^T R'), alpha_G = omega_G', a_W_G = v_W_G', v_W_G = p_W_G' (quadrature)."""
    traj = UgvTrajectory(random_ugv(np.random.default_rng(seed)))
    for t0 in np.linspace(0.2, traj.starts[-1] + 1.0, 12):
        t = window_times(traj, t0)
        k = traj.kinematics(t)
        c = traj.kinematics(t[2])
        p = np.array([traj.position(ti) for ti in t])
        R_dot = d1(k.R_W_G)
        np.testing.assert_allclose(vee(c.R_W_G.T @ R_dot), c.omega_G, atol=1e-9)
        np.testing.assert_allclose(d1(k.omega_G), c.alpha_G, atol=1e-8)
        np.testing.assert_allclose(d1(k.v_W_G), c.a_W_G, atol=1e-8)
        np.testing.assert_allclose(d1(p), c.v_W_G, atol=1e-9)
        np.testing.assert_allclose(c.a_app_G, dynamics.apparent_acceleration(c.R_W_G, c.a_W_G))


def test_ugv_segment_boundary_is_exact_and_final_state_is_held():
    cfg = UgvConfig(speed=0.5, segments=(Segment(duration=1.0, accel=2.0, yaw_accel=1.0),
                                         Segment(duration=0.5, accel=-1.0, yaw_accel=0.0)))
    traj = UgvTrajectory(cfg)
    eps = 1e-9
    before, at = traj.kinematics(1.0 - eps), traj.kinematics(1.0)
    assert before.speed == pytest.approx(2.5) and at.speed == pytest.approx(2.5)
    assert before.alpha_G[2] == pytest.approx(1.0) and at.alpha_G[2] == pytest.approx(0.0)
    heading = at.R_W_G[:, 0]
    assert before.a_W_G @ heading == pytest.approx(2.0)   # the old segment up to the boundary
    assert at.a_W_G @ heading == pytest.approx(-1.0)      # the new one from it on
    late = traj.kinematics(np.array([2.0, 7.0]))
    np.testing.assert_allclose(late.speed, 2.0)          # 2.5 - 0.5 s * 1 m/s^2, then held
    np.testing.assert_allclose(late.omega_G[:, 2], 1.0)  # yaw rate held after the last segment
    # incremental position == one-shot integral, across the boundary
    direct = UgvTrajectory(cfg).position(3.0)
    for t in np.linspace(0.0, 3.0, 37):
        inc = traj.position(t)
    np.testing.assert_allclose(inc, direct, atol=1e-12)
    # straight line at constant acceleration: closed form
    line = UgvTrajectory(UgvConfig(speed=1.0, segments=(Segment(duration=2.0, accel=0.5),)))
    np.testing.assert_allclose(line.position(2.0), [1.0 * 2 + 0.25 * 4, 0, 0], atol=1e-12)


# -- UAV model -------------------------------------------------------------------------------

def test_uav_hover_is_an_equilibrium():
    uav = UavModel(UavConfig(), [0, 0, 2], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], GRAVITY)
    for _ in range(2000):
        uav.step(1e-3)
    s = uav.truth()
    np.testing.assert_allclose(s.p_W_A, [0, 0, 2], atol=1e-12)
    np.testing.assert_allclose(s.a_W_A, 0, atol=1e-12)


def test_uav_actuator_lags_and_saturation():
    cfg = UavConfig(tau_rate=0.03, tau_thrust=0.04, thrust_max=25.0, rate_max=8.0)
    uav = UavModel(cfg, [0, 0, 0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], 10.0)
    uav.set_command(30.0, [20.0, -1.0, 0.0])
    assert uav.saturated
    for _ in range(40):
        uav.step(1e-3)
    s = uav.truth()
    assert s.thrust_cmd == 25.0 and s.rates_cmd[0] == 8.0
    # first order: after one thrust time constant 63.2 % of the step (RK4 error ~ 1e-8)
    assert s.thrust == pytest.approx(25.0 + (10.0 - 25.0) * np.exp(-1.0), rel=1e-7)
    assert s.omega_A[1] == pytest.approx(-1.0 * (1 - np.exp(-0.04 / 0.03)), rel=1e-7)


def test_uav_ideal_rates_rotate_like_the_exponential_map():
    cfg = UavConfig(tau_rate=0.0, tau_thrust=0.0, drag=0.0)
    w = np.array([0.3, -1.1, 2.0])
    uav = UavModel(cfg, [0, 0, 0], [0, 0, 0], [1, 0, 0, 0], w, 9.0)
    for _ in range(1000):
        uav.step(1e-3)
    s = uav.truth()
    R = Rotation.from_rotvec(w * 1.0).as_matrix()   # body rates: R(t) = R0 exp([w]t)
    np.testing.assert_allclose(s.R_W_A, R, atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(s.q_W_A), 1.0, atol=1e-15)


# -- relative dynamics, eq. (1.8) ------------------------------------------------------------

@pytest.mark.parametrize('seed', [3, 4])
def test_eq_1_8_matches_second_derivative_of_world_derived_relative_position(seed):
    """Random 6-DoF UGV, UAV under arbitrary thrust/rate commands (with lags and drag).

    u_G is the UAV's total specific force in G, R_G_W (R_W_A [0,0,T] - drag v_W_A): drag is a
    real force, so it belongs with the thrust in `u`. Tolerance: 1e-6 (1 + |p''|) m/s^2; the
    observed difference is ~1e-8.
    """
    sim = Simulator(random_scenario(seed))
    rng = np.random.default_rng(seed)
    for _ in range(8):
        sp = Setpoint(sim.t, float(rng.uniform(7, 13)), rng.uniform(-1.5, 1.5, 3))
        t = window_times(sim.ugv, sim.t + float(rng.uniform(0.2, 0.5)))
        sim.advance(sp, t[0] - sim.t)
        truths = [sim.truth()]
        for _ in range(4):
            sim.advance(None, H)
            truths.append(sim.truth())
        c = truths[2]
        p = np.array([tr.p_G_A for tr in truths])
        q = np.array([tr.q_G_A for tr in truths])
        p_dd = d2(p)
        expect = dynamics.relative_acceleration(c.u_G, c.a_app_G, c.omega_G, c.alpha_G,
                                                c.p_G_A, c.v_G_A)
        tol = 1e-6 * (1 + np.linalg.norm(p_dd))
        np.testing.assert_allclose(expect, p_dd, atol=tol)
        np.testing.assert_allclose(c.a_G_A, p_dd, atol=tol)
        np.testing.assert_allclose(d1(p), c.v_G_A, atol=1e-8)          # eq. (1.2)
        q_dot = dynamics.relative_attitude_rate(c.q_G_A, c.uav.omega_A, c.omega_G)
        np.testing.assert_allclose(d1(q), q_dot, atol=1e-8)            # eq. (1.9)
        # the same u as thrust and drag written out
        u = (c.R_G_A @ [0, 0, c.uav.thrust]
             - sim.scenario.uav.drag * c.ugv.R_W_G.T @ c.uav.v_W_A)
        np.testing.assert_allclose(c.u_G, u, atol=1e-12)


# -- the sign of every term ------------------------------------------------------------------

def test_centrifugal_term_points_away_from_the_axis():
    w = np.array([0.0, 0.0, 2.0])
    assert dynamics.centrifugal(w, [1.5, 0.0, 0.0])[0] == pytest.approx(+4.0 * 1.5)
    assert dynamics.centrifugal(w, [0.0, -1.0, 3.0]) @ [0, -1, 0] == pytest.approx(4.0)


def test_coriolis_for_v_along_x_and_omega_along_z_points_to_minus_y():
    c = dynamics.coriolis([0, 0, 1.0], [2.0, 0, 0])
    np.testing.assert_allclose(c, [0, -4.0, 0])


def test_euler_term_opposes_the_spin_up():
    """Spin-up about +z: a point on +x is left behind, i.e. pushed towards -y."""
    np.testing.assert_allclose(dynamics.euler([0, 0, 2.0], [1.0, 0, 0]), [0, -2.0, 0])


def test_apparent_acceleration_at_rest_is_plus_g_and_forward_acceleration_is_positive():
    rest = Simulator(from_mapping({'noise': {'scale': 0.0}})).truth()
    np.testing.assert_allclose(rest.a_app_G, [0, 0, GRAVITY], atol=1e-12)
    sc = from_mapping({'ugv': {'segments': [{'duration': 5.0, 'accel': 2.0}]}})
    sim = Simulator(sc)
    sim.advance(None, 1.0)
    assert sim.truth().a_app_G[0] == pytest.approx(2.0)


def _world_and_relative(traj, uav_state, t):
    ugv = traj.state(t)
    p_W_A, v_W_A = uav_state(t)
    return relative_from_world(ugv.p_W_G, ugv.v_W_G, ugv.R_W_G, ugv.omega_G, p_W_A, v_W_A,
                               np.eye(3))


def test_coriolis_seen_from_a_spinning_ugv_deflects_a_free_uav_to_the_right():
    """A UAV moving at constant world velocity +x over a UGV spinning at +w about z (axis at
    the UAV): in G it accelerates -2 w x v = -y (eq. 1.8, no centrifugal on the axis)."""
    w = 1.5
    traj = UgvTrajectory(UgvConfig(yaw_rate=w))
    t = np.array([-2, -1, 0, 1, 2]) * H
    p = np.array([_world_and_relative(traj, lambda s: ([s, 0, 1.5], [1, 0, 0]), s)[0]
                  for s in t])
    np.testing.assert_allclose(d2(p), [0, -2 * w * 1.0, 0], atol=1e-6)


def test_world_fixed_uav_off_axis_appears_to_circle_backwards():
    """World-fixed point at p_G = [1, 0, h] over a UGV spinning at +w: v_G = -w x p (along -y)
    and a_G = -w^2 p_perp (the net of Coriolis +2 w^2 and centrifugal -w^2 outward)."""
    w = 0.8
    traj = UgvTrajectory(UgvConfig(yaw_rate=w))
    t = np.array([-2, -1, 0, 1, 2]) * H
    rel = [_world_and_relative(traj, lambda s: ([1, 0, 1.5], [0, 0, 0]), s) for s in t]
    p = np.array([r[0] for r in rel])
    np.testing.assert_allclose(rel[2][1], [0, -w, 0], atol=1e-12)
    np.testing.assert_allclose(d2(p), [-w * w, 0, 0], atol=1e-6)
    parts = (dynamics.coriolis([0, 0, w], rel[2][1]), dynamics.centrifugal([0, 0, w], p[2]))
    np.testing.assert_allclose(parts[0], [-2 * w * w, 0, 0], atol=1e-12)
    np.testing.assert_allclose(parts[1], [+w * w, 0, 0], atol=1e-12)


def test_station_keeping_off_axis_needs_thrust_tilted_towards_the_axis():
    """Trim of a UGV spinning in place with the reference at x = 1 m: u_G,x = -w^2 r."""
    w = 1.2
    sc = from_mapping({'ugv': {'yaw_rate': w}, 'reference': {'position': [1.0, 0.0, 1.5]},
                       'noise': {'scale': 0.0}})
    tr = Simulator(sc).truth()
    assert tr.u_G[0] == pytest.approx(-w * w * 1.0, rel=1e-9)
    np.testing.assert_allclose(tr.a_G_A, 0, atol=1e-9)


def test_trim_holds_constant_circular_motion_open_loop():
    """Constant circle (sweep template): the initial trim is an equilibrium, held open loop."""
    sim = Simulator(load_scenario('sweep_base', {'noise.scale': 0.0}))
    start = sim.truth()
    assert np.linalg.norm(start.q_G_A[1:]) > 0.01   # tilted towards the axis and the drag
    sim.advance(None, 1.0)
    tr = sim.truth()
    np.testing.assert_allclose(tr.p_G_A, start.p_G_A, atol=1e-6)
    np.testing.assert_allclose(tr.v_G_A, 0, atol=1e-6)
    np.testing.assert_allclose(tr.q_G_A, start.q_G_A, atol=1e-6)


# -- IMU at a lever arm ----------------------------------------------------------------------

def _imu_samples(msgs):
    return [m for m in msgs if isinstance(m, ImuSample)]


def test_imu_at_rest_on_level_ground_reads_plus_g():
    sc = from_mapping({'noise': {'scale': 0.0}, 'imu': {'lever_arm': [0.5, -0.3, 0.4]}})
    for m in _imu_samples(Simulator(sc).advance(None, 0.1)):
        np.testing.assert_allclose(m.accel, [0, 0, GRAVITY], atol=1e-12)
        np.testing.assert_allclose(m.gyro, 0, atol=1e-15)


def test_imu_mounting_rotation_rotates_the_readings():
    rpy = (np.pi / 2, 0.0, 0.3)   # roll 90 deg: the IMU's y axis points up
    sc = from_mapping({'noise': {'scale': 0.0}, 'imu': {'mount_rpy': list(rpy)},
                       'ugv': {'yaw_rate': 0.5}})
    m = _imu_samples(Simulator(sc).advance(None, 0.0))[0]
    R_G_IMU = Rotation.from_euler('ZYX', rpy[::-1]).as_matrix()
    w, r = np.array([0, 0, 0.5]), np.array(sc.imu.lever_arm)
    np.testing.assert_allclose(m.gyro, R_G_IMU.T @ w, atol=1e-12)
    f_G = np.array([0, 0, GRAVITY]) + np.cross(w, np.cross(w, r))
    np.testing.assert_allclose(m.accel, R_G_IMU.T @ f_G, atol=1e-12)
    assert m.accel[1] == pytest.approx(GRAVITY)   # gravity reaction along the IMU's y axis


def test_imu_lever_arm_centripetal_points_to_the_axis_and_tangential_follows_alpha():
    r = [0.3, 0.0, 0.0]
    spin = from_mapping({'noise': {'scale': 0.0}, 'imu': {'lever_arm': r},
                         'ugv': {'yaw_rate': 2.0}})
    m = _imu_samples(Simulator(spin).advance(None, 0.0))[0]
    np.testing.assert_allclose(m.accel, [-4.0 * 0.3, 0, GRAVITY], atol=1e-12)
    spin_up = from_mapping({'noise': {'scale': 0.0}, 'imu': {'lever_arm': r},
                            'ugv': {'segments': [{'duration': 1.0, 'yaw_accel': 3.0}]}})
    m = _imu_samples(Simulator(spin_up).advance(None, 0.0))[0]
    np.testing.assert_allclose(m.accel, [0, 3.0 * 0.3, GRAVITY], atol=1e-12)


@pytest.mark.parametrize('seed', [5, 6])
def test_imu_specific_force_matches_the_imu_point_in_world(seed):
    """accel = R_IMU_W (d^2/dt^2 (p_W_G + R_W_G r_G) - g_W) on random 6-DoF motion."""
    sc = random_scenario(seed)
    sim = Simulator(sc)
    r_G = np.array(sc.imu.lever_arm)
    R_G_IMU = Rotation.from_euler('ZYX', sc.imu.mount_rpy[::-1]).as_matrix()
    msgs = _imu_samples(sim.advance(None, sim.ugv.starts[-1] + 1.0))
    checked = 0
    for m in msgs[20::97]:
        t = np.array([-2, -1, 0, 1, 2]) * H + m.t
        if np.any(np.abs(sim.ugv.starts - m.t) < 3 * H):
            continue
        points = np.array([sim.ugv.position(s) + sim.ugv.kinematics(s).R_W_G @ r_G for s in t])
        R_W_G = sim.ugv.kinematics(m.t).R_W_G
        expect = R_G_IMU.T @ R_W_G.T @ (d2(points) - G_W)
        np.testing.assert_allclose(m.accel, expect, atol=1e-6)
        w = sim.ugv.kinematics(m.t).omega_G
        np.testing.assert_allclose(m.gyro, R_G_IMU.T @ w, atol=1e-12)
        checked += 1
    assert checked >= 5


def test_specific_force_at_the_origin_is_the_apparent_acceleration():
    a = np.array([0.1, 0.2, 9.0])
    np.testing.assert_allclose(specific_force_at(a, [0, 0, 1.0], [0, 0, 0.5], [0, 0, 0]), a)


# -- relative-state sensor and noise ---------------------------------------------------------

def _relative(msgs):
    return [m for m in msgs if isinstance(m, RelativeState)]


def test_noiseless_relative_state_equals_truth_and_inverts_eqs_1_1_1_2():
    sim = Simulator(random_scenario(7))
    sim.advance(Setpoint(0.0, 10.5, np.array([0.4, -0.3, 0.8])), 0.5)
    for _ in range(5):
        m = _relative(sim.advance(None, 0.1))[-1]
        tr = sim.truth()
        assert m.t == pytest.approx(tr.t, abs=1e-12)
        np.testing.assert_allclose(m.p_G_A, tr.p_G_A, atol=1e-12)
        np.testing.assert_allclose(m.v_G_A, tr.v_G_A, atol=1e-12)
        np.testing.assert_allclose(m.q_G_A, tr.q_G_A, atol=1e-12)
        u, a = tr.ugv, tr.uav
        np.testing.assert_allclose(u.p_W_G + u.R_W_G @ m.p_G_A, a.p_W_A, atol=1e-12)  # (1.1)
        np.testing.assert_allclose(u.v_W_G + u.R_W_G @ (np.cross(u.omega_G, m.p_G_A) + m.v_G_A),
                                   a.v_W_A, atol=1e-12)                                 # (1.2)
        np.testing.assert_allclose(u.R_W_G @ quat_to_rot(m.q_G_A), a.R_W_A, atol=1e-12)


def _run(scenario, duration=20.0):
    sim = Simulator(scenario)
    return sim.advance(None, duration)


def _split(msgs):
    imu = _imu_samples(msgs)
    rel = _relative(msgs)
    return (np.array([m.gyro for m in imu]), np.array([m.accel for m in imu]),
            np.array([m.p_G_A for m in rel]), np.array([m.v_G_A for m in rel]),
            np.array([m.q_G_A for m in rel]))


@pytest.mark.parametrize('scale', [1.0, 4.0])
def test_noise_statistics_match_the_configured_stds(scale):
    base = load_scenario('high_dynamic')
    noisy = load_scenario('high_dynamic', {'noise.scale': scale})
    clean = load_scenario('high_dynamic', {'noise.scale': 0.0})
    a, b = _split(_run(noisy)), _split(_run(clean))
    n = base.noise
    for got, ref, sigma in zip(a[:4], b[:4], (n.gyro, n.accel, n.position, n.velocity),
                               strict=True):
        err = got - ref
        assert np.abs(err.mean(axis=0)).max() < 4 * scale * sigma / np.sqrt(len(err))
        np.testing.assert_allclose(err.std(axis=0), scale * sigma, rtol=0.08)
    dq = np.array([quat_multiply(qc * [1, -1, -1, -1], qn) for qn, qc in zip(a[4], b[4],
                                                                              strict=True)])
    rotvec = Rotation.from_quat(dq[:, [1, 2, 3, 0]]).as_rotvec()
    np.testing.assert_allclose(rotvec.std(axis=0), scale * n.attitude, rtol=0.08)


def test_same_seed_same_output_other_seed_other_output_and_chunking_is_irrelevant():
    sc = load_scenario('low_dynamic')
    one = _split(_run(sc, 2.0))
    sim = Simulator(sc)
    chunks = []
    for _ in range(200):
        chunks += sim.advance(None, 0.01)
    for x, y in zip(one, _split(chunks), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)   # float round-off of t only
    again = _split(_run(sc, 2.0))
    for x, y in zip(one, again, strict=True):
        np.testing.assert_array_equal(x, y)
    other = _split(_run(load_scenario('low_dynamic', {'seed': 1}), 2.0))
    for x, y in zip(one, other, strict=True):
        assert not np.allclose(x, y)


def test_noise_streams_are_independent_of_other_sensors_rates():
    a = _split(_run(load_scenario('low_dynamic'), 1.0))
    b = _split(_run(load_scenario('low_dynamic', {'imu.rate': 400.0}), 1.0))
    np.testing.assert_array_equal(a[2], b[2])    # relative position noise unchanged
    np.testing.assert_array_equal(a[4], b[4])


# -- simulator API ---------------------------------------------------------------------------

def test_messages_are_time_ordered_exactly_stamped_and_each_emitted_once():
    sc = load_scenario('case1_linear_accel', {'imu.rate': 300.0, 'relative.rate': 70.0})
    sim = Simulator(sc)
    msgs = sim.advance(None, 0.0)
    assert [m.t for m in msgs] == [0.0, 0.0]
    durations = np.random.default_rng(0).uniform(0.0, 0.03, 200)
    for d in durations:
        msgs += sim.advance(None, float(d))
    t = np.array([m.t for m in msgs])
    assert np.all(np.diff(t) >= 0)
    imu_t = np.array([m.t for m in msgs if isinstance(m, ImuSample)])
    rel_t = np.array([m.t for m in msgs if isinstance(m, RelativeState)])
    end = float(np.sum(durations))
    np.testing.assert_array_equal(imu_t, np.arange(len(imu_t)) / 300.0)
    np.testing.assert_array_equal(rel_t, np.arange(len(rel_t)) / 70.0)
    assert len(imu_t) == int(np.floor(end * 300.0 + 1e-9)) + 1
    assert len(rel_t) == int(np.floor(end * 70.0 + 1e-9)) + 1
    assert sim.t == pytest.approx(end, abs=1e-9)


def test_off_grid_relative_sample_is_of_the_state_at_its_stamp():
    """A relative sample between physics steps (7 Hz vs 1 kHz): the integrator stops at the
    stamp, so the sample equals the truth of a run that ends exactly there."""
    sc = load_scenario('high_dynamic', {'noise.scale': 0.0, 'relative.rate': 7.0})
    sp = Setpoint(0.0, 11.0, np.array([0.5, 0.2, -0.4]))
    m = next(x for x in _relative(Simulator(sc).advance(sp, 0.2)) if x.t == 1.0 / 7.0)
    sim = Simulator(sc)
    sim.advance(sp, 1.0 / 7.0)
    tr = sim.truth()
    np.testing.assert_allclose(m.p_G_A, tr.p_G_A, atol=1e-12)
    np.testing.assert_allclose(m.v_G_A, tr.v_G_A, atol=1e-12)
    assert np.linalg.norm(tr.v_G_A) * 1e-4 > 1e-12   # a 0.1 ms stamp error would show


def test_twenty_second_scenario_runs_fast_at_1_khz_physics():
    sc = load_scenario('high_dynamic')
    sim = Simulator(sc)
    t0 = time.perf_counter()
    n = 0
    while sim.t < sc.duration - 1e-9:
        n += len(sim.advance(Setpoint(sim.t, 9.9, np.zeros(3)), 0.01))
        sim.truth()
    wall = time.perf_counter() - t0
    assert n == 20 * 200 + 1 + 20 * 100 + 1
    assert wall < 10.0, f'20 s scenario took {wall:.2f} s of wall time'


# -- latency ---------------------------------------------------------------------------------

def test_delayed_relative_sample_is_the_undelayed_truth_latency_earlier():
    """relative.latency = 30 ms: the sample delivered at t is the state at t - 30 ms (stamped
    so), equal to an undelayed run's sample and truth there; nothing else changes."""
    sc = load_scenario('high_dynamic', {'noise.scale': 0.0})
    late = Simulator(replace(sc, **{'relative.latency': 0.03}))
    now = Simulator(sc)
    first_late, first_now = late.advance(None, 0.0), now.advance(None, 0.0)
    assert not _relative(first_late) and len(first_late) == len(first_now) - 1
    rng = np.random.default_rng(3)
    truth_at = {0: (_relative(first_now)[0], now.truth())}
    delivered = []
    for _ in range(60):
        sp = Setpoint(0.0, 9.81 + rng.uniform(-2, 2), rng.uniform(-1, 1, 3))
        msgs = _relative(late.advance(sp, 0.01))
        delivered += [(late.t, m) for m in msgs]
        for m in _relative(now.advance(sp, 0.01)):
            truth_at[round(m.t * 100)] = (m, now.truth())
    assert len(delivered) == 60 - 2           # the first three samples wait 30 ms
    for t_deliver, m in delivered:
        assert m.t == pytest.approx(t_deliver - 0.03, abs=1e-9)
        ref, tr = truth_at[round(m.t * 100)]
        assert ref.t == m.t
        np.testing.assert_allclose(m.p_G_A, tr.p_G_A, atol=1e-12)
        np.testing.assert_allclose(m.v_G_A, tr.v_G_A, atol=1e-12)
        np.testing.assert_allclose(m.q_G_A, ref.q_G_A, atol=1e-12)
    # the delivered state is visibly older than the truth at delivery
    m = delivered[-1][1]
    assert np.linalg.norm(m.p_G_A - late.truth().p_G_A) > 1e-3


def test_delayed_imu_sample_is_the_undelayed_sample_latency_later():
    """imu.latency = 25 ms: the IMU samples are those of an undelayed run (the same noise),
    each delivered 25 ms after its stamp, in order; the relative samples are unchanged."""
    sc = load_scenario('high_dynamic')
    late = Simulator(replace(sc, **{'imu.latency': 0.025}))
    now = Simulator(sc)
    got, sent, rel_late, rel_now = [], {}, [], []
    for _ in range(40):
        sp = Setpoint(0.0, 9.81, np.zeros(3))
        for m in late.advance(sp, 0.01):
            if isinstance(m, ImuSample):
                got.append((late.t, m))
            else:
                rel_late.append(m)
        for m in now.advance(sp, 0.01):
            if isinstance(m, ImuSample):
                sent[round(m.t * 200)] = m
            else:
                rel_now.append(m)
    assert len(got) == len(sent) - 5               # the last 25 ms are still on their way
    for t_deliver, m in got:
        assert t_deliver - 0.01 - 1e-9 < m.t + 0.025 <= t_deliver + 1e-9
        ref = sent[round(m.t * 200)]
        assert m.t == ref.t
        np.testing.assert_array_equal(m.gyro, ref.gyro)
        np.testing.assert_array_equal(m.accel, ref.accel)
    assert [m.t for _, m in got] == sorted(m.t for _, m in got)
    assert [(m.t, tuple(m.p_G_A)) for m in rel_late] == [(m.t, tuple(m.p_G_A)) for m in rel_now]


def test_delayed_command_acts_command_latency_after_it_is_given():
    """uav.command_latency = 20 ms is the same flight as sending each setpoint 20 ms later."""
    sc = load_scenario('high_dynamic', {'noise.scale': 0.0})
    s1 = Setpoint(0.0, 12.0, np.array([0.8, -0.5, 0.3]))
    s2 = Setpoint(0.0, 7.0, np.array([-1.0, 0.6, 0.0]))
    late = Simulator(replace(sc, **{'uav.command_latency': 0.02}))
    late.advance(s1, 0.1)
    late.advance(s2, 0.2)
    shifted = Simulator(sc)
    shifted.advance(None, 0.02)                 # the initial trim command holds
    shifted.advance(s1, 0.1)
    shifted.advance(s2, 0.18)
    prompt = Simulator(sc)
    prompt.advance(s1, 0.1)
    prompt.advance(s2, 0.2)
    a, b, c = late.truth().uav, shifted.truth().uav, prompt.truth().uav
    np.testing.assert_allclose(a.p_W_A, b.p_W_A, atol=1e-9)
    np.testing.assert_allclose(a.q_W_A, b.q_W_A, atol=1e-9)
    np.testing.assert_allclose(a.omega_A, b.omega_A, atol=1e-9)
    assert a.thrust == pytest.approx(b.thrust, abs=1e-9)
    assert np.linalg.norm(a.q_W_A - c.q_W_A) > 1e-3   # the delay shows
