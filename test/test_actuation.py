"""The online actuation-delay estimate (coni_tracker/actuation.py) against known responses."""
import numpy as np
import pytest
from scipy.signal import lfilter

from coni_tracker.actuation import ActuationEstimator
from coni_tracker.config import load_controller_config
from sim_bridge.closed_loop import run_closed_loop
from sim_bridge.scenario import load_scenario

DT = 0.01
ROOT_CONFIG = __import__('pathlib').Path(__file__).resolve().parents[1] / 'config' / 'px4.yaml'


def _respond(commands, dead: int, b, a):
    """The measured rates: the commands delayed by `dead` periods through the filter b/a."""
    delayed = np.concatenate([np.zeros((dead, commands.shape[1])), commands[:-dead or None]])
    return lfilter(b, a, delayed, axis=0)


def _estimate(commands, rates, seconds=10.0):
    est = ActuationEstimator(DT)
    for k in range(round(seconds / DT)):
        t = k * DT
        est.command(t, [*commands[k], 0.0])
        est.measurement(t + DT, [*rates[k], 0.0])      # the response to c[..k] at k + 1
        est.update(t)
    return est


def _excitation(seconds=10.0, seed=0):
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(round(seconds / DT), 2))
    return lfilter([0.2], [1.0, -0.8], raw, axis=0)          # smooth, like a controller's


@pytest.mark.parametrize('tau, dead', [(0.05, 3), (0.02, 0), (0.1, 5)])
def test_first_order_with_dead_time(tau, dead):
    a = np.exp(-DT / tau)
    c = _excitation()
    est = _estimate(c, _respond(c, dead, [1.0 - a], [1.0, -a]))
    # the mean delay: dead time plus tau (the sampled lag answers within its period, the
    # measurement is stamped a period later: the two cancel)
    assert est.delay == pytest.approx(dead * DT + tau, abs=0.006)
    assert est.static_gain == pytest.approx(1.0, abs=0.05) and est.r2 > 0.95


def test_second_order_rate_loop_like_px4s():
    """PX4 SITL's roll rate loop: wn 18 rad/s, zeta 0.65 and 10 ms: mean delay 2 zeta / wn."""
    from scipy.signal import cont2discrete
    wn, zeta = 18.0, 0.65
    num, den, _ = cont2discrete(([wn * wn], [1.0, 2 * zeta * wn, wn * wn]), DT, method='zoh')
    c = _excitation(seed=1)
    est = _estimate(c, _respond(c, 1, num.ravel(), den))
    # one period of dead time, the measurement stamped a period late, 2 zeta / wn of the loop;
    # its 7 % overshoot (a negative lobe the non-negative fit leaves out) makes the estimate
    # up to 15 % high: the safe side (over-compensating costs little, docs/design.md)
    true = 2 * DT + 2 * zeta / wn
    assert true - 0.004 < est.delay < 1.15 * true + 0.004


def test_nothing_is_estimated_without_excitation_or_from_noise():
    still = np.zeros((1000, 2))
    assert _estimate(still, still).delay is None
    rng = np.random.default_rng(2)
    est = _estimate(_excitation(seed=3), rng.normal(size=(1000, 2)))   # unrelated rates
    assert est.delay is None and est.rejected > 0


def test_in_closed_loop_on_the_px4_model_it_finds_the_delay_and_tracks():
    """The controller commands its own excitation; PX4 SITL's measured vehicle (px4_drive's
    uav: second-order rate loop, 10 ms to actuation): the loop tracks about as well as with
    the best hand-set latency (2.4 cm)."""
    cfg = load_controller_config(ROOT_CONFIG)
    result = run_closed_loop(load_scenario('px4_drive'), cfg)
    assert result.metrics['ss_rmse'] < 0.035 and result.metrics['violations'] < 0.02
