"""Platform UKF over x = [omega_G, alpha_G, a_app_G] (paper section 3, eqs. 2.6-2.10) on the
model of `coni_tracker.platform_model` (eqs. 2.1-2.5, 2.11).

The filter is `coni_tracker.unscented.UnscentedFilter` (Merwe's sigma points, eqs.
2.6-2.9), its sigma points drawn from the Cholesky factor of the symmetrised P (one LAPACK
Cholesky, `linalg.upper_cholesky`, per predict and per update), which also repairs a
covariance that is not positive definite (`nearest_spd`).

One module for one object: `PlatformUkf`'s update rate, its batching on the ticks, its repairs
and restarts and its preview are one state machine over the same x, P and time, and read
best together (the model it filters is in `coni_tracker.platform_model`).
"""
from __future__ import annotations

import math

import numpy as np

from coni_tracker.config import PreprocessConfig, UkfConfig
from coni_tracker.linalg import finite, solve_right_spd, upper_cholesky
from coni_tracker.noise_monitor import NoiseMonitor
from coni_tracker.platform_model import (
    DIM_X,
    alpha_meas_std,
    confidence,
    measurement_noise,
    process_model,
    process_noise,
    transition_matrix,
)
from coni_tracker.preprocessing import compensation
from coni_tracker.stamps import REBASED, StampOrder
from coni_tracker.types import PlatformEstimate, PlatformMeasurement
from coni_tracker.unscented import UnscentedFilter


def nearest_spd(A, floor: float = 1e-12) -> np.ndarray:
    """Nearest symmetric positive definite matrix to A (paper 3.4, 'nearest-SPD correction').

    Higham (1988): the nearest symmetric positive semidefinite matrix in the Frobenius norm is
    the symmetric part B = (A + A') / 2 with its negative eigenvalues set to zero. Eigenvalues
    are floored at max(floor, 1e-9 max|lambda|) instead, so that Cholesky succeeds.
    """
    A = np.asarray(A, dtype=float)
    lam, V = np.linalg.eigh(0.5 * (A + A.T))
    lo = max(floor, 1e-9 * float(np.max(np.abs(lam))))
    out = (V * np.maximum(lam, lo)) @ V.T
    return 0.5 * (out + out.T)


def closes_tick(t: float, tick: float, interval: float | None) -> bool:
    """True if a measurement at t, `interval` after the previous one, is the last at or before
    a control tick k * tick: a tick lies in [t - q, t + interval - q), q = a quarter interval
    (a sample up to q after a tick is that tick's, the tolerance `InputMonitor.caught_up`
    waits with). The windows of successive samples tile the time axis, so every tick is
    closed by one sample whatever the phase of the samples against the ticks. Unknown
    interval (None): True."""
    if interval is None or not interval > 0.0:
        return True
    # [a, b) in ticks, both ends moved back by the same 1e-3 tick: a window's end and the next
    # window's start, computed apart, round alike, so no tick falls between them
    a = (t - 0.25 * interval) / tick - 1e-3
    return math.ceil(a) < math.ceil(a + interval / tick)


def _mean(batch: list[PlatformMeasurement]) -> PlatformMeasurement:
    """The mean of measurements, at their mean time."""
    k = 1.0 / len(batch)
    return PlatformMeasurement(
        t=k * math.fsum(m.t for m in batch),
        omega_G=k * sum(m.omega_G for m in batch), alpha_G=k * sum(m.alpha_G for m in batch),
        a_app_G=k * sum(m.a_app_G for m in batch), f_imu_G=k * sum(m.f_imu_G for m in batch))


class PlatformUkf:
    """UKF of the UGV's omega_G, alpha_G, a_app_G with an N-step preview for the MPC.

    Process (eq. 2.4) over the actual interval between updates, Q from `process_noise`
    (per-step q_* at cfg.nominal_rate_hz, scaled exactly with dt).

    Update rate: with update_period > 0 (`from_config`: the control period when the lever arm
    is compensated before the filter) the measurements are collected and the filter updates
    once per tick, on the last measurement at or before it (`closes_tick`), with the mean of
    the n collected ones at their mean time and R for that mean (gyro and accelerometer
    variance / n, the correlated alpha_meas by `alpha_meas_noise_std(n_mean=n)`). At 200 Hz
    and 100 Hz ticks this halves the filter's cost for the same information; the paper's UKF
    runs at 100 Hz. With update_period 0 every measurement is one update.

    Measurement (eqs. 2.1-2.3), by the lever arm's placement:
      * lever_arm_in_ukf False (paper): z = [omega_meas, alpha_meas, a_app_meas], h(x) = x
        (H = I, eq. 2.3), a_app_meas compensated by `ImuPreprocessor` (eq. 2.2). R then has
        the alpha_meas x r_G cross block (`measurement_noise`); with it both placements give
        the same estimate (measured: a_app RMSE within 2%);
      * lever_arm_in_ukf True: z = [omega_meas, alpha_meas, f_imu_G] with
        h(x) = [omega, alpha, a_app + alpha x r_G + omega x (omega x r_G)] (Fig. 2 inverted).

    alpha_meas is the filtered derivative of the same gyro samples: a deterministic function
    of the omega_meas history whose noise is 0.96-correlated with the current gyro noise and
    has no DC content. It carries no information beyond omega_meas, so it is weighted with its
    true std (`alpha_meas_std`, ~5.4 rad/s^2 at 200 Hz / 6 Hz), at which it barely moves the
    estimate; the paper's 0.2 rad/s^2 would trust it as if independent (test_ukf.py checks
    both). The row stays because the preprocessor placement needs it for the cross block.

    Attributes:
        x: (9,) state [omega_G rad/s, alpha_G rad/s^2, a_app_G m/s^2] (eq. 2.1).
        P: (9, 9) state covariance.
        Q: (9, 9) process noise of the last prediction (`process_noise`).
        R: (m, m) measurement noise, m = 9 or 6 (`measurement_noise`: diagonal sigma_omega^2,
            sigma_alpha^2, sigma_a^2, plus the lever-arm cross block in the paper placement).
        sigma_alpha: alpha_meas std used in R (`alpha_meas_std`).
        r_G: (3,) IMU lever arm in G [m].
        t: filter time [s] (time of x, P); t_meas: time of the last accepted measurement.
        update_period: tick of the batched updates [s]; 0: one update per measurement.
        updates, filter_updates, rejected, resets, repairs, divergences: counters (accepted
            measurements, filter updates (initialisations included), refused measurements,
            re-initialisations after a gap > reset_gap_s or on a new time base
            (`StampOrder`), nearest-SPD repairs of P, restarts after an update that failed
            or left x or P non-finite).
        kf: the filter (`coni_tracker.unscented.UnscentedFilter`).
    """

    def __init__(self, cfg: UkfConfig, lever_arm_G, lever_arm_in_ukf: bool = False, *,
                 alpha_cutoff_hz: float | None = None, update_period: float = 0.0):
        """lever_arm_G: IMU position r_G [m] (the preprocessor's lever_arm); alpha_cutoff_hz:
        the preprocessor's derivative cutoff, for the alpha_meas std (default: the
        `PreprocessConfig` default). `from_config` takes both from a PreprocessConfig.
        update_period: batch the updates on ticks of this period [s] (0: none)."""
        if not (math.isfinite(update_period) and update_period >= 0.0):
            raise ValueError(f'update_period must be >= 0 s, got {update_period}')
        self.update_period = float(update_period)
        self.cfg = cfg
        self.r_G = np.asarray(lever_arm_G, dtype=float).reshape(3)
        self.lever_arm_in_ukf = bool(lever_arm_in_ukf)
        self.dt_nominal = 1.0 / cfg.nominal_rate_hz
        if alpha_cutoff_hz is None:
            alpha_cutoff_hz = PreprocessConfig().alpha_cutoff_hz
        self.alpha_cutoff_hz = float(alpha_cutoff_hz)
        self._noise_std = (cfg.sigma_omega, cfg.sigma_a)    # per-sample gyro, accelerometer
        self._R_units = tuple(                               # R at unit variances
            measurement_noise(*unit, None if self.lever_arm_in_ukf else self.r_G)
            for unit in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
        self._R_of_n: dict[int, np.ndarray] = {}             # R per n at _noise_std
        R = self._measurement_noise(1)
        self.gyro_noise = NoiseMonitor(cfg.sigma_omega, cfg.noise_tau_s)
        self.accel_noise = NoiseMonitor(cfg.sigma_a, cfg.noise_tau_s)
        self._factor: tuple | None = None    # (P, S): P symmetric SPD, S' S = P (upper S)
        self._ahead: tuple | None = None     # (x, P, dt, Q, prior, factor): `_prepare_prior`
        self.kf = UnscentedFilter(DIM_X, fx=process_model, hx=self._hx, sqrt=self._sqrt,
                                  condition=self._conditioned, alpha=cfg.sp_alpha,
                                  beta=cfg.sp_beta, kappa=cfg.sp_kappa)
        self.kf.R = R
        self.kf.Q = process_noise(self.dt_nominal, cfg.q_omega, cfg.q_alpha, cfg.q_a,
                                  self.dt_nominal)
        self.t: float | None = None
        self.t_meas: float | None = None
        self.updates = 0
        self.filter_updates = 0
        self.rejected = 0
        self.resets = 0
        self.divergences = 0
        self._order = StampOrder()
        self.repairs = 0
        self.steps_detected = 0
        self.priors_ahead = 0         # filter updates whose prediction was made ahead
        self._smooth = None           # (t, steps, dt, (9,) smoothed preview)
        self._batch: list[PlatformMeasurement] = []
        self._Q_of_dt: dict[float, np.ndarray] = {}
        self._preview_FQ: tuple | None = None   # (h, F(h), Q(h)) of the last preview

    def _measurement_noise(self, n: int) -> np.ndarray:
        """R of the mean of n measurements at the current per-sample noise stds (cached until
        they change); sets sigma_alpha (per sample). R is linear in the three variances, so it
        is a sum of the unit terms `_R_units` scaled by the variances of the mean."""
        R = self._R_of_n.get(n)
        if R is not None:
            return R
        cfg = self.cfg
        sigma_omega, sigma_a = self._noise_std
        self.sigma_alpha = alpha_meas_std(cfg, self.alpha_cutoff_hz, sigma_omega)
        alpha_n = alpha_meas_std(cfg, self.alpha_cutoff_hz, sigma_omega, n_mean=n)
        R_w, R_al, R_a = self._R_units
        R = self._R_of_n[n] = (sigma_omega ** 2 / n) * R_w + alpha_n ** 2 * R_al + (
            sigma_a ** 2 / n) * R_a
        return R

    def _adapt_noise(self, meas: PlatformMeasurement) -> None:
        """Track the sensors' noise (`NoiseMonitor`) and rescale R every 20 samples.

        With adaptive_noise the filter weights the gyro and accelerometer by their measured
        noise, so at 4x noise it smooths more instead of passing the noise on."""
        self.gyro_noise.update(meas.t, meas.omega_G)
        self.accel_noise.update(meas.t, meas.f_imu_G)
        if self.updates % 20 == 0:
            cfg = self.cfg
            s_w = self.gyro_noise.scale(cfg.sigma_omega)
            s_a = self.accel_noise.scale(cfg.sigma_a)
            self._noise_std = (cfg.sigma_omega * math.sqrt(s_w), cfg.sigma_a * math.sqrt(s_a))
            self._R_of_n.clear()

    def _open_for_step(self, z: np.ndarray) -> None:
        """Let a_app follow a step (a UGV launching or braking) at once.

        The random walk of eq. (2.4) makes any step a slow ramp. When the acceleration rows'
        innovation is implausible for the model (Mahalanobis distance^2 above cfg.step_gate,
        chi^2 with 3 dof: 16.3 is p = 0.001), P_aa is widened along the innovation by its
        outer product, so the update takes most of the step in one sample."""
        nu = z[-3:] - self._hx(self.kf.x[None, :])[0, -3:]
        S = self.kf.P[6:9, 6:9] + self.kf.R[-3:, -3:]
        if nu @ solve_right_spd(nu, S) > self.cfg.step_gate:
            P = self.kf.P.copy()                 # a new P: the cached factor is not its own
            P[6:9, 6:9] += np.outer(nu, nu)
            self.kf.P = P
            self.kf.sigmas_f = self.kf.sigma_points(self.kf.x, P)
            self.steps_detected += 1

    @classmethod
    def from_config(cls, preprocess: PreprocessConfig, cfg: UkfConfig,
                    tick: float | None = None) -> PlatformUkf:
        """The UKF matching an `ImuPreprocessor(preprocess)`: its lever arm, its placement
        (lever_arm_in) and its derivative cutoff. Updates are batched on the control period
        `tick` [s] (tick None: one update per measurement) when the lever arm is compensated
        before the filter, as the paper's 100 Hz UKF: half the cost at 200 Hz for the same
        information. With the lever arm in h(x) every measurement is one update: there a
        batch can straddle a UGV step and the step detector opens P_aa twice."""
        batched = tick and preprocess.lever_arm_in == 'preprocessor'
        period = tick if batched else 0.0
        return cls(cfg, preprocess.lever_arm, preprocess.lever_arm_in == 'ukf',
                   alpha_cutoff_hz=preprocess.alpha_cutoff_hz, update_period=period)

    # -- textbook symbols ----------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self.kf.x

    @property
    def P(self) -> np.ndarray:
        return self.kf.P

    @property
    def Q(self) -> np.ndarray:
        return self.kf.Q

    @property
    def R(self) -> np.ndarray:
        return self.kf.R

    @property
    def initialised(self) -> bool:
        return self.t is not None

    # -- model ---------------------------------------------------------------------------
    def _hx(self, X) -> np.ndarray:
        """h(x) for a (k, 9) batch of states (the sigma points) -> (k, m): eq. (2.3) (H = I),
        or the lever-arm model at the IMU (Fig. 2): f_imu_G = a_app + alpha x r_G +
        omega x (omega x r_G), the preprocessor's `compensation`."""
        if not self.lever_arm_in_ukf:
            return X
        f_imu = X[:, 6:9] + compensation(X[:, 0:3], X[:, 3:6], self.r_G)
        return np.concatenate([X[:, 0:6], f_imu], axis=1)

    def _z(self, meas: PlatformMeasurement) -> np.ndarray:
        acc = meas.f_imu_G if self.lever_arm_in_ukf else meas.a_app_G
        return np.concatenate((meas.omega_G, meas.alpha_G, acc)).astype(float)

    def _process_noise(self, dt: float) -> np.ndarray:
        """`process_noise` for this filter's q_*, cached per interval (a few distinct ones)."""
        Q = self._Q_of_dt.get(dt)
        if Q is None:
            if len(self._Q_of_dt) > 8:      # irregular intervals: keep the cache small
                self._Q_of_dt.clear()
            cfg = self.cfg
            Q = self._Q_of_dt[dt] = process_noise(dt, cfg.q_omega, cfg.q_alpha, cfg.q_a,
                                                  self.dt_nominal)
        return Q

    def _transition(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """F(h) and Q(h) of the preview extrapolation over h (Q = 0 for h = 0), cached."""
        if self._preview_FQ is None or self._preview_FQ[0] != h:
            Q = self._process_noise(h) if h > 0.0 else np.zeros((DIM_X, DIM_X))
            self._preview_FQ = (h, transition_matrix(h), Q)
        return self._preview_FQ[1], self._preview_FQ[2]

    # -- numerics ------------------------------------------------------------------------
    def _sqrt(self, M) -> np.ndarray:
        """Upper Cholesky factor S (S' S = M) for the sigma points (eq. 2.6): the one
        `_ensure_spd` computed when M is the P it checked, else computed; repairs M if it is
        not SPD."""
        if self._factor is not None and M is self._factor[0]:
            return self._factor[1]
        try:
            return upper_cholesky(M)
        except np.linalg.LinAlgError:
            self.repairs += 1
            return upper_cholesky(nearest_spd(M))

    def _conditioned(self, P) -> np.ndarray:
        """P symmetrised, or `nearest_spd` of it if Cholesky fails; its factor is kept for
        `_sqrt` (P is replaced, never modified in place, so identity marks it checked)."""
        P = 0.5 * (P + P.T)
        try:
            S = upper_cholesky(P)
        except np.linalg.LinAlgError:
            self.repairs += 1
            P = nearest_spd(P)
            S = upper_cholesky(P)
        self._factor = (P, S)
        return P

    def _ensure_spd(self) -> bool:
        """Symmetrise P; replace it by `nearest_spd` if Cholesky fails. True if repaired.
        A P this method (or the prediction) already checked is left as it is."""
        if self._factor is not None and self.kf.P is self._factor[0]:
            return False
        repairs = self.repairs
        self.kf.P = self._conditioned(self.kf.P)
        return self.repairs > repairs

    # -- filter --------------------------------------------------------------------------
    def initialise(self, meas: PlatformMeasurement) -> None:
        """State from one measurement: omega = omega_meas, alpha = 0, a_app = f_imu_G -
        omega x (omega x r_G); P = diag(init_std^2). alpha_meas (std ~5 rad/s^2) is not used:
        alpha = 0 with init_std[1] = 2 rad/s^2 is the better prior, for alpha and for the
        tangential term (alpha_meas x r would put its noise into a_app)."""
        omega = np.asarray(meas.omega_G, dtype=float)
        alpha = np.zeros(3)
        a_app = np.asarray(meas.f_imu_G, dtype=float) - compensation(omega, alpha, self.r_G)
        self.kf.x = np.concatenate([omega, alpha, a_app])
        s_w, s_al, s_a = self.cfg.init_std
        self.kf.P = np.diag([s_w ** 2] * 3 + [s_al ** 2] * 3 + [s_a ** 2] * 3)
        self.t = self.t_meas = float(meas.t)
        self._smooth = None
        self._batch = []
        self.filter_updates += 1

    def predict(self, t: float) -> None:
        """Time update (eqs. 2.4, 2.8) from the filter time to t with Q(t - self.t); no-op if
        t is not later than the filter time. `update` calls it; call it directly to age the
        estimate without a measurement (P grows, c_ukf drops)."""
        if self.t is None:
            raise RuntimeError('PlatformUkf.predict before the first measurement')
        dt = float(t) - self.t
        if not dt > 0.0:
            return
        self._ensure_spd()
        ahead, self._ahead = self._ahead, None
        if (ahead is not None and ahead[0] is self.kf.x and ahead[1] is self.kf.P
                and abs(ahead[2] - dt) <= 1e-12):
            self.kf.Q = ahead[3]
            self.kf.predict(prior=ahead[4])
            self._factor = ahead[5]
            self.priors_ahead += 1
        else:
            self.kf.Q = self._process_noise(dt)
            self.kf.predict(dt=dt)          # conditions the predicted P (`_conditioned`)
        self.t = float(t)

    def _prepare_prior(self, t_next: float, interval: float) -> None:
        """With batched updates, when the next measurement (expected at t_next) will close
        the tick: compute the prediction to the batch's mean time now, so that the update on
        the tick's measurement (the latency path) takes it instead of computing it. It is the
        same prediction; it is used only if the state is unchanged and the mean time is
        within 1e-12 s of the expected one."""
        if not closes_tick(t_next, self.update_period, interval):
            return
        times = [m.t for m in self._batch] + [t_next]
        dt = (1.0 / len(times)) * math.fsum(times) - self.t     # as `_mean` computes it
        if not dt > 0.0:
            return
        self._ensure_spd()
        factor, Q = self._factor, self._process_noise(dt)
        prior = self.kf.prior(dt, Q)
        self._ahead = (self.kf.x, self.kf.P, dt, Q, prior, self._factor)
        self._factor = factor               # the current P keeps its own factor

    def update(self, meas: PlatformMeasurement) -> bool:
        """Take one measurement; True if it was accepted. It is one measurement update
        (eq. 2.9, after the prediction to its time), or with update_period one of the batch
        that the tick's last measurement updates with. The first call (and the first after a
        gap > reset_gap_s) initialises the state. Refused (counted in `rejected`): non-finite
        values, meas.t not after the last measurement or before the filter time."""
        if not finite(meas.t, meas.omega_G, meas.alpha_G, meas.a_app_G, meas.f_imu_G):
            self.rejected += 1
            return False
        if self.t is None:
            self.initialise(meas)
            self.updates += 1
            return True
        if meas.t <= self.t_meas or meas.t < self.t:
            if self._order.accept(meas.t) != REBASED:
                self.rejected += 1
                return False
            self.resets += 1                    # a new time base: start again from here
            self.initialise(meas)
            self.updates += 1
            return True
        self._order.accept(meas.t)
        interval = meas.t - self.t_meas
        if interval > self.cfg.reset_gap_s:
            self.resets += 1
            self.initialise(meas)
            self.updates += 1
            return True
        if self.cfg.adaptive_noise:
            self._adapt_noise(meas)
        self.t_meas = float(meas.t)
        self.updates += 1
        self._batch.append(meas)
        if self.update_period > 0.0 and not closes_tick(meas.t, self.update_period, interval):
            self._prepare_prior(meas.t + interval, interval)
            return True
        batch, self._batch = self._batch, []
        meas = batch[0] if len(batch) == 1 else _mean(batch)
        try:
            self._filter_update(meas, len(batch))
            diverged = not finite(self.kf.x, self.kf.P)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            diverged = True
        if diverged:                 # never expected from plausible inputs: start again
            self.divergences += 1
            self.initialise(meas)
        return True

    def _filter_update(self, meas: PlatformMeasurement, n: int) -> None:
        """Predict to meas.t and update with it as the mean of n measurements (eq. 2.9)."""
        self.predict(meas.t)
        self.kf.R = self._measurement_noise(n)
        z = self._z(meas)
        if self.cfg.step_gate > 0.0:
            self._open_for_step(z)
        self.kf.update(z)
        self._ensure_spd()
        self.filter_updates += 1

    # -- outputs -------------------------------------------------------------------------
    def confidence(self) -> float:
        """c_ukf of eq. (2.11) from the current P."""
        return confidence(self.kf.P, self.cfg.gamma_p)

    def estimate(self) -> PlatformEstimate:
        """Current x_{k|k}, P_{k|k} and c_ukf (eq. 2.11)."""
        if self.t is None:
            raise RuntimeError('PlatformUkf.estimate before the first measurement')
        x = self.kf.x
        return PlatformEstimate(t=self.t, omega_G=x[0:3].copy(), alpha_G=x[3:6].copy(),
                                a_app_G=x[6:9].copy(), P=self.kf.P.copy(),
                                confidence=self.confidence())

    def a_app_std(self) -> np.ndarray:
        """(3,) 1-sigma of a_app_G from P [m/s^2] (for constraint tightening)."""
        return np.sqrt(np.maximum(np.diag(self.kf.P)[6:9], 0.0))

    def preview(self, steps: int | None = None, dt: float = 0.01) -> PlatformEstimate:
        """N-step preview (eq. 2.10 applied N = steps times, default N_LA = preview_steps),
        smoothed.

        Extrapolation over h = N dt: omega + alpha h, alpha, a_app; its covariance is
        F(h) P F(h)' + Q(h). Smoothing (5.1.1, 'first-order low-pass'): the extrapolated
        (omega, alpha, a_app) vectors of successive calls are low-passed with time constant
        cfg.smoothing_tau in filter time, s <- s + (1 - exp(-(t_k - t_prev) / tau)) (x_p - s);
        a call at the same filter time returns the same value; the smoother restarts on
        (re-)initialisation or when (steps, dt) change; tau = 0 disables it. P is not smoothed
        and the confidence is eq. (2.11) on P_{k|k}. Returned t is the previewed time t_k + h.
        With the defaults the 20 ms lead of the extrapolation about cancels the 20 ms lag of
        the smoothing on omega during a ramp; alpha and a_app only get the lag.
        """
        if self.t is None:
            raise RuntimeError('PlatformUkf.preview before the first measurement')
        n = self.cfg.preview_steps if steps is None else int(steps)
        h = n * float(dt)
        F, Q = self._transition(h)
        x_p = F @ self.kf.x
        P_p = F @ self.kf.P @ F.T + Q
        tau = self.cfg.smoothing_tau
        s = x_p
        if tau > 0.0 and self._smooth is not None and self._smooth[1:3] == (n, float(dt)):
            t_prev, s_prev = self._smooth[0], self._smooth[3]
            gain = 1.0 - math.exp(-max(self.t - t_prev, 0.0) / tau)
            s = s_prev + gain * (x_p - s_prev)
        self._smooth = (self.t, n, float(dt), s.copy())
        return PlatformEstimate(t=self.t + h, omega_G=s[0:3].copy(), alpha_G=s[3:6].copy(),
                                a_app_G=s[6:9].copy(), P=P_p, confidence=self.confidence())
