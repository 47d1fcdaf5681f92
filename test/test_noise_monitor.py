"""Noise monitor: recovers the white-noise std under motion, ignores steps, adapts."""
import numpy as np

from coni_tracker.noise_monitor import NoiseMonitor


def _run(sigma, n=2000, rate=200.0, seed=0, step_every=None, monitor=None):
    rng = np.random.default_rng(seed)
    m = monitor or NoiseMonitor(0.1)
    for k in range(n):
        t = k / rate
        signal = np.array([np.sin(2.0 * t), 3.0 * t, 0.5 * np.cos(4.0 * t)])
        if step_every and (k // step_every) % 2:
            signal = signal + 2.5
        m.update(t, signal + rng.normal(0.0, sigma, 3))
    return m


def test_recovers_noise_std_on_a_moving_signal():
    for sigma in (0.02, 0.15, 0.6):
        assert abs(_run(sigma, monitor=NoiseMonitor(0.1)).sigma / sigma - 1.0) < 0.1


def test_steps_in_the_signal_barely_move_the_estimate():
    m = _run(0.12, step_every=200)
    assert abs(m.sigma / 0.12 - 1.0) < 0.15


def test_scale_is_clipped_and_irregular_spacing_is_skipped():
    m = NoiseMonitor(0.1)
    assert m.scale(0.1) == 1.0
    m.update(0.0, np.zeros(3))
    m.update(0.01, np.zeros(3))
    m.update(0.05, np.ones(3) * 10.0)   # interval ratio 4: no update
    assert m.samples == 0 and m.sigma == 0.1
    assert NoiseMonitor(10.0).scale(0.1) == 100.0
