"""PlatformUkf (eqs. 2.1-2.11) on analytic UGV motion seen by a noisy IMU at a lever arm."""
import functools
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import example, given, settings
from hypothesis import strategies as st

import coni_tracker.ukf as ukf_module
from coni_tracker.config import PreprocessConfig, UkfConfig
from coni_tracker.params import replace
from coni_tracker.platform_model import confidence, process_noise, transition_matrix
from coni_tracker.preprocessing import ImuPreprocessor, alpha_meas_noise_std
from coni_tracker.types import ImuSample, PlatformMeasurement
from coni_tracker.ukf import PlatformUkf, closes_tick, nearest_spd

RATE = 200.0
SIGMA_GYRO = 0.15
SIGMA_ACCEL = 0.12
GRAVITY = 9.80665
DURATION = 12.0
SKIP = 1.0          # filter start-up excluded from the error statistics [s]


def platform_truth(kind, duration=DURATION, seed=0, jitter=0.0, drop=0.0):
    """Analytic platform motion in G: omega(t) with its exact derivative alpha(t), a_app(t).

    Terrain roll/pitch sinusoids (0.05 rad, 0.5 Hz) on x/y; yaw per `kind`:
      'high'        smooth random yaw rate (4 sinusoids, 0.1-0.6 Hz, |omega_z| < 1.9 rad/s);
      'alpha_step'  yaw acceleration steps 0 / +2 / 0 / -2 rad/s^2 (1 s each): omega_z
                    ramps 0 -> 2 -> 0 rad/s;
      'const_yaw'   1.5 rad/s, no terrain, level.
    a_app: 2.5 m/s^2 forward acceleration steps (50 ms ramps), lateral 1.5 m/s * omega_z,
    gravity tilted by roll/pitch. jitter: timestamps moved by up to +-jitter samples;
    drop: fraction of samples removed.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * RATE)) / RATE
    t = t + rng.uniform(-jitter, jitter, t.size) / RATE
    t = t[rng.random(t.size) >= drop]
    omega, alpha = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    w = 2.0 * np.pi * 0.5
    tilt = np.zeros((t.size, 2))
    if kind != 'const_yaw':
        for i, phase in enumerate((0.3, 1.7)):
            tilt[:, i] = 0.05 * np.sin(w * t + phase)
            omega[:, i] = 0.05 * w * np.cos(w * t + phase)
            alpha[:, i] = -0.05 * w ** 2 * np.sin(w * t + phase)
    if kind == 'high':
        freq, phase = rng.uniform(0.1, 0.6, 4), rng.uniform(0.0, 2.0 * np.pi, 4)
        amp = rng.uniform(0.3, 1.0, 4)
        amp *= 1.9 / amp.sum()
        arg = 2.0 * np.pi * freq * t[:, None] + phase
        omega[:, 2] = np.sum(amp * np.sin(arg), axis=1)
        alpha[:, 2] = np.sum(amp * 2.0 * np.pi * freq * np.cos(arg), axis=1)
    elif kind == 'alpha_step':
        ph = np.mod(t, 4.0)
        alpha[:, 2] = np.select([ph < 1.0, ph < 2.0, ph < 3.0], [2.0, 0.0, -2.0], 0.0)
        omega[:, 2] = np.select([ph < 1.0, ph < 2.0, ph < 3.0],
                                [2.0 * ph, 2.0, 2.0 - 2.0 * (ph - 2.0)], 0.0)
    elif kind == 'const_yaw':
        omega[:, 2] = 1.5
    else:
        raise ValueError(kind)
    a_x = np.zeros(t.size)
    if kind != 'const_yaw':
        for t0, step in ((1.0, 2.5), (3.0, -2.5), (6.0, -2.5), (8.0, 2.5), (11.0, 2.5)):
            a_x += step * np.clip((t - t0) / 0.05, 0.0, 1.0)
    roll, pitch = tilt[:, 0], tilt[:, 1]
    a_app = np.stack([a_x + GRAVITY * np.sin(pitch), 1.5 * omega[:, 2] - GRAVITY * np.sin(roll),
                      GRAVITY * np.cos(roll) * np.cos(pitch)], axis=1)
    return {'t': t, 'omega': omega, 'alpha': alpha, 'a_app': a_app}


def imu_samples(truth, r_G, seed=1):
    """IMU at r_G (mounted aligned with G): f = a_app + alpha x r + omega x (omega x r), plus
    white noise 0.15 rad/s (gyro) and 0.12 m/s^2 (accelerometer)."""
    rng = np.random.default_rng(seed)
    om, al = truth['omega'], truth['alpha']
    f = truth['a_app'] + np.cross(al, r_G) + np.cross(om, np.cross(om, r_G))
    gyro = om + SIGMA_GYRO * rng.standard_normal(om.shape)
    accel = f + SIGMA_ACCEL * rng.standard_normal(f.shape)
    return [ImuSample(t=float(t), gyro=g, accel=a) for t, g, a in zip(truth['t'], gyro, accel,
                                                                      strict=True)]


def run_pipeline(truth, lever_arm_in_ukf=False, ucfg=None, seed=1, check_P=False):
    """Preprocessor + UKF over the truth; errors of the raw measurement and of the estimate."""
    pcfg, ucfg = PreprocessConfig(), ucfg or UkfConfig()
    pre = ImuPreprocessor(pcfg)
    ukf = PlatformUkf(ucfg, pcfg.lever_arm, lever_arm_in_ukf,
                      alpha_cutoff_hz=pcfg.alpha_cutoff_hz)
    idx, z, x, min_eig, conf = [], [], [], [], []
    for i, sample in enumerate(imu_samples(truth, np.array(pcfg.lever_arm), seed)):
        meas = pre.update(sample)
        if meas is None:
            continue
        assert ukf.update(meas)
        est = ukf.estimate()
        idx.append(i)
        z.append(np.concatenate([meas.omega_G, meas.alpha_G, meas.a_app_G]))
        x.append(np.concatenate([est.omega_G, est.alpha_G, est.a_app_G]))
        if check_P:
            min_eig.append(np.linalg.eigvalsh(est.P)[0])
        conf.append(est.confidence)
    idx = np.array(idx)
    true = np.concatenate([truth['omega'], truth['alpha'], truth['a_app']], axis=1)[idx]
    keep = truth['t'][idx] > SKIP
    err_z, err_x = (np.array(z) - true)[keep], (np.array(x) - true)[keep]

    def rms(e, block):
        return float(np.sqrt(np.mean(e[:, 3 * block:3 * block + 3] ** 2)))

    return {'ukf': ukf, 'alpha_raw': rms(err_z, 1), 'alpha': rms(err_x, 1),
            'omega_raw': rms(err_z, 0), 'omega': rms(err_x, 0), 'a_app': rms(err_x, 2),
            'a_app_bias': err_x[:, 6:9].mean(axis=0), 'min_eig': np.array(min_eig),
            'confidence': np.array(conf)}


@functools.cache
def standard_run(kind, lever_arm_in_ukf=False):
    return run_pipeline(platform_truth(kind), lever_arm_in_ukf)


def measurement(t, omega=(0.0, 0.0, 0.5), alpha=(0.0, 0.0, 0.0), a_app=(0.0, 0.0, GRAVITY)):
    omega, alpha, a_app = (np.array(v, dtype=float) for v in (omega, alpha, a_app))
    return PlatformMeasurement(t=t, omega_G=omega, alpha_G=alpha, a_app_G=a_app,
                               f_imu_G=a_app.copy())


def steady_filter(n=400, cfg=None):
    ukf = PlatformUkf(cfg or UkfConfig(), (0.0, 0.0, 0.0))
    rng = np.random.default_rng(3)
    for k in range(n):
        ukf.update(measurement(k / RATE, omega=0.5 + SIGMA_GYRO * rng.standard_normal(3)))
    return ukf


@pytest.mark.parametrize('kind', ['high', 'alpha_step'])
def test_alpha_rmse_at_least_twice_lower_than_filtered_derivative(kind):
    res = standard_run(kind)
    assert res['alpha'] * 2.0 <= res['alpha_raw'], res
    assert res['omega'] < 0.5 * SIGMA_GYRO


@pytest.mark.parametrize('kind', ['high', 'alpha_step'])
def test_a_app_rmse_below_twice_accelerometer_noise(kind):
    res = standard_run(kind)
    assert res['a_app'] < 2.0 * SIGMA_ACCEL, res


@pytest.mark.parametrize('kind', ['high', 'const_yaw'])
def test_lever_arm_in_preprocessor_or_ukf_agree_and_are_unbiased(kind):
    """Eq. (2.2) before an H = I filter (with the alpha_meas x r cross term in R) and the
    nonlinear h(x) = a_app + alpha x r + omega x (omega x r) estimate the same a_app."""
    pre, ukf = standard_run(kind, False), standard_run(kind, True)
    assert pre['a_app'] < 2.0 * SIGMA_ACCEL and ukf['a_app'] < 2.0 * SIGMA_ACCEL
    assert abs(pre['a_app'] - ukf['a_app']) < 0.1 * pre['a_app']
    assert abs(pre['alpha'] - ukf['alpha']) < 0.1 * pre['alpha']
    # the uncompensated centripetal bias here is 0.5-0.7 m/s^2; what remains (< 0.02) is the
    # square of the estimate's overshoot after yaw-acceleration steps, in h(x)
    tol = 0.01 if kind == 'const_yaw' else 0.02
    for res in (pre, ukf):
        assert np.all(np.abs(res['a_app_bias']) < tol), res['a_app_bias']


def test_irregular_intervals_and_dropped_samples():
    truth = platform_truth('high', seed=4, jitter=0.4, drop=0.05)
    assert np.ptp(np.diff(truth['t'])) > 0.005
    res = run_pipeline(truth, seed=5)
    assert res['alpha'] * 2.0 <= res['alpha_raw']
    assert res['a_app'] < 2.0 * SIGMA_ACCEL
    assert res['ukf'].rejected == 0 and res['ukf'].resets == 0


def test_P_stays_spd_over_a_long_run():
    truth = platform_truth('high', duration=20.0, seed=6, jitter=0.3)
    res = run_pipeline(truth, lever_arm_in_ukf=True, seed=7, check_P=True)
    assert len(res['min_eig']) > 3500 and np.all(res['min_eig'] > 0.0)
    assert res['ukf'].repairs == 0
    assert np.all((res['confidence'] > 0.0) & (res['confidence'] <= 1.0))


def test_nearest_spd_repairs_an_indefinite_matrix():
    rng = np.random.default_rng(8)
    A = rng.standard_normal((9, 9))
    A = A + A.T + 0.3 * rng.standard_normal((9, 9))      # indefinite and not symmetric
    assert np.linalg.eigvalsh(0.5 * (A + A.T))[0] < 0.0
    B = nearest_spd(A)
    np.testing.assert_allclose(B, B.T)
    assert np.linalg.eigvalsh(B)[0] > 0.0
    scipy.linalg.cholesky(B)
    # the PSD part is kept: nearest_spd of an SPD matrix is the matrix itself
    S = A @ A.T + np.eye(9)
    np.testing.assert_allclose(nearest_spd(S), S, rtol=1e-10)


def test_filter_repairs_an_indefinite_covariance_and_counts_it():
    ukf = steady_filter(50)
    P = ukf.P.copy()
    P[0, 0] = -1.0
    ukf.kf.P = P
    assert ukf.update(measurement(50 / RATE))
    assert ukf.repairs >= 1
    assert np.linalg.eigvalsh(ukf.P)[0] > 0.0 and np.all(np.isfinite(ukf.x))


def test_nan_measurement_is_rejected_and_counted():
    ukf = steady_filter(20)
    x = ukf.x.copy()
    bad = measurement(20 / RATE, omega=(math.nan, 0.0, 0.5))
    assert not ukf.update(bad)
    assert not ukf.update(measurement(math.inf))
    assert ukf.rejected == 2
    np.testing.assert_array_equal(ukf.x, x)
    assert ukf.update(measurement(21 / RATE))


def test_backwards_or_repeated_measurement_is_rejected():
    ukf = steady_filter(20)
    assert not ukf.update(measurement(10 / RATE))
    assert not ukf.update(measurement(19 / RATE))
    assert ukf.rejected == 2 and ukf.updates == 20


def test_gap_longer_than_reset_gap_reinitialises():
    ukf = steady_filter(100)
    t = 99 / RATE + UkfConfig().reset_gap_s + 0.5
    assert ukf.update(measurement(t, omega=(0.0, 0.0, -1.0)))
    assert ukf.resets == 1
    np.testing.assert_allclose(ukf.x[0:3], [0.0, 0.0, -1.0])
    np.testing.assert_allclose(ukf.P, np.diag(np.repeat(np.square(UkfConfig().init_std), 3)))


def test_confidence_is_eq_2_11_and_drops_when_P_grows():
    ukf = steady_filter(400)
    c_steady = ukf.confidence()
    assert 0.0 < c_steady <= 1.0
    assert c_steady == pytest.approx(1.0 / (1.0 + np.trace(ukf.P) / UkfConfig().gamma_p))
    assert c_steady > 0.7                                  # gamma_p default: ~0.8 at steady state
    t_last = ukf.t
    ukf.predict(t_last + 0.5)                              # half a second without updates
    c_gap = ukf.confidence()
    assert c_gap < 0.7 * c_steady
    ukf.update(measurement(t_last + 0.505))                # one update after the gap
    assert ukf.confidence() < c_steady
    assert confidence(np.zeros((9, 9)), 1.0) == 1.0


def test_preview_extrapolates_omega_by_alpha_n_dt():
    """Eq. (2.10) applied N times: omega + N dt alpha; alpha and a_app held."""
    ukf = steady_filter(100, replace(UkfConfig(), smoothing_tau=0.0))
    ukf.kf.x[3:6] = [0.4, -0.2, 2.0]
    est = ukf.estimate()
    pv = ukf.preview(steps=5, dt=0.01)
    np.testing.assert_allclose(pv.omega_G, est.omega_G + 0.05 * est.alpha_G)
    np.testing.assert_allclose(pv.alpha_G, est.alpha_G)
    np.testing.assert_allclose(pv.a_app_G, est.a_app_G)
    assert pv.t == pytest.approx(est.t + 0.05)
    assert np.trace(pv.P) > np.trace(est.P)
    default = ukf.preview()                                # N_LA = 2 steps of 10 ms
    np.testing.assert_allclose(default.omega_G, est.omega_G + 0.02 * est.alpha_G)


def test_preview_smoothing_is_first_order_in_filter_time():
    tau = 0.02
    ukf = steady_filter(100, replace(UkfConfig(), smoothing_tau=tau))
    first = ukf.preview()
    np.testing.assert_allclose(ukf.preview().omega_G, first.omega_G)   # same filter time
    ukf.update(measurement(ukf.t + 1.0 / RATE, omega=(0.0, 0.0, 3.0)))
    raw = transition_matrix(0.02) @ ukf.x
    gain = 1.0 - math.exp(-(1.0 / RATE) / tau)
    np.testing.assert_allclose(ukf.preview().omega_G,
                               first.omega_G + gain * (raw[0:3] - first.omega_G))


def test_process_noise_is_exact_for_any_interval():
    """Q(dt) composes: propagating two half intervals equals one full interval."""
    q = dict(q_omega=0.01, q_alpha=0.08, q_a=0.08, dt_nominal=0.005)
    dt = 0.0123
    F = transition_matrix(dt / 2.0)
    two_halves = F @ process_noise(dt / 2.0, **q) @ F.T + process_noise(dt / 2.0, **q)
    np.testing.assert_allclose(two_halves, process_noise(dt, **q), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(process_noise(0.005, **q)[3:6, 3:6], 0.08 ** 2 * np.eye(3))


def test_alpha_meas_std_and_the_weight_of_alpha_meas(monkeypatch):
    """alpha_meas is a function of the gyro history: at its true std it barely changes the
    estimate versus not using it (a std 200x larger: no weight); at the paper's 0.2 rad/s^2
    it dominates and the alpha error grows several-fold."""
    ukf = PlatformUkf(UkfConfig(), (0.0, 0.0, 0.0), True)
    assert ukf.sigma_alpha == pytest.approx(alpha_meas_noise_std(SIGMA_GYRO, 1.0 / RATE, 6.0))
    assert ukf.sigma_alpha > 5.0
    truth = platform_truth('alpha_step')
    auto = standard_run('alpha_step', True)
    true_std = ukf_module.alpha_meas_std
    monkeypatch.setattr(ukf_module, 'alpha_meas_std', lambda *a, **k: 200.0 * true_std(*a, **k))
    ignored = run_pipeline(truth, True)
    monkeypatch.setattr(ukf_module, 'alpha_meas_std',
                        lambda *a, n_mean=1: 0.2 / np.sqrt(n_mean))     # 5.1.1
    paper = run_pipeline(truth, True)
    assert abs(auto['alpha'] - ignored['alpha']) < 0.05 * ignored['alpha']
    assert paper['alpha'] > 3.0 * auto['alpha']


def test_tick_batched_updates_use_the_mean_at_the_mean_time():
    """200 Hz measurements, 100 Hz ticks: one filter update per tick on the two samples'
    mean, at their mean time, with R of the mean; the per-sample filter sees each one."""
    cfg = UkfConfig()
    batched = PlatformUkf(cfg, (0.0, 0.0, 0.0), update_period=0.01)
    single = PlatformUkf(cfg, (0.0, 0.0, 0.0))
    rng = np.random.default_rng(5)
    for k in range(201):
        m = measurement(k / RATE, omega=0.5 + SIGMA_GYRO * rng.standard_normal(3))
        assert batched.update(m) and single.update(m)
    assert batched.updates == single.updates == 201
    assert single.filter_updates == 201 and batched.filter_updates == 101
    assert batched.t == pytest.approx(1.0 - 0.5 / RATE)     # mean of the samples at 0.995, 1.0
    assert batched.R[0, 0] == pytest.approx(single.R[0, 0] / 2)
    np.testing.assert_allclose(batched.x[0:3], single.x[0:3], atol=0.03)
    assert np.trace(batched.P[0:3, 0:3]) == pytest.approx(np.trace(single.P[0:3, 0:3]), rel=0.2)


def test_closes_tick_finds_the_last_measurement_at_or_before_each_tick():
    assert [closes_tick(k * 0.005, 0.01, 0.005) for k in range(1, 7)] == [False, True] * 3
    assert closes_tick(0.0199, 0.01, 0.005) and closes_tick(0.0201, 0.01, 0.005)  # jitter
    assert not closes_tick(0.0214, 0.01, 0.005) and not closes_tick(0.0124, 0.01, 0.005)
    assert closes_tick(0.0174, 0.01, 0.005)          # the next sample is after the tick
    assert all(closes_tick(k * 0.02, 0.01, 0.02) for k in range(1, 5))   # IMU slower than ticks
    assert closes_tick(0.123, 0.01, None)


@settings(max_examples=300, deadline=None)
@given(t0=st.floats(0.0, 2.5e9), ratio=st.sampled_from([1, 2, 4, 5]))
@example(t0=1.8125, ratio=1)                  # every window boundary on a tick
@example(t0=1797592698.9009876, ratio=2)      # a system-clock epoch, a tick late in a window
def test_closes_tick_closes_every_tick_once_at_any_phase_and_epoch(t0, ratio):
    """Samples `ratio` per tick starting anywhere (a wall-clock epoch of 1.8e9 s, a phase
    that puts a tick in the last quarter of a sample interval): each tick between the first
    and the last sample is closed by exactly one of them."""
    tick = 0.01
    interval = tick / ratio
    times = [t0 + k * interval for k in range(40 * ratio)]
    closing = [t for t in times[1:] if closes_tick(t, tick, interval)]
    assert len(closing) in (39, 40)          # 40 periods of samples: 39 or 40 ticks inside
    gaps = np.diff(closing)
    np.testing.assert_allclose(gaps, tick, atol=1e-6)


@pytest.mark.parametrize('jitter, drop', [(0.0, 0.0), (0.0, 0.05), (0.4, 0.0)])
def test_prediction_made_ahead_is_the_prediction(jitter, drop, monkeypatch):
    """Batched updates predict to the batch's mean time on the measurement before the tick
    (off the latency path); the update on the tick's measurement takes that prediction. The
    estimates equal those of a filter that predicts at the update: on a regular stream (every
    update takes it), with dropped samples and with jittered stamps (where the expected time
    is wrong and the update predicts anew)."""
    truth = platform_truth('high', duration=4.0, seed=4, jitter=jitter, drop=drop)
    pcfg = PreprocessConfig()
    samples = imu_samples(truth, np.array(pcfg.lever_arm))

    def run():
        pre = ImuPreprocessor(pcfg)
        ukf = PlatformUkf(UkfConfig(), pcfg.lever_arm, update_period=0.01)
        out = []
        for s in samples:
            meas = pre.update(s)
            if meas is not None and ukf.update(meas):
                est = ukf.estimate()
                out.append(np.concatenate([[ukf.t], est.omega_G, est.alpha_G, est.a_app_G,
                                           est.P.ravel()]))
        return ukf, np.array(out)

    ahead, with_ahead = run()
    monkeypatch.setattr(PlatformUkf, '_prepare_prior', lambda self, t_next, interval: None)
    plain, without = run()
    np.testing.assert_allclose(with_ahead, without, rtol=1e-12, atol=1e-12)
    assert plain.priors_ahead == 0 and ahead.filter_updates == plain.filter_updates
    if drop == 0.0 and jitter == 0.0:
        assert ahead.priors_ahead >= ahead.filter_updates - 2
    elif drop > 0.0:
        assert 0.5 * ahead.filter_updates < ahead.priors_ahead < ahead.filter_updates - 10
    else:
        assert ahead.priors_ahead < 0.1 * ahead.filter_updates
