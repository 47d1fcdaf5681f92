"""Gain scheduling: eta monotone in intensity, Table 4 end points, eq. (3.8) low-pass."""
import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.frames import E3, GRAVITY
from coni_tracker.scheduling import GainScheduler, sigmoid
from coni_tracker.types import PlatformEstimate

CFG = ControllerConfig().scheduling


def _est(omega=0.0, alpha=0.0, a_dev=0.0, p=0.0):
    return PlatformEstimate(0.0, np.array([0, 0, omega]), np.array([0, 0, alpha]),
                            GRAVITY * E3 + [a_dev, 0, 0], np.eye(9) * p / 9, 1.0)


def test_eta_rises_with_each_intensity_term_and_uncertainty():
    base = GainScheduler(CFG).update(_est()).eta
    for kwargs in ({'omega': 2.0}, {'alpha': 3.0}, {'a_dev': 3.0}, {'p': 2.0}):
        assert GainScheduler(CFG).update(_est(**kwargs)).eta > base + 0.05, kwargs
    assert GainScheduler(CFG).update(_est(), sigma_d=3.0).eta > base + 0.05
    assert GainScheduler(CFG).update(_est(), activity=0.5).eta > base + 0.05
    etas = [GainScheduler(CFG).update(_est(omega=w)).eta for w in np.linspace(0, 3, 13)]
    assert np.all(np.diff(etas) > 0)
    assert 0.0 < etas[0] and etas[-1] < 1.0


def test_static_gravity_is_not_intensity():
    """a_app = g e3 at rest contributes nothing: only its deviation counts."""
    s = GainScheduler(CFG)
    assert s.update(_est()).eta == sigmoid(-CFG.eta_offset)


def test_weights_span_table4_and_ratio_q_over_r_falls_with_eta():
    s = GainScheduler(CFG)
    lo, hi = s.target(0.0), s.target(1.0)
    np.testing.assert_allclose(lo['q_pos'], CFG.q_pos.min)
    np.testing.assert_allclose(hi['q_pos'], CFG.q_pos.max)
    np.testing.assert_allclose(lo['r'], np.array(CFG.r.min) * CFG.r_scale)
    np.testing.assert_allclose(hi['r'], np.array(CFG.r.max) * CFG.r_scale)
    ratios = [s.target(e)['q_pos'][0] / s.target(e)['r'][0] for e in np.linspace(0, 1, 11)]
    assert np.all(np.diff(ratios) < 0)


def test_low_pass_moves_weights_gradually_to_the_target():
    s = GainScheduler(CFG)
    w0 = s.update(_est()).q_pos.copy()
    w1 = s.update(_est(omega=5.0)).q_pos
    target = s.target(GainScheduler(CFG).update(_est(omega=5.0)).eta)['q_pos']
    np.testing.assert_allclose(w1, (1 - CFG.alpha_f) * w0 + CFG.alpha_f * target)
    for _ in range(400):
        w = s.update(_est(omega=5.0))
    np.testing.assert_allclose(w.q_pos, target, rtol=1e-6)


def test_fixed_weights_without_scheduling():
    s = GainScheduler(CFG, adaptive=False)
    assert s.update(_est(omega=5.0)).eta == CFG.fixed_eta
    assert s.update(_est()).eta == CFG.fixed_eta


def test_beta_comp_follows_confidence():
    s = GainScheduler(CFG)
    low = s.update(PlatformEstimate(0, np.zeros(3), np.zeros(3), GRAVITY * E3, confidence=0.0))
    assert low.beta_comp == CFG.beta_min
    high = s.update(PlatformEstimate(0, np.zeros(3), np.zeros(3), GRAVITY * E3, confidence=1.0))
    assert high.beta_comp == 1.0
