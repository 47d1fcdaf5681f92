"""Run the onboard stack against the simulator, headless, and record what happened.

The controller sees only the simulator's sensor messages; the truth is recorded beside it for
metrics. The controller's IMU geometry (lever arm, mounting) is the scenario's: it is the same
physical fact. Its noise settings are not adapted to the scenario's noise scale.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.controller import OnboardStack
from coni_tracker.metrics import tracking_metrics
from coni_tracker.params import replace
from coni_tracker.types import ImuSample
from sim_bridge.scenario import Scenario
from sim_bridge.simulator import Simulator

TILT_MARGIN = 0.02  # rad beyond tilt_max that counts as a violated tilt constraint


def controller_for(scenario: Scenario, cfg: ControllerConfig) -> ControllerConfig:
    """The controller config with the scenario's IMU mounting."""
    return replace(cfg, **{'preprocess.lever_arm': scenario.imu.lever_arm,
                           'preprocess.mount_rpy': scenario.imu.mount_rpy})


@dataclass
class RunResult:
    """Time series (arrays, one row per control step) and metrics of one run."""
    scenario: Scenario
    variant: str
    series: dict
    metrics: dict


def event_times(scenario: Scenario) -> list[float]:
    """Times at which the UGV's forward or yaw acceleration steps (segment changes).

    The held state after the last segment counts as zero acceleration; t = 0 is an event only
    when the first segment accelerates.
    """
    t, prev, out = 0.0, (0.0, 0.0), []
    for seg in scenario.ugv.segments:
        if (seg.accel, seg.yaw_accel) != prev:
            out.append(t)
        prev = (seg.accel, seg.yaw_accel)
        t += seg.duration
    if prev != (0.0, 0.0):
        out.append(t)
    return out


def run_closed_loop(scenario: Scenario, cfg: ControllerConfig, progress=None) -> RunResult:
    """Simulate `scenario` with the controller `cfg`; `progress(fraction)` is called ~50 times."""
    cfg = controller_for(scenario, cfg)
    sim = Simulator(scenario)
    ref = scenario.reference
    stack = OnboardStack(cfg, ref.position, ref.yaw)
    ctrl = stack.controller
    dt = cfg.mpc.dt
    n = round(scenario.duration / dt)
    rec = {k: [] for k in ('t', 'p_G_A', 'v_G_A', 'p_meas', 'p_est', 'u_G', 'thrust', 'rates',
                           'eta', 'q_pos', 'r', 'beta', 'tighten', 'd_G', 'omega_G', 'omega_est',
                           'alpha_G', 'alpha_est', 'a_app_G', 'a_app_est', 'compute_ms',
                           'iterations', 'fallback', 'saturated', 'tilt', 'mode')}
    tan_tilt_max = np.tan(cfg.vehicle.tilt_max + TILT_MARGIN)
    wall0 = time.perf_counter()
    msgs = sim.advance(None, 0.0)
    every = max(n // 50, 1)
    for k in range(n):
        for m in msgs:
            if isinstance(m, ImuSample):
                stack.on_imu(m)
            else:
                stack.on_relative_state(m)
        truth = sim.truth()
        ctrl.set_body_rates(truth.t, truth.uav.omega_A)    # the vehicle's gyro (noise-free)
        sp = stack.step(sim.t)
        rep = ctrl.report
        est = ctrl.platform
        w = rep.weights
        z_A = truth.R_G_A[:, 2]
        rec['t'].append(truth.t)
        rec['p_G_A'].append(truth.p_G_A)
        rec['v_G_A'].append(truth.v_G_A)
        rec['p_meas'].append(ctrl.state.p_G_A if ctrl.state else np.full(3, np.nan))
        rec['p_est'].append(rep.x_G[:3] if rep.x_G is not None else np.full(3, np.nan))
        rec['u_G'].append(rep.u_G)
        rec['thrust'].append(sp.thrust)
        rec['rates'].append(sp.rates_A)
        rec['eta'].append(w.eta if w else np.nan)
        rec['q_pos'].append(w.q_pos if w else np.full(3, np.nan))
        rec['r'].append(w.r if w else np.full(3, np.nan))
        rec['beta'].append(w.beta_comp if w else np.nan)
        rec['tighten'].append(rep.tighten)
        rec['d_G'].append(rep.d_G)
        rec['omega_G'].append(truth.omega_G)
        rec['alpha_G'].append(truth.alpha_G)
        rec['a_app_G'].append(truth.a_app_G)
        for key, attr in (('omega_est', 'omega_G'), ('alpha_est', 'alpha_G'),
                          ('a_app_est', 'a_app_G')):
            rec[key].append(getattr(est, attr) if est else np.full(3, np.nan))
        rec['compute_ms'].append(rep.compute_ms)
        sol = rep.solution
        rec['iterations'].append(sol.iterations if sol else 0)
        rec['fallback'].append(bool(sol and sol.fallback))
        rec['saturated'].append(rep.saturated)
        rec['tilt'].append(float(np.arctan2(np.hypot(z_A[0], z_A[1]), z_A[2])))
        rec['mode'].append(rep.mode)
        msgs = sim.advance(sp, dt)
        if progress is not None and (k + 1) % every == 0:
            progress((k + 1) / n)
    wall = time.perf_counter() - wall0
    series = {k: np.asarray(v) for k, v in rec.items()}
    violated = (series['fallback'] | series['saturated']
                | (np.tan(series['tilt']) > tan_tilt_max))
    series['violated'] = violated
    metrics = tracking_metrics(series['t'], series['p_G_A'], np.asarray(ref.position),
                               series['u_G'], violated, series['compute_ms'],
                               events=event_times(scenario))
    metrics.update({
        'realtime_factor': scenario.duration / wall,
        'fallback_fraction': float(np.mean(series['fallback'])),
        'iterations_p99': float(np.percentile(series['iterations'], 99)),
        'rejected_messages': int(ctrl.rejected + stack.platform.preprocessor.rejected),
        'scenario': scenario.name, 'variant': cfg.variant, 'seed': scenario.seed,
        'noise_scale': scenario.noise.scale,
    })
    return RunResult(scenario, cfg.variant, series, metrics)
