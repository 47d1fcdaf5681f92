"""The CGS-MPC controller: relative state + platform estimate -> thrust and body rates.

One control step = gain scheduling (eqs. 3.7-3.8), the LTV model with compensation (eqs.
3.1-3.3) and the condensed QP (`prepare`), then the relative-state filter, uncertainty
tightening, the MPC solve and the setpoint mapping (`step`). The first part runs between
steps (`prepare`), from the platform estimate of the previous step (its omega
extrapolated by one period), so that the time from the newest measurements to the setpoint
is only the second part; a_app, d and the relative state always enter fresh, the newest alpha
to first order. The Table 5
variants are switches of this one class (`ControllerConfig.variant`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from coni_tracker.actuation import ActuationEstimator
from coni_tracker.config import ControllerConfig
from coni_tracker.frames import E3, GRAVITY, cross, quat_to_rot
from coni_tracker.latency import LatencyPredictor
from coni_tracker.linalg import finite
from coni_tracker.mapping import SetpointMapper
from coni_tracker.mpc import LtvMpc, MpcSolution, PreparedQp, affine_term, platform_model
from coni_tracker.platform import PlatformPipeline
from coni_tracker.relative_filter import RelativeStateFilter
from coni_tracker.scheduling import GainScheduler, Weights
from coni_tracker.stamps import REBASED, REFUSED, StampOrder
from coni_tracker.types import ImuSample, PlatformEstimate, RelativeState, Setpoint

ACTIVITY_WINDOW_S = 1.0  # averaging time of the constraint-activity signal
MAX_LATENCY = 0.3        # [s] the most loop latency (age + actuation delay) compensated
ATTITUDE_MARGIN = 0.4
"""With an estimated actuation delay D of an axis, its attitude gain is at most this / D: the
attitude loop around a rate response with that mean delay stays well damped (damping ratio
about 0.7 at 0.4 for a first-order response)."""
_STATIC = PlatformEstimate(0.0, np.zeros(3), np.zeros(3), GRAVITY * E3)


@dataclass
class StepReport:
    """What one control step did, for diagnostics, metrics and plots."""
    t: float = 0.0
    mode: str = 'hold'            # 'mpc', 'static_gravity' (stale platform) or 'hold'; the
    #                               supervisor's 'idle' and 'spool' (engagement.py), no MPC
    phase: str = 'track'          # the supervisor's phase (engagement.PHASES)
    u_G: np.ndarray = field(default_factory=lambda: np.zeros(3))
    x_G: np.ndarray | None = None  # the state the MPC started from (filtered; before latency)
    weights: Weights | None = None
    tighten: float = 0.0
    d_G: np.ndarray = field(default_factory=lambda: np.zeros(3))
    solution: MpcSolution | None = None
    saturated: bool = False
    compute_ms: float = 0.0
    """Time of `step` itself (with a `prepare` it had to do)."""
    prepare_ms: float = 0.0
    """Time of the `prepare` this step used, wherever it ran."""
    latency_ms: float = 0.0
    """The loop latency compensated: the relative state's age plus the actuation delay."""


@dataclass(frozen=True)
class _Prepared:
    """A QP prepared for the next step and what it was prepared from."""
    static: bool                  # for the static-gravity model (platform estimate stale)
    p_ref: np.ndarray             # the reference object it was built for
    alpha_G: np.ndarray           # the alpha in its Euler term
    weights: Weights
    qp: PreparedQp


class CgsMpcController:
    """Feed `set_relative_state` and `set_platform` as data arrives; call `step(t)` at 100 Hz."""

    def __init__(self, cfg: ControllerConfig, p_ref_G, yaw_ref_G: float = 0.0):
        self.cfg = cfg
        self.p_ref = np.asarray(p_ref_G, dtype=float)
        self.yaw_ref = float(yaw_ref_G)
        self.scheduler = GainScheduler(cfg.scheduling, cfg.adaptive_weights, cfg.mpc.dt,
                                       cfg.mpc.terminal)
        self.mpc = LtvMpc(cfg.mpc, cfg.vehicle)
        self.mapper = SetpointMapper(cfg.vehicle)
        self.filter = RelativeStateFilter(cfg.relative_filter)
        self.latency = LatencyPredictor(MAX_LATENCY, cfg.mpc.dt)
        self.actuation = self.yaw_actuation = None
        if cfg.mpc.latency_estimate:
            self.actuation = ActuationEstimator(cfg.mpc.dt, axes=(0, 1))
            self.yaw_actuation = ActuationEstimator(cfg.mpc.dt, axes=(2,), phase=1.0)
        m = cfg.mpc
        n = min(m.horizon, math.ceil(m.preview_time / m.dt - 1e-9) + 1)
        self._preview_tau = np.minimum(np.arange(n) * m.dt, m.preview_time)[:, None]
        self.state: RelativeState | None = None
        self.platform: PlatformEstimate | None = None
        self.rejected = 0
        self.report = StepReport()
        self._applied: tuple | None = None   # (A0, B0, c0, u applied) of the previous step
        self._used: PlatformEstimate | None = None   # the previous step's platform estimate
        self._prepared: _Prepared | None = None
        self._reusable: _Prepared | None = None     # the newest QP built, for mpc.prepare_every
        self._reuses_left = 0
        self._identify_t: float | None = None  # the tick whose actuation fits are due
        self._last_tick: float | None = None   # t of the last step
        self.state_order = StampOrder()       # the relative states' time order
        self._filter_predicted = False       # the filter is at this step's time already
        self._new_state = False
        self.activity = 0.0                  # recent fraction of clipped setpoints

    def reset(self) -> None:
        """Start afresh at the next step: the relative-state filter (and its disturbance
        estimate) re-initialised from the next measurement, no prepared QP, no setpoint
        history, no constraint activity; the platform estimate and the reference stay."""
        self.filter = RelativeStateFilter(self.cfg.relative_filter)
        self.latency = LatencyPredictor(MAX_LATENCY, self.cfg.mpc.dt)
        self._applied = self._used = self._prepared = self._reusable = None
        self._filter_predicted = False
        self.activity = 0.0

    def valid_reference(self, p_ref_G, yaw_ref_G) -> bool:
        """A finite 3-vector no further than mpc.position_max, and a finite yaw."""
        p = np.asarray(p_ref_G, dtype=float)
        return (p.shape == (3,) and finite(p, yaw_ref_G)
                and float(np.linalg.norm(p)) <= self.cfg.mpc.position_max)

    def set_reference(self, p_ref_G, yaw_ref_G: float = 0.0) -> None:
        if not self.valid_reference(p_ref_G, yaw_ref_G):
            self.rejected += 1
            return
        self.p_ref, self.yaw_ref = np.asarray(p_ref_G, dtype=float), float(yaw_ref_G)

    def set_relative_state(self, rs: RelativeState) -> bool:
        """Accept a plausible, time-ordered relative state; otherwise count it and return
        False. Plausible: finite, p and v 3-vectors within mpc.position_max and
        mpc.speed_max, q a 4-vector of norm 0.5-2 (normalised here), stamped no more than
        mpc.future_skew after the last control tick. A run of time-ordered states all older
        than the last accepted one is a new time base (`StampOrder`): the controller starts
        afresh on it (`reset`)."""
        m = self.cfg.mpc
        try:
            p, v, q = (np.asarray(a, dtype=float) for a in (rs.p_G_A, rs.v_G_A, rs.q_G_A))
            t = float(rs.t)
        except (TypeError, ValueError):
            self.rejected += 1
            return False
        q_norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
        plausible = (p.shape == v.shape == (3,) and finite(t, p, v, q)
                     and float(np.linalg.norm(p)) <= m.position_max
                     and float(np.linalg.norm(v)) <= m.speed_max
                     and 0.5 <= q_norm <= 2.0
                     and (self._last_tick is None or t <= self._last_tick + m.future_skew))
        order = self.state_order.accept(t) if plausible else REFUSED
        if order == REFUSED:
            self.rejected += 1
            return False
        if order == REBASED:
            self.reset()
        self.state = RelativeState(t, p, v, q / q_norm)
        self._new_state = True
        return True

    def set_platform(self, est: PlatformEstimate | None) -> None:
        """The platform estimate the next steps use; a non-finite one is refused (counted)."""
        if est is None:
            return
        if not finite(est.t, est.omega_G, est.alpha_G, est.a_app_G, est.P):
            self.rejected += 1
            return
        self.platform = est

    def set_body_rates(self, t: float, rates_A) -> None:
        """The vehicle's measured body rates (FLU) [rad/s] at their sample time t, for the
        online actuation-delay estimate (mpc.latency_estimate); ignored without it."""
        if self.actuation is not None and finite(t, rates_A):
            self.actuation.measurement(t, rates_A)
            self.yaw_actuation.measurement(t, rates_A)

    @property
    def actuation_delay(self) -> float:
        """The setpoint-to-actuation delay compensated [s]: estimated, or mpc.latency."""
        a = self.actuation
        return a.delay if a is not None and a.delay is not None else self.cfg.mpc.latency

    def _horizon_params(self, est: PlatformEstimate, shift: float):
        """omega (n,3) and alpha (3,) over the distinct stages of the horizon (the last one
        holds to its end), `shift` seconds after the estimate: omega extrapolated with alpha
        up to preview_time."""
        return est.omega_G + (self._preview_tau + shift) * est.alpha_G, est.alpha_G

    def _tightening(self, est: PlatformEstimate) -> float:
        """1-sigma feed-forward uncertainty: a_app plus the Euler term at the reference."""
        P = est.P
        var_a = P[6:9, 6:9].trace() / 3.0
        var_alpha = P[3:6, 3:6].trace() / 3.0
        sigma = np.sqrt(var_a + var_alpha * float(self.p_ref @ self.p_ref))
        return float(min(self.cfg.mpc.tighten_gain * sigma, self.cfg.mpc.tighten_max))

    def prepare(self) -> None:
        """Prepare the next step now: the actuation fits that are due and its QP from the
        platform estimate the previous step used and the relative-state filter's prediction
        over the period (or, within mpc.prepare_every, the last QP built); call it between
        steps, when there is time. `step` does it itself when it was not called, with the
        same result."""
        self._identify()
        if self._prepared is None and self._used is not None:
            if self._reuses_left > 0 and self._reusable is not None:     # mpc.prepare_every
                self._prepared = self._reusable
                self._reuses_left -= 1
            else:
                self._prepared = self._prepare(self._used, self.cfg.mpc.dt)
            self._predict_filter()

    def _identify(self) -> None:
        """The actuation estimators' fits due at the last step's tick (each a few ms: off
        the path from the relative state to the setpoint)."""
        if self._identify_t is not None:
            for estimator in (self.actuation, self.yaw_actuation):
                estimator.update(self._identify_t)
            self._identify_t = None

    def _predict_filter(self) -> None:
        """The relative-state filter's prediction with the previous step's model and input."""
        if (self._applied is not None and self.cfg.relative_filter.enabled
                and self.filter.initialized):
            self.filter.predict(*self._applied)
            self._applied = None
            self._filter_predicted = True

    def _prepare(self, est: PlatformEstimate, shift: float) -> _Prepared:
        """Weights (from the scheduling inputs as they are now), model matrices and the QP."""
        cfg = self.cfg
        static = est is _STATIC
        sigma_d = self.filter.noise_excess() if cfg.relative_filter.enabled else 0.0
        weights = self.scheduler.next(est, sigma_d, self.activity)
        omega, alpha = self._horizon_params(est, shift)
        model = platform_model(omega, alpha, est.a_app_G, weights, cfg.scheduling,
                               cfg.compensation and not static, lag=cfg.vehicle.accel_lag)
        self._reusable = _Prepared(static, self.p_ref, alpha, weights,
                                   self.mpc.prepare(model, self.p_ref, weights))
        self._reuses_left = cfg.mpc.prepare_every - 1
        return self._reusable

    def step(self, t: float) -> Setpoint:
        """One control period: never returns a non-finite setpoint."""
        t0 = time.perf_counter()
        cfg = self.cfg
        rs = self.state
        report = StepReport(t=t)
        self._last_tick = t
        if rs is None or not -cfg.mpc.future_skew <= t - rs.t <= cfg.mpc.state_timeout:
            hover = np.linalg.norm(self.platform.a_app_G) if self.platform else GRAVITY
            sp = self.mapper.hold(t, hover)
            self.latency.record(sp, sp.thrust * E3)
            self._applied = self._used = self._prepared = self._reusable = None
            self._filter_predicted = False
            report.compute_ms = 1e3 * (time.perf_counter() - t0)
            self.report = report
            return sp
        est = self.platform
        fresh = (est is not None
                 and -cfg.mpc.future_skew <= t - est.t <= cfg.mpc.platform_timeout)
        if not fresh:
            est = _STATIC
        report.mode = 'mpc' if fresh else 'static_gravity'
        self.prepare()
        prep, self._prepared = self._prepared, None
        if prep is not None and prep.p_ref is not self.p_ref:     # a new reference since
            prep = self._prepare(self._used, cfg.mpc.dt)
        if prep is None or prep.static == fresh:      # first step, or the mode changed
            prep = self._prepare(est, 0.0)
        weights = prep.weights
        self.scheduler.commit(weights)
        R_G_A = quat_to_rot(rs.q_G_A)
        x = self._filtered_state(rs)
        d = self.filter.d if cfg.relative_filter.enabled else np.zeros(3)
        compensation = cfg.compensation and fresh
        g = affine_term(est.a_app_G, weights.beta_comp, cfg.scheduling, compensation, d)
        if compensation and prep.alpha_G is not est.alpha_G:
            # the Euler term with the newest alpha, to first order at the current position:
            # -(alpha - alpha_prepared) x p0 joins the affine term (its error, the alpha change
            # times p_j - p0, is second order; a stale alpha costs 3-5 % RMSE, a stale omega
            # nothing measurable)
            g = g + (weights.beta_comp * cfg.scheduling.gamma_eul) * cross(
                x[:3], est.alpha_G - prep.alpha_G)
        tighten = self._tightening(est) if cfg.use_ukf else 0.0
        qp = prep.qp
        delay = self.actuation_delay
        latency = max(t - rs.t, 0.0) + delay            # the measured age + actuation
        n = self.latency.steps(latency)
        if self.mpc.nx == 9:        # a~ = a_thrust + g, realised at the measurement's time
            acting = self.latency.acting_thrust(n)
            x = np.concatenate([x, g + (float(np.linalg.norm(g)) if acting is None
                                        else acting) * R_G_A[:, 2]])
        x_now, R_now = self.latency.predict(x, R_G_A, qp.A[0], qp.B[0], qp.B[0] @ g,
                                            est.omega_G, n)
        sol = self.mpc.finish(qp, x_now, g, tighten)
        if self.actuation is not None:         # the estimates, or mpc.latency until then
            yaw = self.yaw_actuation.delay
            self.mapper.limit_attitude_gains(ATTITUDE_MARGIN / max(delay, cfg.mpc.dt),
                                             None if yaw is None else
                                             ATTITUDE_MARGIN / max(yaw, cfg.mpc.dt))
        mapped = self.mapper.map(t, sol.u0, R_now, est.omega_G, self.yaw_ref)
        sp = mapped.setpoint
        sp = Setpoint(sp.t, sp.thrust, sp.rates_A, R_G_A.T @ mapped.R_G_Ad)
        self.latency.record(sp, sol.u0)
        if self.actuation is not None:
            for estimator in (self.actuation, self.yaw_actuation):
                estimator.command(t, sp.rates_A)
            self._identify_t = t
        # the filter carries d as a state: predict with the [p, v] model's affine term less
        # B d; it stays at the measurement's time, so with the thrust that acted then
        self._applied = (qp.A_pv, qp.B_pv, qp.B_pv @ (g - d),
                         self.latency.acting_thrust(n) * R_G_A[:, 2])
        report.latency_ms = 1e3 * latency
        self._used = est
        report.u_G, report.weights, report.tighten, report.d_G = sol.u0, weights, tighten, d
        report.x_G = x
        report.solution, report.saturated = sol, mapped.saturated
        a = cfg.mpc.dt / ACTIVITY_WINDOW_S
        self.activity += a * (float(mapped.saturated or sol.fallback) - self.activity)
        report.prepare_ms = prep.qp.prepare_ms
        report.compute_ms = 1e3 * (time.perf_counter() - t0)
        self.report = report
        return sp

    def _filtered_state(self, rs: RelativeState) -> np.ndarray:
        """[p, v] for the MPC: filtered (default) or the raw measurement."""
        z_p, z_v = np.asarray(rs.p_G_A, float), np.asarray(rs.v_G_A, float)
        if not self.cfg.relative_filter.enabled:
            return np.concatenate([z_p, z_v])
        f = self.filter
        self._predict_filter()
        if not (f.initialized and self._filter_predicted):
            f.reset(z_p, z_v)
        elif self._new_state:
            f.update(rs.t, z_p, z_v)
        self._new_state = self._filter_predicted = False
        return f.x


class OnboardStack:
    """Preprocessor + UKF + controller in one process (what `coni-tracker-eval` runs)."""

    def __init__(self, cfg: ControllerConfig, p_ref_G, yaw_ref_G: float = 0.0):
        self.platform = PlatformPipeline(cfg)
        self.controller = CgsMpcController(cfg, p_ref_G, yaw_ref_G)
        self.platform_ms = 0.0

    def on_imu(self, sample: ImuSample) -> None:
        t0 = time.perf_counter()
        self.platform.on_imu(sample)
        self.platform_ms += 1e3 * (time.perf_counter() - t0)

    def on_relative_state(self, rs: RelativeState) -> None:
        self.controller.set_relative_state(rs)

    def step(self, t: float) -> Setpoint:
        t0 = time.perf_counter()
        self.controller.set_platform(self.platform.estimate())
        sp = self.controller.step(t)
        self.controller.report.compute_ms = 1e3 * (time.perf_counter() - t0) + self.platform_ms
        self.platform_ms = 0.0
        return sp
