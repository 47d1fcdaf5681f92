"""The controller's typed configuration: one source of truth for every parameter.

Defaults follow the paper (section 5.1, Table 4) where it gives values; where we deviate, the
field's doc says why. `config/controller.yaml` mirrors these defaults (a test keeps them equal).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from coni_tracker.params import ConfigError, load_yaml, param, replace, section

VARIANTS = {
    # name: (use_ukf, adaptive_weights, compensation)  -- paper Table 5
    'full': (True, True, True),
    'no_ukf': (False, True, True),
    'no_aw': (True, False, True),
    'no_comp': (True, True, False),
    'mpc_only': (False, False, False),
}

V3 = tuple[float, float, float]
MIN_LAG_STEPS = 4
"""A nonzero vehicle.accel_lag spans at least this many control periods (the MPC's series
discretisation is then accurate to 1e-5) ..."""
MAX_LAG_DECAY = 8.0
"""... and at least the condensed head of the horizon over this: the condensing multiplies
inverse stage matrices over the head, which grow as e^(head / lag) (below e^8 = 3000)."""


@dataclass(frozen=True)
class PreprocessConfig:
    """UGV IMU -> platform motion at the G origin (Fig. 2, eq. 2.2)."""
    lever_arm: V3 = param((0.3, 0.0, 0.2), -10.0, 10.0, 'm', 'IMU position r_G in G')
    mount_rpy: V3 = param((0.0, 0.0, 0.0), -3.1416, 3.1416, 'rad',
                          'IMU mounting rotation R_G_IMU as roll, pitch, yaw')
    alpha_cutoff_hz: float = param(6.0, 0.1, 100.0, 'Hz',
                                   'first-order cutoff of the gyro derivative (alpha_meas)')
    gyro_bias: V3 = param((0.0, 0.0, 0.0), -1.0, 1.0, 'rad/s', 'known gyro bias (IMU frame)')
    accel_bias: V3 = param((0.0, 0.0, 0.0), -5.0, 5.0, 'm/s^2', 'known accel bias (IMU frame)')
    bias_calibration_s: float = param(0.0, 0.0, 60.0, 's',
                                      'average the gyro over this initial time at rest as bias')
    max_gap_s: float = param(0.1, 0.001, 10.0, 's',
                             'a sample gap longer than this resets the derivative filter')
    gyro_max: float = param(35.0, 0.1, 1000.0, 'rad/s',
                            'largest plausible gyro reading per axis (a 2000 deg/s IMU '
                            'saturates at 34.9); larger samples are refused')
    accel_max: float = param(160.0, 1.0, 10000.0, 'm/s^2',
                             'largest plausible accelerometer reading per axis (16 g); larger '
                             'samples are refused')
    lever_arm_in: str = param('preprocessor', choices=('preprocessor', 'ukf'),
                              doc='where lever-arm compensation happens: before the UKF '
                                  '(paper eq. 2.2) or in the UKF measurement model')


@dataclass(frozen=True)
class UkfConfig:
    """Platform UKF over x = [omega, alpha, a_app] (eqs. 2.1-2.11)."""
    sigma_omega: float = param(0.15, 1e-4, 10.0, 'rad/s', 'gyro noise std (5.1.1)')
    sigma_a: float = param(0.12, 1e-4, 10.0, 'm/s^2', 'apparent acceleration noise std (5.1.1)')
    nominal_rate_hz: float = param(200.0, 1.0, 5000.0, 'Hz',
                                   'IMU rate the per-step q_* refer to; Q scales with dt')
    reset_gap_s: float = param(1.0, 0.01, 100.0, 's',
                               'a measurement gap longer than this re-initialises the filter')
    adaptive_noise: bool = param(True, doc='rescale R by the gyro / accelerometer noise '
                                            'measured online (second differences)')
    noise_tau_s: float = param(2.0, 0.05, 100.0, 's', 'time constant of the noise estimate')
    step_gate: float = param(16.3, 0.0, 1e4, '',
                             'a_app innovation (Mahalanobis^2) above which a step is assumed '
                             'and P_aa opened; 0 disables (chi^2 3 dof: 16.3 = p 0.001)')
    q_omega: float = param(1e-3, 0.0, 10.0, 'rad/s', 'process std of omega per nominal step, '
                                                     'beyond alpha integration')
    q_alpha: float = param(0.08, 1e-6, 100.0, 'rad/s^2',
                           'alpha random-walk std per nominal step (tuned: RMSE optimum '
                           '0.08-0.10 for 2 rad/s^2 steps and 2 rad/s yaw at 200 Hz)')
    q_a: float = param(0.08, 1e-6, 100.0, 'm/s^2',
                       'a_app random-walk std per nominal step (tuned: optimum 0.06-0.08 '
                       'for 2.5 m/s^2 steps with 5-200 ms ramps)')
    sp_alpha: float = param(1.0, 1e-3, 1.0, '', 'sigma-point spread alpha (Merwe); 1 with '
                                                'kappa 0 gives non-negative weights (Wc0 = 2)')
    sp_beta: float = param(2.0, 0.0, 10.0, '', 'sigma-point beta (2 = Gaussian)')
    sp_kappa: float = param(0.0, -9.0, 10.0, '', 'sigma-point kappa')
    preview_steps: int = param(2, 0, 50, 'steps', 'N_LA: preview extrapolation (eq. 2.10)')
    smoothing_tau: float = param(0.02, 0.0, 1.0, 's', 'first-order smoothing of the preview')
    gamma_p: float = param(2.0, 1e-6, 1e6, '', 'c_ukf = 1 / (1 + tr(P) / gamma_p) (eq. 2.11); '
                                              'steady tr(P) is ~0.5 (alpha block), c ~ 0.8')
    init_std: V3 = param((0.5, 0.5, 1.0), 1e-6, 100.0, '',
                         'initial std of omega [rad/s], alpha [rad/s^2], a_app [m/s^2]')


@dataclass(frozen=True)
class WeightRange:
    """One diagonal weight block scheduled between its minimum and maximum (Table 4)."""
    min: V3 = param((1.0, 1.0, 1.0), 0.0, 1e9)
    max: V3 = param((1.0, 1.0, 1.0), 0.0, 1e9)

    def validate(self):
        if any(lo > hi for lo, hi in zip(self.min, self.max, strict=False)):
            raise ValueError(f'min {self.min} exceeds max {self.max}')


def _wr(lo, hi):
    return section(lambda: WeightRange(min=lo, max=hi))


@dataclass(frozen=True)
class SchedulingConfig:
    """Continuous gain scheduling (eqs. 3.2-3.3, 3.7-3.8, Table 4)."""
    q_pos: WeightRange = _wr((1800.0, 3500.0, 1800.0), (2800.0, 5500.0, 2800.0))
    q_vel: WeightRange = _wr((150.0, 280.0, 150.0), (450.0, 800.0, 450.0))
    r: WeightRange = _wr((0.003, 0.003, 0.003), (0.35, 0.28, 0.42))
    s_pos: WeightRange = _wr((900.0, 1750.0, 900.0), (1400.0, 2750.0, 1400.0))
    s_vel: WeightRange = _wr((75.0, 140.0, 75.0), (225.0, 400.0, 225.0))
    r_scale: float = param(100.0, 1e-3, 1e6, '',
                           'multiplies Table 4 R: its R_min gives a ~800 s^-2 position gain '
                           'that no quadrotor attitude loop can follow')
    kappa_omega: float = param(0.5, 0.0, 1e3, 's/rad', 'eta gain on |omega| (eq. 3.7)')
    kappa_alpha: float = param(0.2, 0.0, 1e3, 's^2/rad', 'eta gain on |alpha|')
    kappa_a: float = param(0.2, 0.0, 1e3, 's^2/m', 'eta gain on |a_app - g e3|')
    kappa_p: float = param(0.5, 0.0, 1e6, '', 'eta gain on tr(P_ukf)')
    kappa_d: float = param(0.1, 0.0, 1e3, '',
                           'eta gain on sigma_d: relative-measurement noise above nominal '
                           '(std ratio - 1, measured online)')
    kappa_s: float = param(1.0, 0.0, 1e3, '',
                           'eta gain on constraint activity: the fraction of recent steps '
                           'whose setpoint had to be clipped (1 s average)')
    eta_offset: float = param(0.5, -100.0, 100.0, '',
                              'sigmoid centre: eta = sig(s - offset); calm driving gives '
                              'eta ~ 0.5 (Table 4 mid weights)')
    alpha_f: float = param(0.05, 1e-4, 1.0, '', 'weight low-pass per step (eq. 3.8)')
    fixed_eta: float = param(0.5, 0.0, 1.0, '', 'eta used when scheduling is off (no_aw)')
    beta_min: float = param(0.8, 0.0, 1.0, '', 'lowest overall compensation gain beta_comp')
    gamma_cori: float = param(1.0, 0.0, 1.0, '', 'Coriolis compensation coefficient (3.3)')
    gamma_cent: float = param(1.0, 0.0, 1.0, '', 'centrifugal compensation coefficient')
    gamma_eul: float = param(1.0, 0.0, 1.0, '', 'Euler compensation coefficient')
    gamma_app: float = param(1.0, 0.0, 1.0, '',
                             'apparent-acceleration coefficient; applied to a_app - g e3 '
                             'so that static gravity is always compensated in full')


_SLACK = 1e-9
"""Rounding a limit check allows (the mapping clips to the limits exactly)."""


@dataclass(frozen=True)
class VehicleConfig:
    """Physical limits of the UAV and the attitude loop of the setpoint mapping."""
    thrust_min: float = param(2.0, 0.0, 100.0, 'm/s^2', 'lowest collective thrust')
    thrust_max: float = param(20.0, 1.0, 200.0, 'm/s^2', 'highest collective thrust')
    tilt_max: float = param(0.6, 0.05, 1.5, 'rad', 'largest thrust tilt from the G z axis')
    rate_max_rp: float = param(6.0, 0.1, 50.0, 'rad/s', 'roll/pitch rate limit')
    rate_max_yaw: float = param(3.0, 0.1, 50.0, 'rad/s', 'yaw rate limit')
    k_att_rp: float = param(14.0, 0.1, 200.0, '1/s', 'roll/pitch attitude error gain')
    k_att_yaw: float = param(4.0, 0.0, 100.0, '1/s', 'yaw attitude error gain')
    platform_rate_ff: bool = param(True, doc='add R_A_G omega_G to the body rates: what '
                                              'eq. (1.9) needs to hold a relative attitude')
    accel_lag: float = param(0.0, 0.0, 1.0, 's',
                             'time constant of the realised thrust acceleration behind the '
                             'commanded one (the attitude loop, the autopilot\'s rate loop and '
                             'the motors); > 0 adds it to the MPC\'s state (mpc.py); 0: the '
                             'command acts at once')

    def validate(self):
        if self.thrust_min >= self.thrust_max:
            raise ValueError('thrust_min must be below thrust_max')

    def admits(self, thrust: float, rates_A) -> bool:
        """A setpoint this vehicle may fly: finite, thrust in [thrust_min, thrust_max], three
        body rates within rate_max_rp (roll, pitch) and rate_max_yaw (to 1e-9)."""
        try:
            p, q, r = (float(w) for w in rates_A)
            thrust = float(thrust)
        except (TypeError, ValueError):
            return False
        return (all(math.isfinite(x) for x in (thrust, p, q, r))
                and self.thrust_min - _SLACK <= thrust <= self.thrust_max + _SLACK
                and max(abs(p), abs(q)) <= self.rate_max_rp + _SLACK
                and abs(r) <= self.rate_max_yaw + _SLACK)


@dataclass(frozen=True)
class MpcConfig:
    """Linear time-varying MPC over [p, v] in G (section 4, 5.1.2)."""
    dt: float = param(0.01, 1e-3, 0.1, 's', 'control period and model step')
    horizon: int = param(60, 2, 400, 'steps', 'prediction horizon Np')
    control_horizon: int = param(25, 1, 400, 'steps', 'Nc: inputs are held after it')
    u_delta_max: float = param(12.0, 0.1, 100.0, 'm/s^2', '|u - u_ref| per axis (5.1.2)')
    terminal: str = param('dare', choices=('dare', 'table'),
                          doc='terminal weight: discrete LQR (DARE) or Table 4 S')
    preview_time: float = param(0.2, 0.0, 5.0, 's', 'the platform rate over the horizon is '
                                'extrapolated with alpha (eq. 2.10) up to this time, then held')
    tighten_gain: float = param(1.0, 0.0, 100.0, '',
                                'input bounds shrink by this x the 1-sigma a_app uncertainty')
    tighten_max: float = param(3.0, 0.0, 50.0, 'm/s^2', 'largest tightening')
    platform_timeout: float = param(0.2, 0.01, 10.0, 's',
                                    'older platform estimates fall back to static gravity')
    state_timeout: float = param(0.1, 0.01, 10.0, 's',
                                 'older relative states give a hold setpoint (hover, no rates)')
    future_skew: float = param(0.5, 0.0, 10.0, 's',
                               'a relative state or platform estimate stamped further ahead '
                               'of the control tick is refused (a clock that is not ours)')
    position_max: float = param(100.0, 0.1, 1e4, 'm',
                                'largest plausible relative position |p_G_A| and reference '
                                'distance; beyond it a relative state or reference is refused')
    speed_max: float = param(50.0, 0.1, 1e3, 'm/s',
                             'largest plausible relative speed |v_G_A|; beyond it a relative '
                             'state is refused')
    latency: float = param(0.0, 0.0, 0.2, 's',
                           'setpoint-to-actuation delay to compensate (the link, the '
                           'autopilot\'s rate loop and the motors: the mean delay of the body '
                           'rates\' response) on top of the relative state\'s age, measured '
                           'from its stamp at every step; the relative state and attitude are '
                           'predicted over the setpoints in flight (coni_tracker/latency.py). '
                           'With latency_estimate: the value until the first estimate')
    latency_estimate: bool = param(False, doc='estimate the setpoint-to-actuation delay online '
                                              'from the commanded and the measured body rates '
                                              '(coni_tracker/actuation.py) and cap each '
                                              'attitude gain at 0.4 / its axis\'s delay '
                                              '(roll/pitch from latency until the first '
                                              'estimate; yaw estimated on its own)')
    prepare_every: int = param(2, 1, 4, 'steps',
                               'the QP (weights, model matrices, condensing: most of a step\'s '
                               'compute) is built anew every this many steps; the steps between '
                               'reuse the last one with their own relative state, apparent '
                               'acceleration, disturbance estimate and alpha (the Euler term '
                               'to first order), so its model and weights are up to this many '
                               'periods old. 2 halves the preparation\'s CPU')
    max_iter: int = param(400, 10, 100000, '', 'OSQP iteration limit')
    eps_abs: float = param(1e-4, 1e-9, 1.0, '', 'OSQP absolute tolerance')
    eps_rel: float = param(1e-4, 1e-9, 1.0, '', 'OSQP relative tolerance')

    def validate(self):
        if self.control_horizon > self.horizon:
            raise ValueError('control_horizon must not exceed horizon')


@dataclass(frozen=True)
class RelativeFilterConfig:
    """Kalman filter of the measured relative state [p, v] with the MPC's model."""
    enabled: bool = param(True, doc='filter the relative state (off: use raw measurements)')
    q_pos: float = param(0.002, 1e-9, 10.0, 'm', 'process std of p per step')
    q_vel: float = param(0.03, 1e-9, 10.0, 'm/s', 'process std of v per step')
    sigma_pos: float = param(0.02, 1e-6, 10.0, 'm', 'relative position measurement std')
    sigma_vel: float = param(0.05, 1e-6, 10.0, 'm/s', 'relative velocity measurement std')
    adaptive_noise: bool = param(True, doc='rescale R by the noise measured online')
    noise_tau_s: float = param(2.0, 0.05, 100.0, 's', 'time constant of the noise estimate')
    disturbance: bool = param(True, doc='estimate a residual acceleration d (offset-free MPC): '
                                         'model errors, drag, thrust lag')
    q_dist: float = param(0.1, 1e-9, 10.0, 'm/s^2',
                          'random-walk std of d per step: how fast the residual follows a '
                          'changing drag on the world velocity when the UGV accelerates')
    d_max: float = param(3.0, 0.0, 50.0, 'm/s^2', 'bound on |d| per axis')


@dataclass(frozen=True)
class TakeoffConfig:
    """Engagement and take-off: what the controller flies before it tracks the reference."""
    idle_thrust: float = param(1.0, 0.0, 20.0, 'm/s^2',
                               'thrust of the setpoints sent while the autopilot does not fly '
                               'them (not OFFBOARD and armed): low, level, no rates')
    spool_time: float = param(1.5, 0.1, 20.0, 's',
                              'take-off from the ground: the thrust ramps from idle_thrust to '
                              'hover in this time (and on, up to thrust_max, until lift-off)')
    liftoff_height: float = param(0.08, 0.01, 1.0, 'm',
                                  'climb above the point of engagement that counts as lift-off')
    climb_speed: float = param(0.6, 0.05, 5.0, 'm/s',
                               'peak speed of the reference from where the MPC takes over to '
                               'the reference (a minimum-jerk path: climb and hand-over)')
    yaw_rate: float = param(0.6, 0.05, 5.0, 'rad/s',
                            'rate of the reference yaw from the heading at engagement to the '
                            'reference yaw')


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the onboard controller needs."""
    variant: str = param('full', choices=tuple(VARIANTS), doc='ablation switch (Table 5)')
    preprocess: PreprocessConfig = section(PreprocessConfig)
    ukf: UkfConfig = section(UkfConfig)
    scheduling: SchedulingConfig = section(SchedulingConfig)
    vehicle: VehicleConfig = section(VehicleConfig)
    mpc: MpcConfig = section(MpcConfig)
    relative_filter: RelativeFilterConfig = section(RelativeFilterConfig)
    takeoff: TakeoffConfig = section(TakeoffConfig)

    def validate(self):
        m = self.mpc
        lag = self.vehicle.accel_lag
        head = max(m.control_horizon - 1, min(m.horizon, math.ceil(m.preview_time / m.dt)))
        least = max(MIN_LAG_STEPS, head / MAX_LAG_DECAY) * m.dt
        if 0.0 < lag < least:
            raise ValueError(f'vehicle.accel_lag {lag} s: 0 or at least {least:g} s '
                             f'({MIN_LAG_STEPS} control periods, and the condensed horizon '
                             f'head of {head} periods / {MAX_LAG_DECAY:g})')

    @property
    def use_ukf(self) -> bool:
        return VARIANTS[self.variant][0]

    @property
    def adaptive_weights(self) -> bool:
        return VARIANTS[self.variant][1]

    @property
    def compensation(self) -> bool:
        return VARIANTS[self.variant][2]


def load_controller_config(path=None, overrides=None) -> ControllerConfig:
    """Defaults, or the YAML file at `path`, then dotted-key `overrides` ({'mpc.horizon': 40})."""
    cfg = ControllerConfig() if path is None else load_yaml(ControllerConfig, path)
    return replace(cfg, **overrides) if overrides else cfg


__all__ = ['VARIANTS', 'ConfigError', 'ControllerConfig', 'load_controller_config']
