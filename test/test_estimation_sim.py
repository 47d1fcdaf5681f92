"""Estimators against the simulator's ground truth on the paper's scenarios."""
import numpy as np
import pytest

from coni_tracker.config import ControllerConfig
from coni_tracker.params import replace
from coni_tracker.preprocessing import ImuPreprocessor
from coni_tracker.types import ImuSample
from coni_tracker.ukf import PlatformUkf
from sim_bridge.closed_loop import controller_for
from sim_bridge.scenario import load_scenario
from sim_bridge.simulator import Simulator


def _estimate(name, duration=10.0, lever_arm_in='preprocessor', on_ticks=True):
    """Feed a scenario's UGV IMU through preprocessor + UKF (as the UKF node builds it: on the
    control ticks, or without ticks one update per sample); the raw measurements with the
    truth at their sample times, the estimates with the truth at the filter time after each
    update."""
    scenario = load_scenario(name, {'duration': duration})
    cfg = replace(controller_for(scenario, ControllerConfig()),
                  **{'preprocess.lever_arm_in': lever_arm_in})
    sim = Simulator(scenario)
    pre = ImuPreprocessor(cfg.preprocess)
    ukf = PlatformUkf.from_config(cfg.preprocess, cfg.ukf, tick=cfg.mpc.dt if on_ticks else None)
    raw, est = [], []
    for _ in range(int(duration / 0.01)):
        for m in sim.advance(None, 0.01):
            if not isinstance(m, ImuSample):
                continue
            meas = pre.update(m)
            if meas is None:
                continue
            updates = ukf.filter_updates
            ukf.update(meas)
            raw.append((m.t, meas.alpha_G, meas.a_app_G, meas.f_imu_G))
            if ukf.filter_updates > updates:
                x = ukf.estimate()
                est.append((x.t, x.alpha_G, x.a_app_G))
    out = {}
    for rows, keys in ((raw, ('t', 'alpha_raw', 'a_app_raw', 'f')),
                       (est, ('t_ukf', 'alpha_ukf', 'a_app_ukf'))):
        t = np.array([r[0] for r in rows])
        keep = t > 1.0   # after the filters' start-up
        out.update({k: np.array([r[i] for r in rows])[keep] for i, k in enumerate(keys)})
        truth = sim.ugv.kinematics(t[keep])
        suffix = '' if keys[0] == 't' else '_at_ukf'
        out['alpha_true' + suffix] = truth.alpha_G
        out['a_app_true' + suffix] = truth.a_app_G
    return out


def _rmse(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.mark.parametrize('name', ['high_dynamic', 'case3_angular_accel'])
def test_ukf_alpha_is_at_least_twice_as_good_as_the_filtered_derivative(name):
    e = _estimate(name)
    raw = _rmse(e['alpha_raw'], e['alpha_true'])
    ukf = _rmse(e['alpha_ukf'], e['alpha_true_at_ukf'])
    assert ukf < raw / 2.0, (ukf, raw)


@pytest.mark.parametrize('name', ['high_dynamic', 'case3_angular_accel'])
@pytest.mark.parametrize('placement, on_ticks', [('preprocessor', True), ('preprocessor', False),
                                                 ('ukf', True)])
def test_ukf_a_app_error_is_below_twice_the_accelerometer_noise(name, placement, on_ticks):
    """The default (paper placement, one update per 100 Hz tick), the per-sample filter, and
    the lever arm in h(x), for which `from_config` updates per sample whatever the ticks
    (batched, it misses the bound on high_dynamic: see `PlatformUkf.from_config`)."""
    e = _estimate(name, lever_arm_in=placement, on_ticks=on_ticks)
    assert _rmse(e['a_app_ukf'], e['a_app_true_at_ukf']) < 2 * 0.12


def test_lever_arm_compensation_removes_the_centripetal_bias():
    """At 2 rad/s yaw an IMU 0.3 m ahead reads omega^2 r = 1.2 m/s^2 of centripetal force."""
    e = _estimate('case2_angular_velocity', duration=8.0)
    late = e['t'] > 4.0   # yaw rate held at 2 rad/s
    bias_raw = np.mean(e['f'][late] - e['a_app_true'][late], axis=0)
    late_ukf = e['t_ukf'] > 4.0
    bias_comp = np.mean(e['a_app_ukf'][late_ukf] - e['a_app_true_at_ukf'][late_ukf], axis=0)
    assert np.linalg.norm(bias_raw) > 1.0
    assert np.linalg.norm(bias_comp) < 0.05
