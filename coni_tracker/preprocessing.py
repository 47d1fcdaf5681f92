"""UGV IMU -> platform motion at the G origin, in G (paper Fig. 2, eqs. 1.7 and 2.2).

Per sample: rotate gyro and specific force from the IMU frame into G (R_G_IMU from the mounting
roll/pitch/yaw), remove the biases, differentiate the gyro with a first-order filter for
alpha_meas, and move the specific force from the IMU position r_G to the G origin (Fig. 2):

    a_app_G = f_G - alpha_G x r_G - omega_G x (omega_G x r_G)        (eq. 2.2)

Which omega/alpha go into that compensation (see `ImuPreprocessor.update`): the rate
omega_c = omega_meas - tau alpha_meas (the derivative filter's own low-pass state) and
alpha_c = alpha_meas, a kinematically consistent pair (alpha_meas is exactly d/dt omega_c).
The alpha_meas noise this puts into a_app_meas (r x noise, ~2 m/s^2 at r = 0.3 m) is removed
by the UKF through the cross-covariance it puts in R
(`coni_tracker.platform_model.measurement_noise`).
"""
from __future__ import annotations

import math

import numpy as np

from coni_tracker.config import PreprocessConfig
from coni_tracker.frames import cross, rpy_to_rot
from coni_tracker.linalg import finite
from coni_tracker.stamps import REBASED, REFUSED, StampOrder
from coni_tracker.types import ImuSample, PlatformMeasurement


def derivative_filter_coefficient(dt: float, cutoff_hz: float) -> float:
    """beta = exp(-dt / tau), tau = 1 / (2 pi f_c): pole of the exact discrete derivative filter."""
    return math.exp(-dt * 2.0 * math.pi * cutoff_hz)


def alpha_meas_noise_std(sigma_omega: float, dt: float, cutoff_hz: float,
                         n_mean: int = 1) -> float:
    """Std of alpha_meas produced by white gyro noise (std sigma_omega, sample interval dt),
    or of the mean of n_mean consecutive alpha_meas (what a tick-batched UKF update sees).

    The filter of `ImuPreprocessor` is alpha_k = beta alpha_{k-1} + (1 - beta) d_k with
    d_k = (omega_k - omega_{k-1}) / dt. For white omega noise n_k its impulse response on n is
    c [1, -(1-beta), -(1-beta) beta, -(1-beta) beta^2, ...], c = (1 - beta) / dt, so

        var(alpha_meas) = c^2 sigma^2 (1 + (1-beta)^2 / (1 - beta^2))
                        = sigma^2 ((1 - beta) / dt)^2 * 2 / (1 + beta).

    The mean of n_mean outputs has the impulse response convolved with a box of n_mean / n_mean
    (summed numerically: consecutive alpha_meas are correlated, so it is not var / n_mean).
    The noise is far from independent of the gyro noise: corr(alpha_meas noise, omega noise at
    the same sample) = sqrt((1 + beta) / 2) (0.96 at 200 Hz, 6 Hz), and its spectrum vanishes
    at zero frequency (its running sum is a difference of gyro noise).
    """
    beta = derivative_filter_coefficient(dt, cutoff_hz)
    c = (1.0 - beta) / dt
    if n_mean <= 1:
        return sigma_omega * c * math.sqrt(2.0 / (1.0 + beta))
    taps = n_mean + (math.ceil(math.log(1e-9) / math.log(beta)) if 0.0 < beta < 1.0 else 1)
    h = np.empty(taps)
    h[0] = c
    h[1:] = -c * (1.0 - beta) * beta ** np.arange(taps - 1)
    g = np.convolve(h, np.full(n_mean, 1.0 / n_mean))
    return sigma_omega * math.sqrt(float(g @ g))


class ImuPreprocessor:
    """Turns raw UGV IMU samples into the UKF measurement z of eqs. (2.1)-(2.2).

    Attributes:
        R_G_IMU: (3, 3) rotation IMU -> G from `mount_rpy`.
        r_G: (3,) IMU position in G [m] (the lever arm of Fig. 2).
        gyro_bias_IMU, accel_bias_IMU: (3,) biases removed from the raw readings (IMU frame);
            `gyro_bias_IMU` is replaced by the calibration mean once calibration ends.
        tau: derivative-filter time constant 1 / (2 pi alpha_cutoff_hz) [s].
        omega_G, alpha_G: derivative-filter state (last bias-removed gyro in G, alpha_meas).
        rejected: samples refused (non-finite, of the wrong shape, implausible or out of
            time order).
        rejected_nonfinite, rejected_implausible, rejected_time: the causes of `rejected`
            (implausible: a reading beyond `gyro_max` / `accel_max`, or not a 3-vector).
        resets: derivative-filter restarts after a gap longer than `max_gap_s`.
        order: the stamps' time order (`coni_tracker.stamps.StampOrder`); `order.rebased`
            counts the times the stream was taken onto a new time base.
        calibrating: True while the initial gyro-bias average is being taken.
    """

    def __init__(self, cfg: PreprocessConfig):
        self.cfg = cfg
        self.R_G_IMU = rpy_to_rot(*cfg.mount_rpy)
        self.r_G = np.asarray(cfg.lever_arm, dtype=float)
        self.gyro_bias_IMU = np.asarray(cfg.gyro_bias, dtype=float)
        self.accel_bias_IMU = np.asarray(cfg.accel_bias, dtype=float)
        self.tau = 1.0 / (2.0 * math.pi * cfg.alpha_cutoff_hz)
        self.rejected_nonfinite = 0
        self.rejected_implausible = 0
        self.rejected_time = 0
        self.order = StampOrder()
        self.resets = 0
        self.calibrating = cfg.bias_calibration_s > 0.0
        self._cal_t0: float | None = None
        self._cal_sum = np.zeros(3)
        self._cal_n = 0
        self.t: float | None = None          # time of the last accepted sample
        self.omega_G: np.ndarray | None = None
        self.alpha_G = np.zeros(3)

    @property
    def rejected(self) -> int:
        return self.rejected_nonfinite + self.rejected_implausible + self.rejected_time

    def reset(self) -> None:
        """Forget the derivative-filter state (the next sample only re-initialises it)."""
        self.omega_G = None
        self.alpha_G = np.zeros(3)

    def update(self, sample: ImuSample) -> PlatformMeasurement | None:
        """Process one sample; return the measurement at the G origin, or None.

        None is returned for a rejected sample (non-finite or implausible value, timestamp
        not after the last accepted one: counted in `rejected`; a run of time-ordered samples
        all older than the last accepted one is a new time base, `StampOrder`), while the gyro
        bias is being calibrated, and for the first sample after start, after a gap >
        max_gap_s or on a new time base (it only initialises the derivative filter; alpha is
        undefined there).

        alpha_meas: the gyro rate is taken as linear between samples (first-order hold) and
        passed through the first-order filtered derivative H(s) = s / (tau s + 1). The exact
        discretisation for the actual interval dt is

            alpha_k = beta alpha_{k-1} + (1 - beta) (omega_k - omega_{k-1}) / dt,
            beta = exp(-dt / tau),

        so irregular intervals are handled exactly; the filter's low-pass state is
        omega_k - tau alpha_k (H(s) = s L(s) with L(s) = 1 / (tau s + 1)).

        Lever arm (eq. 2.2): eq. (2.2) puts omega_meas and alpha_meas in the compensation.
        Both are poor readings at a 0.3 m lever arm: omega_meas x (omega_meas x r) is biased by
        -2 sigma_omega^2 r (E[n x (n x r)] = -2 sigma^2 r for isotropic noise n) and adds noise
        ~ 2 |omega| |r| sigma_omega; alpha_meas has a std of several rad/s^2 (see
        `alpha_meas_noise_std`). We use omega_c = omega_k - tau alpha_k, the low-passed gyro,
        whose noise variance is (1 - beta) / (1 + beta) of the raw one (about 1/10 at 200 Hz,
        6 Hz), and alpha_c = alpha_meas = d/dt omega_c: the rigid-body acceleration of r under
        one consistent (smoothed) rotation. Measured (0.3 m, 1.0-1.5 rad/s yaw): bias
        2 sigma^2 r (0.014 m/s^2) with omega_meas, < 0.002 with omega_c, and the lowest UKF
        a_app RMSE of omega_meas, bias-corrected omega_meas and omega_c. The tangential term
        carries the alpha_meas noise (r x noise, ~2 m/s^2): a causal alpha with less noise
        lags the 0.6 m/s^2 Euler term of a 2 rad/s^2 step, whereas this noise is known
        exactly, so `coni_tracker.ukf.PlatformUkf` removes it with the alpha_meas x r cross
        term of R. Doing the compensation in the UKF (lever_arm_in = 'ukf') is equivalent.
        """
        try:
            t = float(sample.t)
            gyro = np.asarray(sample.gyro, dtype=float)
            accel = np.asarray(sample.accel, dtype=float)
        except (TypeError, ValueError):          # not numbers at all
            self.rejected_implausible += 1
            return None
        if not finite(t, gyro, accel):
            self.rejected_nonfinite += 1
            return None
        if (gyro.shape != (3,) or accel.shape != (3,)
                or np.max(np.abs(gyro)) > self.cfg.gyro_max
                or np.max(np.abs(accel)) > self.cfg.accel_max):
            self.rejected_implausible += 1
            return None
        order = self.order.accept(t)
        if order == REFUSED:
            self.rejected_time += 1
            return None
        if order == REBASED:
            self.t = None              # the derivative filter starts again on this time base

        if self.calibrating:
            if self._cal_t0 is None:
                self._cal_t0 = t
            if t - self._cal_t0 < self.cfg.bias_calibration_s:
                self._cal_sum += gyro
                self._cal_n += 1
                self.t = t
                return None
            self.gyro_bias_IMU = self._cal_sum / max(self._cal_n, 1)
            self.calibrating = False

        omega_G = self.R_G_IMU @ (gyro - self.gyro_bias_IMU)
        f_imu_G = self.R_G_IMU @ (accel - self.accel_bias_IMU)

        dt = None if self.t is None else t - self.t
        self.t = t
        if dt is None or self.omega_G is None or dt > self.cfg.max_gap_s:
            if dt is not None and self.omega_G is not None:
                self.resets += 1
            self.reset()
            self.omega_G = omega_G
            return None

        beta = math.exp(-dt / self.tau)
        self.alpha_G = beta * self.alpha_G + (1.0 - beta) * (omega_G - self.omega_G) / dt
        self.omega_G = omega_G

        omega_c = omega_G - self.tau * self.alpha_G
        a_app_G = f_imu_G - compensation(omega_c, self.alpha_G, self.r_G)
        return PlatformMeasurement(t=t, omega_G=omega_G, alpha_G=self.alpha_G.copy(),
                                   a_app_G=a_app_G, f_imu_G=f_imu_G)


def compensation(omega_G, alpha_G, r_G) -> np.ndarray:
    """Fig. 2: tangential alpha x r plus centripetal omega x (omega x r) acceleration at r_G.

    f_imu_G = a_app_G + compensation(omega_G, alpha_G, r_G) (eq. 2.2 without noise); shapes
    (..., 3).
    """
    omega_G, alpha_G, r_G = (np.asarray(v, dtype=float) for v in (omega_G, alpha_G, r_G))
    if omega_G.ndim == alpha_G.ndim == r_G.ndim == 1:   # one sample: scalar arithmetic
        (wx, wy, wz), (ax, ay, az), (rx, ry, rz) = omega_G.tolist(), alpha_G.tolist(), r_G.tolist()
        wr, ww = wx * rx + wy * ry + wz * rz, wx * wx + wy * wy + wz * wz
        # omega x (omega x r) = omega (omega . r) - r |omega|^2
        return np.array([ay * rz - az * ry + wx * wr - rx * ww,
                         az * rx - ax * rz + wy * wr - ry * ww,
                         ax * ry - ay * rx + wz * wr - rz * ww])
    return cross(alpha_G, r_G) + cross(omega_G, cross(omega_G, r_G))
