"""Scenario schema: the documented YAML loads, bad keys and values are named, shipped files load."""
import textwrap

import numpy as np
import pytest

from coni_tracker.params import ConfigError, to_dict
from coni_tracker.types import Setpoint
from sim_bridge.scenario import SCENARIO_DIR, Scenario, from_mapping, load_scenario, sweep_scenario
from sim_bridge.simulator import Simulator
from sim_bridge.ugv import UgvTrajectory

SCHEMA_EXAMPLE = textwrap.dedent("""\
    name: high_dynamic
    duration: 20.0             # s
    seed: 0
    reference:                 # desired relative state in G, eq. (1.12)
      position: [0.0, 0.0, 1.5]
      yaw: 0.0
    ugv:
      speed: 0.0               # initial forward speed, m/s
      yaw_rate: 0.0            # initial yaw rate, rad/s
      segments:                # applied in order; after the last one the state is held
        - {duration: 2.0, accel: 2.5, yaw_accel: 0.0}    # m/s^2 forward, rad/s^2
      terrain: {roll: 0.05, pitch: 0.05, frequency: 0.5} # amplitudes rad, Hz
    imu:
      lever_arm: [0.3, 0.0, 0.2]   # IMU position in G, m
    noise:                     # standard deviations; defaults = paper section 5.1.1
      gyro: 0.15               # rad/s
      accel: 0.12              # m/s^2
      position: 0.02           # m, relative position measurement
      velocity: 0.05           # m/s
      attitude: 0.01           # rad
      scale: 1.0               # multiplies all of the above
    """)

SHIPPED = sorted(SCENARIO_DIR.glob('*.yaml'))


def write(tmp_path, text):
    path = tmp_path / 'scenario.yaml'
    path.write_text(text)
    return path


def test_schema_example_loads_with_its_values_and_the_documented_defaults(tmp_path):
    sc = load_scenario(write(tmp_path, SCHEMA_EXAMPLE))
    assert isinstance(sc, Scenario)
    assert sc.name == 'high_dynamic' and sc.duration == 20.0 and sc.seed == 0
    assert sc.reference.position == (0.0, 0.0, 1.5)
    seg, = sc.ugv.segments
    assert (seg.duration, seg.accel, seg.yaw_accel) == (2.0, 2.5, 0.0)
    assert (sc.ugv.terrain.roll, sc.ugv.terrain.pitch, sc.ugv.terrain.frequency) == (
        0.05, 0.05, 0.5)
    assert sc.imu.lever_arm == (0.3, 0.0, 0.2)
    assert (sc.noise.gyro, sc.noise.accel, sc.noise.scale) == (0.15, 0.12, 1.0)
    # extra keys with defaults
    assert sc.imu.rate == 200.0 and sc.relative.rate == 100.0
    assert sc.uav.tau_rate == 0.03 and sc.uav.tau_thrust == 0.04 and sc.uav.drag == 0.1
    assert (sc.uav.thrust_min, sc.uav.thrust_max, sc.uav.rate_max) == (0.0, 25.0, 8.0)
    assert sc.uav.physics_rate == 1000.0 and sc.initial_offset == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('bad, key', [
    ('ugv:\n  terrian: {roll: 0.1}\n', 'ugv.terrian'),
    ('noise:\n  gyro_std: 0.1\n', 'noise.gyro_std'),
    ('ugv:\n  segments:\n    - {duration: 1.0, acc: 2.0}\n', 'ugv.segments[0].acc'),
    ('speed: 3.0\n', 'speed'),
])
def test_unknown_key_is_rejected_and_named(tmp_path, bad, key):
    with pytest.raises(ConfigError) as err:
        load_scenario(write(tmp_path, bad))
    assert f'unknown key(s): {key} ' in str(err.value)


@pytest.mark.parametrize('bad, key', [
    ('imu:\n  rate: 10.0\n', 'imu.rate'),
    ('uav:\n  physics_rate: 200.0\n', 'uav.physics_rate'),
    ('noise:\n  gyro: -0.1\n', 'noise.gyro'),
    ('duration: 0.0\n', 'duration'),
    ('ugv:\n  segments:\n    - {duration: 1.0}\n    - {duration: 1.0, accel: 99.0}\n',
     'ugv.segments[1].accel'),
    ('imu:\n  lever_arm: [0.0, 0.0, 50.0]\n', 'imu.lever_arm[2]'),
    ('ugv:\n  terrain: {roll: 2.0}\n', 'ugv.terrain.roll'),
])
def test_out_of_range_value_is_rejected_and_named(tmp_path, bad, key):
    with pytest.raises(ConfigError) as err:
        load_scenario(write(tmp_path, bad))
    assert key in str(err.value)


def test_cross_field_checks_name_their_section(tmp_path):
    with pytest.raises(ConfigError, match='uav'):
        load_scenario(write(tmp_path, 'uav:\n  thrust_min: 30.0\n  thrust_max: 20.0\n'))
    with pytest.raises(ConfigError, match='tau_rate'):
        load_scenario(write(tmp_path, 'uav:\n  tau_rate: 0.0005\n'))
    assert load_scenario(write(tmp_path, 'uav:\n  tau_rate: 0.0\n')).uav.tau_rate == 0.0


def test_overrides_are_validated():
    assert load_scenario('high_dynamic', {'noise.scale': 4.0}).noise.scale == 4.0
    with pytest.raises(ConfigError, match=r'noise\.scale'):
        load_scenario('high_dynamic', {'noise.scale': -1.0})


def test_all_paper_scenarios_are_shipped():
    names = {p.stem for p in SHIPPED}
    assert {'low_dynamic', 'high_dynamic', 'extreme_high_v_low_w', 'case1_linear_accel',
            'case2_angular_velocity', 'case3_angular_accel', 'sweep_base'} <= names


@pytest.mark.parametrize('path', SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_loads_documents_itself_and_simulates(path):
    text = path.read_text()
    header = text.split('\nname:')[0]
    sc = load_scenario(path)
    assert text.startswith('#') and sc.name == path.stem
    if sc.name.startswith('px4_'):               # PX4 SITL runs: the vehicle it measured
        assert 'PX4' in header
    elif sc.uavs:                                # several UAVs: says what keeps them apart
        assert 'UAVs' in header and 'apart' in header
    else:                                        # the paper's experiments: 20 s each
        assert 'section' in header and sc.duration == 20.0
    assert from_mapping(to_dict(sc)) == sc           # round trip
    sim = Simulator(sc)
    msgs = sim.advance_fleet({}, 0.05)
    assert len(msgs) == 11 + 6 * len(sc.fleet)
    for uav in sc.fleet:
        assert np.all(np.isfinite(sim.truth(uav.name).p_G_A))


def _profile(name):
    sc = load_scenario(name)
    k = UgvTrajectory(sc.ugv).kinematics(np.linspace(0.0, sc.duration, 4001))
    return sc, k


def test_scenarios_have_the_dynamics_the_paper_describes():
    _, k = _profile('high_dynamic')
    forward = np.einsum('ni,ni->n', k.a_W_G, k.R_W_G[:, :, 0])
    assert forward.max() == pytest.approx(2.5) and forward.min() == pytest.approx(-2.5)
    assert 0.9 < np.abs(k.omega_G[:, 2]).max() < 1.2
    _, k = _profile('extreme_high_v_low_w')
    assert k.speed[-1] == pytest.approx(3.0) and k.omega_G[-1, 2] == pytest.approx(0.2, abs=0.02)
    _, k = _profile('case1_linear_accel')
    np.testing.assert_allclose(k.omega_G, 0.0)
    assert set(np.round(np.unique(np.round(k.a_W_G[:, 0], 6)), 3)) == {-2.5, 0.0, 2.5}
    _, k = _profile('case2_angular_velocity')
    np.testing.assert_allclose(k.speed, 1.0)
    assert k.omega_G[:, 2].max() == pytest.approx(2.0)
    _, k = _profile('case3_angular_accel')
    assert np.abs(k.alpha_G[:, 2]).max() == pytest.approx(2.0)
    sc, k = _profile('sweep_base')
    np.testing.assert_allclose(k.omega_G[:, 2], sc.ugv.yaw_rate)
    np.testing.assert_allclose(k.speed, sc.ugv.speed)


def test_sweep_scenario_sets_r_v_omega_alpha():
    base = load_scenario('sweep_base')
    sc = sweep_scenario(base, r=1.7, v=2.0, omega=0.3, alpha=0.2)
    assert sc.reference.position == (1.7, 0.0, 1.5)
    k = UgvTrajectory(sc.ugv).kinematics(np.linspace(0.0, sc.duration, 2000, endpoint=False))
    np.testing.assert_allclose(k.speed, 2.0)
    np.testing.assert_allclose(np.abs(k.alpha_G[:, 2]), 0.2)
    assert k.omega_G[:, 2].min() == pytest.approx(0.3)
    assert k.omega_G[:, 2].max() == pytest.approx(0.3 + 0.2 * 2.0)
    flat = sweep_scenario(base, r=0.5, v=0.2, omega=2.0)
    assert flat.ugv.segments[0].yaw_accel == 0.0 and flat.ugv.yaw_rate == 2.0


def test_initial_offset_starts_the_uav_off_the_reference():
    sc = load_scenario('low_dynamic', {'initial_offset': [0.2, -0.1, 0.3]})
    tr = Simulator(sc).truth()
    np.testing.assert_allclose(tr.p_G_A, [0.2, -0.1, 1.8], atol=1e-12)
    np.testing.assert_allclose(tr.v_G_A, 0.0, atol=1e-12)


FLEET = {'uavs': [{'name': 'lead', 'reference': {'position': [1.0, 0.5, 2.0], 'yaw': 0.3}},
                  {'name': 'wing', 'reference': {'position': [-1.0, -0.5, 1.5]},
                   'initial_offset': [0.1, 0.0, -0.1]}]}


def test_a_fleet_flies_each_uav_as_if_it_were_alone():
    """Each UAV of `uavs:` moves exactly as the one UAV of a scenario with its reference (same
    setpoints, world truth), and its relative samples come under its name at the sensor rate."""
    fleet = Simulator(load_scenario('high_dynamic', FLEET))
    alone = {u.name: Simulator(load_scenario('high_dynamic', {
        'reference.position': list(u.reference.position), 'reference.yaw': u.reference.yaw,
        'initial_offset': list(u.initial_offset)})) for u in fleet.scenario.uavs}
    rng = np.random.default_rng(3)
    names = {'lead': 0, 'wing': 0, None: 0}
    for _ in range(150):
        sps = {n: Setpoint(t=0.0, thrust=9.81 + rng.normal(), rates_A=0.2 * rng.normal(size=3))
               for n in alone}
        msgs = fleet.advance_fleet(sps, 0.01)
        for n, sim in alone.items():
            sim.advance(sps[n], 0.01)
        for n, _ in msgs:
            names[n] += 1
        times = [m.t for _, m in msgs]
        assert times == sorted(times)
    for n, sim in alone.items():
        np.testing.assert_array_equal(fleet.truth(n).p_G_A, sim.truth().p_G_A)
        np.testing.assert_array_equal(fleet.truth(n).q_G_A, sim.truth().q_G_A)
    rate = fleet.scenario.relative.rate
    assert names['lead'] == names['wing'] == pytest.approx(1.5 * rate, abs=2)
    assert names[None] == pytest.approx(1.5 * fleet.scenario.imu.rate, abs=2)
    with pytest.raises(ValueError, match='name one'):
        fleet.truth()
    with pytest.raises(ValueError, match='no UAV named'):
        fleet.advance_fleet({'ghost': None}, 0.01)


@pytest.mark.parametrize('bad, match', [
    ({'uavs': [{'name': 'a'}, {'name': 'a'}]}, 'names must differ'),
    ({'uavs': [{'name': '1a'}]}, 'uavs'),
    ({'uavs': [{'name': 'a'}], 'reference': {'position': [0.0, 0.0, 3.0]}}, 'not at the top'),
])
def test_a_bad_fleet_is_rejected_and_named(bad, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(bad)
