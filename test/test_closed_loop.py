"""Closed loop against the world-frame simulator: every variant flies; compensation matters."""
import numpy as np
import pytest

from coni_tracker.config import VARIANTS, ControllerConfig
from coni_tracker.params import replace
from sim_bridge.closed_loop import run_closed_loop
from sim_bridge.scenario import load_scenario

# the first 6 s of case 2: the yaw rate ramps 0.5 -> 2 rad/s with the reference 1 m off-axis
CASE2 = load_scenario('case2_angular_velocity', {'duration': 6.0})


@pytest.fixture(scope='module')
def results():
    return {v: run_closed_loop(CASE2, replace(ControllerConfig(), variant=v))
            for v in VARIANTS}


@pytest.mark.parametrize('variant', list(VARIANTS))
def test_every_variant_flies_with_finite_setpoints(results, variant):
    r = results[variant]
    assert np.all(np.isfinite(r.series['thrust'])) and np.all(np.isfinite(r.series['rates']))
    assert r.metrics['fallback_fraction'] < 0.005
    assert r.metrics['rmse'] < 0.6


def test_full_tracks_within_5_cm_and_beats_the_baseline(results):
    full, base = results['full'].metrics, results['mpc_only'].metrics
    assert full['rmse'] < 0.05
    assert full['rmse'] < 0.6 * base['rmse']


def test_compensation_is_what_matters_at_high_yaw_rate(results):
    """Without the centrifugal term (omega^2 r = 4 m/s^2 at the end) the error grows."""
    assert results['full'].metrics['ss_rmse'] < 0.5 * results['no_comp'].metrics['ss_rmse']


def test_scheduling_softens_the_controller_under_strong_dynamics(results):
    """eta rises with the yaw rate, and the scheduled input is smoother than fixed weights."""
    s = results['full'].series
    eta = s['eta']
    assert eta[-50:].mean() > eta[100:150].mean() + 0.05
    assert results['full'].metrics['u_smoothness'] < results['no_aw'].metrics['u_smoothness']


def test_true_error_is_measured_against_world_truth():
    """The recorded p_G_A is the simulator's world-derived truth, not the measurement."""
    r = run_closed_loop(load_scenario('low_dynamic', {'duration': 1.0}), ControllerConfig())
    noise = r.series['p_meas'] - r.series['p_G_A']
    assert 0.01 < np.std(noise) < 0.03   # the 2 cm position noise sits between them


def test_latency_compensation_tolerates_40_ms_that_flips_the_uncompensated_loop():
    """40 ms loop latency in the simulator's world truth on the launch and turns of
    high_dynamic. An actuation delay the controller is not told of sends the attitude loop
    bang-bang; with mpc.latency set to it the loop tracks within a few cm. A measurement age
    needs no setting: it is measured from the relative state's stamp."""
    act = load_scenario('high_dynamic', {'duration': 8.0, 'uav.command_latency': 0.04})
    plain = run_closed_loop(act, ControllerConfig()).metrics
    comp = run_closed_loop(act, replace(ControllerConfig(), **{'mpc.latency': 0.04})).metrics
    assert comp['rmse'] < 0.05 and comp['violations'] < 0.2
    assert plain['rmse'] > 0.1 and plain['violations'] > 0.5
    age = load_scenario('high_dynamic', {'duration': 8.0, 'relative.latency': 0.04})
    measured = run_closed_loop(age, ControllerConfig()).metrics
    assert measured['rmse'] < 0.05 and measured['violations'] < 0.2
