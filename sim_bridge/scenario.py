"""Typed simulation scenarios (YAML), built on `coni_tracker.params`.

A scenario fixes the UGV motion (piecewise-constant forward and yaw acceleration plus terrain
roll/pitch), the sensors (UGV IMU at a lever arm, relative state of the UAV in G) with their
noise (paper section 2.7, defaults from section 5.1.1 where the paper gives them), the UAV's
actuator model and the reference of eq. (1.12). Unknown keys and out-of-range values raise
`ConfigError` naming the dotted key, e.g. `ugv.segments[2].accel`.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from coni_tracker.params import ConfigError, load, load_yaml, param, replace, section, to_dict
from coni_tracker.paths import scenario_dir

V3 = tuple[float, float, float]

SCENARIO_DIR = scenario_dir()
"""The shipped scenarios (the source tree's, else the installed package's)."""


@dataclass(frozen=True)
class ReferenceConfig:
    """Desired relative state in G, eq. (1.12): hold p_G_A = position, v_G_A = 0, yaw."""
    position: V3 = param((0.0, 0.0, 1.5), -50.0, 50.0, 'm', 'reference p_G_A (H_ref = z)')
    yaw: float = param(0.0, -math.pi, math.pi, 'rad', 'reference yaw of A in G')


UAV_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*')
"""A UAV's name: one ROS name token (its stack's namespace /NAME)."""


@dataclass(frozen=True)
class UavEntry:
    """One UAV of a fleet over the UGV (`uavs:`): its name and its own reference."""
    name: str = param('uav1', doc='the UAV\'s name: its stack runs under the namespace /NAME')
    reference: ReferenceConfig = section(ReferenceConfig)
    initial_offset: V3 = param((0.0, 0.0, 0.0), -50.0, 50.0, 'm',
                               'initial p_G_A minus this UAV\'s reference position')

    def validate(self):
        if not UAV_NAME.fullmatch(self.name):
            raise ValueError(f'name {self.name!r}: a letter, then letters, digits or _')


@dataclass(frozen=True)
class Segment:
    """One interval of constant forward acceleration and yaw acceleration of the UGV."""
    duration: float = param(1.0, 0.0, 3600.0, 's', 'length of the segment')
    accel: float = param(0.0, -20.0, 20.0, 'm/s^2', 'forward acceleration dv/dt')
    yaw_accel: float = param(0.0, -50.0, 50.0, 'rad/s^2', 'yaw acceleration d^2 psi/dt^2')


@dataclass(frozen=True)
class TerrainConfig:
    """Terrain-induced attitude: roll = roll*sin(2 pi f t), pitch = pitch*cos(2 pi f t)."""
    roll: float = param(0.0, 0.0, 0.6, 'rad', 'roll amplitude')
    pitch: float = param(0.0, 0.0, 0.6, 'rad', 'pitch amplitude')
    frequency: float = param(0.5, 0.0, 20.0, 'Hz', 'frequency of both (0: constant attitude)')


@dataclass(frozen=True)
class UgvConfig:
    """UGV motion in W (ENU): horizontal path from speed and yaw, attitude from terrain."""
    speed: float = param(0.0, -20.0, 20.0, 'm/s', 'initial forward speed')
    yaw_rate: float = param(0.0, -10.0, 10.0, 'rad/s', 'initial yaw rate')
    yaw: float = param(0.0, -math.pi, math.pi, 'rad', 'initial heading psi(0)')
    position: V3 = param((0.0, 0.0, 0.0), -1e4, 1e4, 'm', 'initial p_W_G')
    segments: tuple[Segment, ...] = param((), doc='applied in order; after the last one the '
                                                   'speed and yaw rate are held')
    terrain: TerrainConfig = section(TerrainConfig)


@dataclass(frozen=True)
class ImuConfig:
    """UGV IMU: position r_G, mounting and rate (specific force model, paper Fig. 2)."""
    lever_arm: V3 = param((0.3, 0.0, 0.2), -10.0, 10.0, 'm', 'IMU position r_G in G')
    mount_rpy: V3 = param((0.0, 0.0, 0.0), -math.pi, math.pi, 'rad',
                          'IMU mounting rotation R_G_IMU as roll, pitch, yaw')
    rate: float = param(200.0, 50.0, 1000.0, 'Hz', 'sample rate')
    gyro_bias: V3 = param((0.0, 0.0, 0.0), -1.0, 1.0, 'rad/s', 'constant gyro bias (IMU frame)')
    accel_bias: V3 = param((0.0, 0.0, 0.0), -5.0, 5.0, 'm/s^2',
                           'constant accelerometer bias (IMU frame)')
    latency: float = param(0.0, 0.0, 2.0, 's',
                           'delivery delay: a sample taken at its stamp t is delivered at '
                           't + latency (the stamp stays t), e.g. a UGV IMU over a radio link')


@dataclass(frozen=True)
class RelativeSensorConfig:
    """Relative-state measurement of the UAV in G (section 2.7)."""
    rate: float = param(100.0, 1.0, 1000.0, 'Hz', 'sample rate')
    latency: float = param(0.0, 0.0, 1.0, 's',
                           'delivery delay: a sample of the state at its stamp t is delivered '
                           'at t + latency (the stamp stays t)')


@dataclass(frozen=True)
class NoiseConfig:
    """Gaussian noise standard deviations (section 2.7; gyro/accel from section 5.1.1)."""
    gyro: float = param(0.15, 0.0, 10.0, 'rad/s', 'gyro white noise (5.1.1 sigma_omega)')
    accel: float = param(0.12, 0.0, 10.0, 'm/s^2', 'accelerometer white noise (5.1.1 sigma_a)')
    position: float = param(0.02, 0.0, 10.0, 'm', 'relative position sigma_p')
    velocity: float = param(0.05, 0.0, 10.0, 'm/s', 'relative velocity sigma_v')
    attitude: float = param(0.01, 0.0, 1.0, 'rad', 'relative attitude sigma_theta (per axis)')
    scale: float = param(1.0, 0.0, 100.0, '', 'multiplies all of the above (Table 6 noisy: 4)')


@dataclass(frozen=True)
class UavConfig:
    """UAV model: mass-normalized thrust through a first-order lag; body rates through the
    autopilot's closed rate loop, first or second order per axis."""
    tau_rate: float = param(0.03, 0.0, 1.0, 's', 'body-rate lag of a first-order rate loop '
                                                  '(0: ideal)')
    rate_wn: V3 = param((0.0, 0.0, 0.0), 0.0, 500.0, 'rad/s',
                        'natural frequency of a second-order rate loop per body axis (x, y, z; '
                        'what PX4\'s rate PID, the motors and the inertia give); 0: that axis '
                        'is first order with tau_rate')
    rate_zeta: V3 = param((0.7, 0.7, 0.7), 0.05, 5.0, '',
                          'damping ratio of the second-order rate loop per body axis')
    tau_thrust: float = param(0.04, 0.0, 1.0, 's', 'thrust lag (0: ideal)')
    drag: float = param(0.1, 0.0, 5.0, '1/s', 'linear drag on the world velocity (still air)')
    thrust_min: float = param(0.0, 0.0, 100.0, 'm/s^2', 'actuator saturation, lower')
    thrust_max: float = param(25.0, 1.0, 200.0, 'm/s^2', 'actuator saturation, upper')
    rate_max: float = param(8.0, 0.1, 50.0, 'rad/s', 'per-axis body-rate saturation')
    physics_rate: float = param(1000.0, 500.0, 20000.0, 'Hz', 'RK4 step rate')
    command_latency: float = param(0.0, 0.0, 1.0, 's',
                                   'actuation delay: a setpoint given at t takes effect at '
                                   't + command_latency (the previous one holds until then)')

    def validate(self):
        if self.thrust_min >= self.thrust_max:
            raise ValueError('thrust_min must be below thrust_max')
        for name in ('tau_rate', 'tau_thrust'):
            tau = getattr(self, name)
            if 0.0 < tau * self.physics_rate < 1.0:
                raise ValueError(f'{name} {tau} s is shorter than one physics step; '
                                 'use 0 for an ideal actuator or raise physics_rate')
        if max(self.rate_wn) > 0.2 * self.physics_rate:
            raise ValueError(f'rate_wn {self.rate_wn}: above 0.2 x physics_rate; raise '
                             'physics_rate')


@dataclass(frozen=True)
class Scenario:
    """One simulation run."""
    name: str = param('unnamed', doc='label for logs and plots')
    duration: float = param(20.0, 0.01, 3600.0, 's', 'simulated time')
    seed: int = param(0, 0, 2**32 - 1, '', 'seed of all noise streams')
    reference: ReferenceConfig = section(ReferenceConfig)
    initial_offset: V3 = param((0.0, 0.0, 0.0), -50.0, 50.0, 'm',
                               'initial p_G_A minus the reference position')
    ugv: UgvConfig = section(UgvConfig)
    imu: ImuConfig = section(ImuConfig)
    relative: RelativeSensorConfig = section(RelativeSensorConfig)
    noise: NoiseConfig = section(NoiseConfig)
    uav: UavConfig = section(UavConfig)
    uavs: tuple[UavEntry, ...] = param((), doc='several UAVs over the UGV, each with its own '
                                              'name and reference (in place of `reference` and '
                                              '`initial_offset`); all share the `uav` model and '
                                              'the noise. Empty: one UAV')

    def validate(self):
        if not self.uavs:
            return
        names = [u.name for u in self.uavs]
        if len(set(names)) != len(names):
            raise ValueError(f'uavs: names must differ, got {names}')
        if self.reference != ReferenceConfig() or any(self.initial_offset):
            raise ValueError('uavs: give each UAV its reference and initial_offset there, not '
                             'at the top level')

    @property
    def fleet(self) -> tuple[UavEntry, ...]:
        """The UAVs flown: `uavs`, or the one UAV of `reference` and `initial_offset` (name
        '': its stack runs in the simulator's own namespace)."""
        if self.uavs:
            return self.uavs
        return (UavEntry(name='', reference=self.reference, initial_offset=self.initial_offset),)


def one_uav(scenario: Scenario, name: str) -> Scenario:
    """The scenario of `scenario`'s UAV `name` alone (its reference and initial offset at the
    top level): how that UAV flies, the others being without effect on it."""
    entry = {u.name: u for u in scenario.uavs}.get(name)
    if entry is None:
        raise ConfigError(f'uavs: no UAV named {name!r} (there are '
                          f'{", ".join(u.name for u in scenario.uavs) or "none"})')
    data = to_dict(scenario)
    data.update(uavs=[], reference=to_dict(entry.reference),
                initial_offset=list(entry.initial_offset), name=f'{scenario.name}_{name}')
    return from_mapping(data)


def _resolve(path_or_name) -> Path:
    path = Path(path_or_name)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    candidate = scenario_dir() / f'{path_or_name}.yaml'
    return candidate if candidate.exists() else path


def load_scenario(path, overrides: dict | None = None) -> Scenario:
    """Load a scenario from a YAML path (or the bare name of a shipped scenario).

    `overrides` maps dotted keys to values, e.g. {'noise.scale': 4.0}; they are validated.
    """
    scenario = load_yaml(Scenario, _resolve(path))
    return replace(scenario, **overrides) if overrides else scenario


def from_mapping(mapping: dict) -> Scenario:
    """Build a scenario from a plain nested mapping (same schema as the YAML)."""
    return load(Scenario, mapping)


def sweep_scenario(base: Scenario, *, r: float, v: float, omega: float, alpha: float = 0.0,
                   alpha_period: float = 4.0) -> Scenario:
    """Section 5.2.3 sweep point: constant circular motion at speed v and yaw rate omega.

    r is the horizontal offset of the reference from the G origin: reference.position =
    [r, 0, H] with H from `base`. With alpha > 0 the yaw acceleration alternates +alpha, -alpha
    in half-periods of `alpha_period`, so |alpha_G| = alpha throughout while the yaw rate stays
    within [omega, omega + alpha * alpha_period / 2] (a constant alpha would wind omega up
    without bound over the run). The terrain of `base` is kept.
    """
    if alpha_period <= 0.0:
        raise ConfigError(f'alpha_period: must be positive, got {alpha_period}')
    height = base.reference.position[2]
    if alpha == 0.0:
        segments = [{'duration': base.duration, 'accel': 0.0, 'yaw_accel': 0.0}]
    else:
        n = math.ceil(base.duration / (0.5 * alpha_period))
        segments = [{'duration': 0.5 * alpha_period, 'accel': 0.0,
                     'yaw_accel': alpha if i % 2 == 0 else -alpha} for i in range(n)]
    return replace(base, **{'reference.position': [r, 0.0, height], 'ugv.speed': v,
                            'ugv.yaw_rate': omega, 'ugv.segments': segments,
                            'name': f'{base.name}_r{r:g}_v{v:g}_w{omega:g}_a{alpha:g}'})


__all__ = ['SCENARIO_DIR', 'UAV_NAME', 'ConfigError', 'ImuConfig', 'NoiseConfig',
           'ReferenceConfig', 'RelativeSensorConfig', 'Scenario', 'Segment', 'TerrainConfig',
           'UavConfig', 'UavEntry', 'UgvConfig',
           'from_mapping', 'load_scenario', 'one_uav', 'sweep_scenario']
