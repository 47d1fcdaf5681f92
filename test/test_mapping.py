"""Setpoint mapping: hover, tilt direction, platform-rate feed-forward (eq. 1.9), limits."""
import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.frames import GRAVITY, rpy_to_rot
from coni_tracker.mapping import SetpointMapper, desired_attitude

VCFG = ControllerConfig().vehicle
HOVER = np.array([0.0, 0.0, GRAVITY])


def test_hover_gives_hover_thrust_and_no_rates():
    m = SetpointMapper(VCFG).map(0.0, HOVER, np.eye(3), np.zeros(3), 0.0)
    assert abs(m.setpoint.thrust - GRAVITY) < 1e-12
    np.testing.assert_allclose(m.setpoint.rates_A, 0.0, atol=1e-12)
    assert not m.saturated


def test_forward_acceleration_pitches_nose_down_with_positive_pitch_rate():
    """FLU: a positive rate about y tilts the thrust (z) axis towards +x."""
    u = np.array([2.0, 0.0, GRAVITY])
    rates = SetpointMapper(VCFG).map(0.0, u, np.eye(3), np.zeros(3), 0.0).setpoint.rates_A
    assert rates[1] > 0.5 and abs(rates[0]) < 1e-9
    u = np.array([0.0, 2.0, GRAVITY])
    rates = SetpointMapper(VCFG).map(0.0, u, np.eye(3), np.zeros(3), 0.0).setpoint.rates_A
    assert rates[0] < -0.5


def test_platform_rotation_is_fed_forward_in_the_body_frame():
    R_G_A = rpy_to_rot(0.0, 0.0, 0.5)
    omega_G = np.array([0.1, -0.2, 1.0])
    u = R_G_A @ np.array([0, 0, GRAVITY])
    rd = desired_attitude(u, 0.5)
    np.testing.assert_allclose(rd, R_G_A, atol=1e-12)
    rates = SetpointMapper(VCFG).map(0.0, u, R_G_A, omega_G, 0.5).setpoint.rates_A
    np.testing.assert_allclose(rates, R_G_A.T @ omega_G, atol=1e-12)


def test_thrust_projects_on_body_axis_and_limits_clip():
    R_G_A = rpy_to_rot(0.3, 0.0, 0.0)
    m = SetpointMapper(VCFG).map(0.0, HOVER, R_G_A, np.zeros(3), 0.0)
    assert abs(m.setpoint.thrust - GRAVITY * np.cos(0.3)) < 1e-12
    big = np.array([0.0, 0.0, 100.0])
    m = SetpointMapper(VCFG).map(0.0, big, rpy_to_rot(1.2, 0, 0), np.zeros(3), 0.0)
    assert m.saturated and m.setpoint.thrust <= VCFG.thrust_max
    assert np.all(np.abs(m.setpoint.rates_A) <= [VCFG.rate_max_rp] * 2 + [VCFG.rate_max_yaw])


def test_attitude_error_is_twice_the_sine_of_the_angle_about_its_axis():
    """A 0.2 rad roll error gives roll rate -k_att_rp * 2 sin(0.2) (no feed-forward), the
    value the attitude gains are tuned for."""
    m = SetpointMapper(VCFG).map(0.0, HOVER, rpy_to_rot(0.2, 0.0, 0.0),
                                       np.zeros(3), 0.0)
    np.testing.assert_allclose(m.setpoint.rates_A, [-VCFG.k_att_rp * 2 * np.sin(0.2), 0, 0],
                               atol=1e-12)
    assert abs(m.attitude_error - 2 * np.sin(0.2)) < 1e-12
