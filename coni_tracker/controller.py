"""The CGS-MPC controller: relative state + platform estimate -> thrust and body rates.

One `step(t)` = relative-state filter, gain scheduling (eqs. 3.7-3.8), the LTV model with
compensation (eqs. 3.1-3.3), uncertainty tightening, the MPC solve and the setpoint mapping.
The Table 5 variants are switches of this one class (`ControllerConfig.variant`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.frames import E3, GRAVITY, quat_to_rot
from coni_tracker.latency import LatencyPredictor
from coni_tracker.linalg import finite
from coni_tracker.mapping import SetpointMapper
from coni_tracker.mpc import LtvMpc, Model, MpcSolution, discretize, platform_model
from coni_tracker.platform import PlatformPipeline
from coni_tracker.relative_filter import RelativeStateFilter
from coni_tracker.scheduling import GainScheduler, Weights
from coni_tracker.types import ImuSample, PlatformEstimate, RelativeState, Setpoint

ACTIVITY_WINDOW_S = 1.0  # averaging time of the constraint-activity signal
_STATIC = PlatformEstimate(0.0, np.zeros(3), np.zeros(3), GRAVITY * E3)


@dataclass
class StepReport:
    """What one control step did, for diagnostics, metrics and plots."""
    t: float = 0.0
    mode: str = 'hold'            # 'mpc', 'static_gravity' (stale platform) or 'hold'
    u_G: np.ndarray = field(default_factory=lambda: np.zeros(3))
    x_G: np.ndarray | None = None  # [p, v] the MPC started from (filtered; before latency)
    weights: Weights | None = None
    tighten: float = 0.0
    d_G: np.ndarray = field(default_factory=lambda: np.zeros(3))
    solution: MpcSolution | None = None
    saturated: bool = False
    compute_ms: float = 0.0


class CgsMpcController:
    """Feed `set_relative_state` and `set_platform` as data arrives; call `step(t)` at 100 Hz."""

    def __init__(self, cfg: ControllerConfig, p_ref_G, yaw_ref_G: float = 0.0):
        self.cfg = cfg
        self.p_ref = np.asarray(p_ref_G, dtype=float)
        self.yaw_ref = float(yaw_ref_G)
        self.scheduler = GainScheduler(cfg.scheduling, cfg.adaptive_weights, cfg.mpc.dt,
                                       cfg.mpc.terminal)
        self.mpc = LtvMpc(cfg.mpc, cfg.vehicle)
        self.mapper = SetpointMapper(cfg.vehicle, cfg.mpc.dt)
        self.filter = RelativeStateFilter(cfg.relative_filter)
        self.latency = LatencyPredictor(cfg.mpc.latency, cfg.mpc.dt)
        m = cfg.mpc
        n = (min(m.horizon, math.ceil(m.preview_time / m.dt - 1e-9) + 1)
             if m.preview == 'extrapolate' else 1)
        self._preview_tau = np.minimum(np.arange(n) * m.dt, m.preview_time)[:, None]
        self.state: RelativeState | None = None
        self.platform: PlatformEstimate | None = None
        self.rejected = 0
        self.report = StepReport()
        self._applied: tuple | None = None   # (A0, B0, c0, u applied) of the previous step
        self._new_state = False
        self.activity = 0.0                  # recent fraction of clipped setpoints

    def set_reference(self, p_ref_G, yaw_ref_G: float = 0.0) -> None:
        p = np.asarray(p_ref_G, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)) or not np.isfinite(yaw_ref_G):
            self.rejected += 1
            return
        self.p_ref, self.yaw_ref = p, float(yaw_ref_G)

    def set_relative_state(self, rs: RelativeState) -> bool:
        """Accept a finite, time-ordered relative state; otherwise count it and return False."""
        p, v, q = (np.asarray(a, dtype=float) for a in (rs.p_G_A, rs.v_G_A, rs.q_G_A))
        newer = self.state is None or rs.t > self.state.t
        if not (finite(rs.t, p, v, q) and newer and p.shape == v.shape == (3,) and q.shape == (4,)
                and float(q @ q) > 0.25):
            self.rejected += 1
            return False
        self.state = rs
        self._new_state = True
        return True

    def set_platform(self, est: PlatformEstimate | None) -> None:
        if est is not None:
            self.platform = est

    def _horizon_params(self, est: PlatformEstimate):
        """omega (n,3), alpha and a_app (3,) over the distinct stages of the horizon (the last
        one holds to its end): frozen (one stage), or omega extrapolated with alpha up to
        preview_time."""
        omega = est.omega_G + self._preview_tau * est.alpha_G
        return omega, est.alpha_G, est.a_app_G

    def _tightening(self, est: PlatformEstimate) -> float:
        """1-sigma feed-forward uncertainty: a_app plus the Euler term at the reference."""
        P = est.P
        var_a = P[6:9, 6:9].trace() / 3.0
        var_alpha = P[3:6, 3:6].trace() / 3.0
        sigma = np.sqrt(var_a + var_alpha * float(self.p_ref @ self.p_ref))
        return float(min(self.cfg.mpc.tighten_gain * sigma, self.cfg.mpc.tighten_max))

    def step(self, t: float) -> Setpoint:
        """One control period: never returns a non-finite setpoint."""
        t0 = time.perf_counter()
        cfg = self.cfg
        rs = self.state
        report = StepReport(t=t)
        if rs is None or t - rs.t > cfg.mpc.state_timeout:
            hover = np.linalg.norm(self.platform.a_app_G) if self.platform else GRAVITY
            sp = self.mapper.hold(t, hover)
            self.latency.record(sp)
            self._applied = None
            report.compute_ms = 1e3 * (time.perf_counter() - t0)
            self.report = report
            return sp
        est = self.platform
        fresh = est is not None and t - est.t <= cfg.mpc.platform_timeout
        compensation = cfg.compensation and fresh
        if not fresh:
            est = _STATIC
        report.mode = 'mpc' if fresh else 'static_gravity'
        R_G_A = quat_to_rot(rs.q_G_A)
        x = self._filtered_state(rs)
        d = self.filter.d if cfg.relative_filter.enabled else np.zeros(3)
        sigma_d = self.filter.noise_excess() if cfg.relative_filter.enabled else 0.0
        weights = self.scheduler.update(est, sigma_d, self.activity)
        model = platform_model(*self._horizon_params(est), weights, cfg.scheduling,
                               compensation, d_G=d)
        tighten = self._tightening(est) if cfg.use_ukf else 0.0
        x_now, R_now = self._predict_latency(x, R_G_A, model, est.omega_G)
        sol = self.mpc.solve(x_now, self.p_ref, model, weights, tighten)
        mapped = self.mapper.map(t, sol.u0, sol.u1, R_now, est.omega_G, self.yaw_ref)
        sp = mapped.setpoint
        self.latency.record(sp)
        A0, B0, c0 = self.mpc.stage0
        # the filter carries d as a state: predict with the model's affine term less B0 d;
        # it stays at the measurement's time, so with the thrust that acted then
        self._applied = (A0, B0, c0 - B0 @ d, self.latency.acting_thrust() * R_G_A[:, 2])
        report.u_G, report.weights, report.tighten, report.d_G = sol.u0, weights, tighten, d
        report.x_G = x
        report.solution, report.saturated = sol, mapped.saturated
        a = cfg.mpc.dt / ACTIVITY_WINDOW_S
        self.activity += a * (float(mapped.saturated or sol.fallback) - self.activity)
        report.compute_ms = 1e3 * (time.perf_counter() - t0)
        self.report = report
        return sp

    def _predict_latency(self, x, R_G_A, model: Model, omega_G):
        """[p, v] and R_G_A at the time the new setpoint acts (mpc.latency; 0: unchanged)."""
        if self.latency.n == 0:
            return x, R_G_A
        A, B, c, _ = discretize(Model(model.M[:1], model.K[:1], model.g[:1]), self.cfg.mpc.dt)
        return self.latency.predict(x, R_G_A, A[0], B[0], c[0], omega_G)

    def _filtered_state(self, rs: RelativeState) -> np.ndarray:
        """[p, v] for the MPC: filtered (default) or the raw measurement."""
        z_p, z_v = np.asarray(rs.p_G_A, float), np.asarray(rs.v_G_A, float)
        if not self.cfg.relative_filter.enabled:
            return np.concatenate([z_p, z_v])
        f = self.filter
        if not f.initialized or self._applied is None:
            f.reset(z_p, z_v)
        else:
            f.predict(*self._applied)
            if self._new_state:
                f.update(rs.t, z_p, z_v)
        self._new_state = False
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
