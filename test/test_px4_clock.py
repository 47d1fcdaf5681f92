"""AutopilotClock: autopilot stamps on the local clock from the least delayed messages."""
import numpy as np
import pytest

from coni_tracker.px4.clock import REBOOT_JUMP, AutopilotClock


def _stream(clock, rng, rate, seconds, offset, drift, t0=0.0):
    """Messages at `rate` Hz; delays 0.2 ms + exponential (mean 2 ms); the autopilot's clock
    runs `drift` slow. Returns (true sample time, estimated sample time, arrival)."""
    out = []
    for k in range(round(rate * seconds)):
        t_ap = t0 + k / rate
        true = t_ap * (1.0 + drift) + offset
        arrival = true + 0.0002 + rng.exponential(0.002)
        out.append((true, clock.observe(t_ap, arrival), arrival))
    return np.array(out)


def test_sample_times_and_ages_from_jittered_arrivals():
    clock = AutopilotClock()
    s = _stream(clock, np.random.default_rng(1), 100.0, 20.0, offset=123.456, drift=0.0)
    late = s[200:]
    np.testing.assert_allclose(late[:, 1], late[:, 0], atol=1e-3)   # within the floor
    ages = late[:, 2] - late[:, 1]
    assert np.all(ages >= 0.0)
    assert np.median(ages) == pytest.approx(0.0016, abs=5e-4)      # the delay above the floor
    assert clock.offset == pytest.approx(123.456, abs=1e-3)


def test_a_drifting_autopilot_clock_is_followed():
    """PX4 SITL's clock runs about 0.45 % slow: 4.5 ms per second; a fixed offset would be
    tens of ms off within a window."""
    clock = AutopilotClock()
    s = _stream(clock, np.random.default_rng(2), 100.0, 40.0, offset=50.0, drift=0.0045)
    late = s[1000:]
    np.testing.assert_allclose(late[:, 1], late[:, 0], atol=1.5e-3)
    ages = late[:, 2] - late[:, 1]
    assert np.all(ages >= 0.0) and np.percentile(ages, 99) < 0.012


def test_a_reboot_restarts_the_estimate():
    clock = AutopilotClock()
    _stream(clock, np.random.default_rng(3), 50.0, 10.0, offset=50.0, drift=0.0)
    t = clock.observe(0.5, 61.0)           # the autopilot restarted: its clock is back at 0.5 s
    assert clock.restarts == 1 and t == pytest.approx(61.0)
    assert clock.offset == pytest.approx(60.5)
    assert REBOOT_JUMP > 0.1


def test_the_local_projection_round_trips_and_matches_the_sphere():
    from coni_tracker.px4.geo import EARTH_RADIUS, global_position, local_ned
    origin = (47.397742, 8.545594, 488.0)
    for ned in ((0.0, 0.0, 0.0), (12.3, -45.6, -7.8), (-1500.0, 2500.0, 30.0)):
        lat, lon, alt = global_position(*ned, origin)
        assert local_ned(lat, lon, alt, origin) == pytest.approx(ned, abs=1e-6)
    lat, _, _ = global_position(1000.0, 0.0, 0.0, origin)        # due north: an arc
    assert np.radians(lat - origin[0]) * EARTH_RADIUS == pytest.approx(1000.0, rel=1e-9)
