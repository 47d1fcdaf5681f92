"""ImuPreprocessor: frames, biases, the filtered derivative and lever-arm compensation (eq. 2.2)."""
import math

import numpy as np
import pytest
import scipy.signal

from coni_tracker.config import PreprocessConfig
from coni_tracker.frames import rpy_to_rot
from coni_tracker.params import replace
from coni_tracker.preprocessing import (
    ImuPreprocessor,
    alpha_meas_noise_std,
    compensation,
    derivative_filter_coefficient,
)
from coni_tracker.types import ImuSample

RATE = 200.0
SIGMA_GYRO = 0.15
SIGMA_ACCEL = 0.12
G_UP = np.array([0.0, 0.0, 9.80665])


def imu_samples(t, omega_G, alpha_G, a_app_G, r_G, R_IMU_G=None, sigma_gyro=SIGMA_GYRO,
                sigma_accel=SIGMA_ACCEL, gyro_bias_IMU=(0.0, 0.0, 0.0),
                accel_bias_IMU=(0.0, 0.0, 0.0), seed=0):
    """Raw IMU samples of a rigid platform: f_imu = a_app + alpha x r + omega x (omega x r)
    in G (Fig. 2), rotated into the IMU frame, plus biases and seeded white noise."""
    rng = np.random.default_rng(seed)
    R_IMU_G = np.eye(3) if R_IMU_G is None else R_IMU_G
    gyro_bias_IMU, accel_bias_IMU = np.asarray(gyro_bias_IMU), np.asarray(accel_bias_IMU)
    f_G = a_app_G + np.cross(alpha_G, r_G) + np.cross(omega_G, np.cross(omega_G, r_G))
    gyro = omega_G @ R_IMU_G.T + gyro_bias_IMU + sigma_gyro * rng.standard_normal(omega_G.shape)
    accel = f_G @ R_IMU_G.T + accel_bias_IMU + sigma_accel * rng.standard_normal(f_G.shape)
    return [ImuSample(t=float(tk), gyro=g, accel=a)
            for tk, g, a in zip(t, gyro, accel, strict=True)]


def run(pre, samples):
    """Feed samples; return (indices of samples that produced output, measurements)."""
    out = [(i, m) for i, m in enumerate(pre.update(s) for s in samples) if m is not None]
    return np.array([i for i, _ in out]), [m for _, m in out]


def stack(meas, name):
    return np.array([getattr(m, name) for m in meas])


def constant_yaw(duration, yaw_rate, n=None):
    t = np.arange(int(duration * RATE) if n is None else n) / RATE
    omega = np.zeros((t.size, 3))
    omega[:, 2] = yaw_rate
    return t, omega, np.zeros_like(omega), np.tile(G_UP, (t.size, 1))


def test_rotates_into_G_and_removes_biases():
    cfg = replace(PreprocessConfig(), mount_rpy=(0.1, -0.2, 1.0), gyro_bias=(0.01, -0.02, 0.03),
                  accel_bias=(0.1, 0.2, -0.3), lever_arm=(0.0, 0.0, 0.0))
    R_G_IMU = rpy_to_rot(*cfg.mount_rpy)
    t = np.arange(50) / RATE
    omega = np.tile([0.2, -0.1, 0.7], (t.size, 1))
    a_app = np.tile([1.0, -0.5, 9.8], (t.size, 1))
    samples = imu_samples(t, omega, np.zeros_like(omega), a_app, np.zeros(3), R_G_IMU.T, 0.0,
                          0.0, np.array(cfg.gyro_bias), np.array(cfg.accel_bias))
    _, meas = run(ImuPreprocessor(cfg), samples)
    np.testing.assert_allclose(stack(meas, 'omega_G'), omega[1:], atol=1e-12)
    np.testing.assert_allclose(stack(meas, 'f_imu_G'), a_app[1:], atol=1e-12)
    np.testing.assert_allclose(stack(meas, 'alpha_G'), 0.0, atol=1e-9)


def test_centripetal_bias_of_uncompensated_imu_is_removed():
    """IMU 0.3 m ahead, 0.2 m up, constant 1.5 rad/s yaw: the uncompensated specific force is
    biased by omega x (omega x r) = -omega^2 r_xy; the compensated a_app is not."""
    cfg = PreprocessConfig()
    r_G = np.array(cfg.lever_arm)
    t, omega, alpha, a_app = constant_yaw(40.0, 1.5)
    idx, meas = run(ImuPreprocessor(cfg), imu_samples(t, omega, alpha, a_app, r_G, seed=1))
    skip = idx >= 100                                     # derivative-filter settling
    err_uncomp = (stack(meas, 'f_imu_G') - a_app[idx])[skip].mean(axis=0)
    err_comp = (stack(meas, 'a_app_G') - a_app[idx])[skip].mean(axis=0)
    centripetal = np.cross(omega[0], np.cross(omega[0], r_G))
    np.testing.assert_allclose(err_uncomp, centripetal, atol=0.01)
    assert abs(centripetal[0]) > 0.6
    assert np.all(np.abs(err_comp) < 0.006), err_comp


def test_raw_gyro_in_centripetal_term_is_biased_by_two_sigma_squared_r():
    """Why the compensation uses the low-passed rate: E[n x (n x r)] = -2 sigma^2 r, so
    omega_meas gives a_app + 2 sigma^2 r; the low-passed rate (noise variance reduced by
    (1 - beta) / (1 + beta)) removes all but 2 sigma^2 r (1 - beta) / (1 + beta)."""
    cfg = PreprocessConfig()
    r_G = np.array(cfg.lever_arm)
    t, omega, alpha, a_app = constant_yaw(60.0, 1.0)
    idx, meas = run(ImuPreprocessor(cfg), imu_samples(t, omega, alpha, a_app, r_G, seed=2))
    omega_meas, alpha_meas = stack(meas, 'omega_G'), stack(meas, 'alpha_G')
    a_raw = stack(meas, 'f_imu_G') - compensation(omega_meas, alpha_meas, r_G)
    a_used = stack(meas, 'a_app_G')
    beta = derivative_filter_coefficient(1.0 / RATE, cfg.alpha_cutoff_hz)
    # the difference cancels the accelerometer noise common to both
    np.testing.assert_allclose((a_raw - a_used)[100:].mean(axis=0),
                               2.0 * SIGMA_GYRO ** 2 * r_G * 2.0 * beta / (1.0 + beta),
                               atol=0.001)
    assert np.all(np.abs((a_used - a_app[idx])[100:].mean(axis=0)) < 0.006)


def test_tangential_term_is_compensated_during_angular_acceleration():
    """Yaw acceleration of 2 rad/s^2 at r_x = 0.3 m puts alpha x r = 0.6 m/s^2 on the IMU's y
    axis; after compensation the mean error over the ramp is small."""
    cfg = PreprocessConfig()
    r_G = np.array(cfg.lever_arm)
    t = np.arange(int(1.0 * RATE)) / RATE
    alpha = np.zeros((t.size, 3))
    alpha[:, 2] = 2.0
    omega = np.zeros_like(alpha)
    omega[:, 2] = 2.0 * t
    a_app = np.tile(G_UP, (t.size, 1))
    idx, meas = run(ImuPreprocessor(cfg), imu_samples(t, omega, alpha, a_app, r_G, seed=3))
    late = idx >= 40
    err_uncomp = (stack(meas, 'f_imu_G') - a_app[idx])[late].mean(axis=0)
    err_comp = (stack(meas, 'a_app_G') - a_app[idx])[late].mean(axis=0)
    assert err_uncomp[1] > 0.55
    assert np.all(np.abs(err_comp) < 0.08), err_comp


@pytest.mark.parametrize('rate, cutoff', [(200.0, 6.0), (200.0, 2.0), (100.0, 10.0)])
def test_alpha_meas_noise_std_formula_matches_empirical(rate, cutoff):
    cfg = replace(PreprocessConfig(), alpha_cutoff_hz=cutoff, lever_arm=(0.0, 0.0, 0.0))
    n = 20000
    t = np.arange(n) / rate
    zero = np.zeros((n, 3))
    _, meas = run(ImuPreprocessor(cfg),
                  imu_samples(t, zero, zero, zero + G_UP, np.zeros(3), seed=4))
    alpha = stack(meas, 'alpha_G')[200:]
    gyro_noise = stack(meas, 'omega_G')[200:]
    predicted = alpha_meas_noise_std(SIGMA_GYRO, 1.0 / rate, cutoff)
    assert alpha.std(axis=0) == pytest.approx(np.full(3, predicted), rel=0.03)
    for k in (2, 5):   # the mean of k consecutive values (a tick-batched UKF update)
        means = alpha[: len(alpha) // k * k].reshape(-1, k, 3).mean(axis=1)
        predicted = alpha_meas_noise_std(SIGMA_GYRO, 1.0 / rate, cutoff, n_mean=k)
        assert means.std(axis=0) == pytest.approx(np.full(3, predicted), rel=0.04)
    # the alpha noise is nearly the same random variable as the latest gyro noise
    beta = derivative_filter_coefficient(1.0 / rate, cutoff)
    rho = np.corrcoef(alpha[:, 2], gyro_noise[:, 2])[0, 1]
    assert rho == pytest.approx(math.sqrt((1.0 + beta) / 2.0), abs=0.01)


def test_derivative_filter_is_exact_discretisation_of_s_over_tau_s_plus_1():
    """Against scipy: H(s) = s / (tau s + 1) with a linearly interpolated input (lsim)."""
    cfg = replace(PreprocessConfig(), lever_arm=(0.0, 0.0, 0.0))
    t = np.arange(400) / RATE
    omega = np.zeros((t.size, 3))
    omega[:, 0] = np.sin(2.0 * np.pi * 1.3 * t) + 0.3 * t
    pre = ImuPreprocessor(cfg)
    _, meas = run(pre, imu_samples(t, omega, np.zeros_like(omega), omega * 0.0 + G_UP,
                                   np.zeros(3), sigma_gyro=0.0, sigma_accel=0.0))
    tau = pre.tau
    # state x = low-passed omega, initial x = omega_0 (the filter starts with alpha = 0)
    sys = scipy.signal.StateSpace([[-1.0 / tau]], [[1.0 / tau]], [[-1.0 / tau]], [[1.0 / tau]])
    _, y, _ = scipy.signal.lsim(sys, omega[:, 0], t, X0=[omega[0, 0]], interp=True)
    np.testing.assert_allclose(stack(meas, 'alpha_G')[:, 0], y[1:], atol=1e-9)


def test_irregular_intervals_are_handled_exactly():
    """A ramp omega = c t with jittered timestamps: alpha = c (1 - exp(-(t - t0) / tau))."""
    cfg = replace(PreprocessConfig(), lever_arm=(0.0, 0.0, 0.0))
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.2, 1.8, 300) / RATE)
    omega = np.zeros((t.size, 3))
    omega[:, 2] = 1.7 * t
    pre = ImuPreprocessor(cfg)
    idx, meas = run(pre, imu_samples(t, omega, np.zeros_like(omega), omega * 0.0 + G_UP,
                                     np.zeros(3), sigma_gyro=0.0, sigma_accel=0.0))
    expected = 1.7 * (1.0 - np.exp(-(t[idx] - t[0]) / pre.tau))
    np.testing.assert_allclose(stack(meas, 'alpha_G')[:, 2], expected, atol=1e-9)
    assert pre.rejected == 0 and pre.resets == 0


def test_gap_resets_derivative_filter():
    cfg = PreprocessConfig()
    t = np.arange(200) / RATE
    t[100:] += 0.5                                          # gap > max_gap_s = 0.1 s
    omega = np.zeros((t.size, 3))
    omega[100:, 2] = 1.0                                    # rate jumps across the gap
    pre = ImuPreprocessor(cfg)
    out = [pre.update(s) for s in imu_samples(t, omega, np.zeros_like(omega),
                                               omega * 0.0 + G_UP, np.zeros(3), sigma_gyro=0.0,
                                               sigma_accel=0.0)]
    assert out[0] is None and out[100] is None              # (re-)initialisation samples
    assert pre.resets == 1 and pre.rejected == 0
    assert all(m is not None for m in out[101:])
    np.testing.assert_allclose(out[101].alpha_G, 0.0, atol=1e-12)  # no 1 rad/s step derivative


def test_nonfinite_samples_are_rejected_and_counted():
    cfg = PreprocessConfig()
    t, omega, alpha, a_app = constant_yaw(0.0, 1.0, n=60)
    samples = imu_samples(t, omega, alpha, a_app, np.array(cfg.lever_arm), seed=6)
    samples[20] = ImuSample(t=samples[20].t, gyro=np.array([np.nan, 0.0, 1.0]),
                            accel=samples[20].accel)
    samples[30] = ImuSample(t=samples[30].t, gyro=samples[30].gyro,
                            accel=np.array([0.0, np.inf, 9.8]))
    samples[40] = ImuSample(t=math.nan, gyro=samples[40].gyro, accel=samples[40].accel)
    pre = ImuPreprocessor(cfg)
    out = [pre.update(s) for s in samples]
    assert out[20] is None and out[30] is None and out[40] is None
    assert pre.rejected == 3 and pre.rejected_nonfinite == 3
    good = [m for m in out if m is not None]
    assert len(good) == 60 - 1 - 3
    for m in good:
        assert all(np.all(np.isfinite(v)) for v in (m.omega_G, m.alpha_G, m.a_app_G, m.f_imu_G))


def test_backwards_or_repeated_timestamp_is_rejected():
    cfg = PreprocessConfig()
    t, omega, alpha, a_app = constant_yaw(0.0, 1.0, n=10)
    samples = imu_samples(t, omega, alpha, a_app, np.array(cfg.lever_arm), seed=7)
    pre = ImuPreprocessor(cfg)
    for s in samples[:6]:
        pre.update(s)
    assert pre.update(samples[3]) is None                   # backwards
    assert pre.update(samples[5]) is None                   # repeated
    assert pre.rejected_time == 2 and pre.rejected == 2
    assert pre.update(samples[6]) is not None


def test_gyro_bias_calibration_at_rest():
    bias = np.array([0.02, -0.05, 0.03])
    cfg = replace(PreprocessConfig(), bias_calibration_s=2.0)
    t, omega, alpha, a_app = constant_yaw(6.0, 0.0)
    pre = ImuPreprocessor(cfg)
    out = [pre.update(s) for s in imu_samples(t, omega, alpha, a_app, np.array(cfg.lever_arm),
                                               gyro_bias_IMU=bias, seed=8)]
    assert all(m is None for m in out[:400]) and out[401] is not None
    np.testing.assert_allclose(pre.gyro_bias_IMU, bias, atol=4 * SIGMA_GYRO / math.sqrt(400))
    omega_out = np.array([m.omega_G for m in out[401:]])
    np.testing.assert_allclose(omega_out.mean(axis=0), 0.0, atol=0.02)
