"""Random scenarios for Monte-Carlo campaigns: UGV motion, terrain, IMU mounting, reference.

`sample_case(rng, duration)` draws one scenario mapping (the schema of the scenario YAML, so
`coni-tracker-eval CASE.yaml` replays it exactly) within `RANGES`:

- UGV motion: segments of 0.3-2.5 s, each a cruise, a speed change (forward acceleration up to
  +-4 m/s^2), a yaw-rate change (yaw acceleration up to +-3 rad/s^2) or both, drawn so that the
  speed stays in 0-4 m/s, the yaw rate in +-2 rad/s and the lateral acceleration (speed x yaw
  rate) within 6 m/s^2 (what tyres hold) at every instant; the initial speed and yaw rate are
  drawn within the same bounds.
- Terrain roll and pitch amplitudes 0-0.1 rad each at 0.2-1.2 Hz.
- The UGV IMU 0-0.6 m from the G origin in a uniform direction, mounted at a uniformly random
  rotation.
- The reference 0-1.5 m off the G z axis at 0.8-2.5 m height, at a reference yaw of +-pi.
- The noise seed; the noise scale is the campaign's (a level per run, not part of the case).

A case whose reference a multirotor cannot hold is drawn again: holding the reference point
(fixed in G) takes the thrust direction of its acceleration in W plus gravity
(`required_tilt`), and a case needing more tilt than `Ranges.tilt_max` anywhere is rejected.
Terrain rocking is what rules most of them out: at roll amplitude theta and frequency f the
reference h above G accelerates by h theta (2 pi f)^2 (14 m/s^2 at 0.1 rad, 1.2 Hz, 2.5 m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from coni_tracker.frames import E3, GRAVITY


@dataclass(frozen=True)
class Ranges:
    speed: tuple[float, float] = (0.0, 4.0)              # [m/s]
    accel_max: float = 4.0                               # [m/s^2] forward
    yaw_rate_max: float = 2.0                            # [rad/s]
    yaw_accel_max: float = 3.0                           # [rad/s^2]
    lateral_max: float = 6.0                             # [m/s^2] speed x yaw rate
    segment: tuple[float, float] = (0.3, 2.5)            # [s]
    terrain_max: float = 0.1                             # [rad] roll and pitch amplitude
    terrain_frequency: tuple[float, float] = (0.2, 1.2)  # [Hz]
    lever_arm_max: float = 0.6                           # [m]
    reference_offset_max: float = 1.5                    # [m] off the G z axis
    reference_height: tuple[float, float] = (0.8, 2.5)   # [m]
    tilt_max: float = 0.45                  # [rad] required thrust tilt (75 % of the default
                                            # vehicle.tilt_max: room to correct errors)
    tries: int = 1000                       # draws per case before giving up


RANGES = Ranges()
_TRIES = 50
_CHECKS = 9          # points per segment at which the bounds are checked (bilinear in time)


YAW_MAX = 3.1415
"""[rad] the largest yaw a case holds: pi rounded down to the 4 digits of the YAML."""


def _yaw(rng) -> float:
    """A yaw drawn in [-pi, pi], rounded to 4 digits and kept within +-YAW_MAX (rounding alone
    gives 3.1416 near the ends, beyond pi)."""
    return min(max(_round(rng.uniform(-math.pi, math.pi), 4), -YAW_MAX), YAW_MAX)


def _round(x, digits: int) -> float:
    """A plain float (the scenario YAML's), rounded."""
    return round(float(x), digits)


def _admissible(v0: float, w0: float, a: float, alpha: float, d: float, r: Ranges) -> bool:
    for s in np.linspace(0.0, d, _CHECKS):
        v, w = v0 + a * s, w0 + alpha * s
        if not (r.speed[0] - 1e-9 <= v <= r.speed[1] + 1e-9 and abs(w) <= r.yaw_rate_max + 1e-9
                and abs(v * w) <= r.lateral_max + 1e-9):
            return False
    return True


def _segment(rng: np.random.Generator, v: float, w: float, r: Ranges) -> tuple[float, float, float]:
    """(duration, accel, yaw_accel) of one admissible segment from speed v, yaw rate w."""
    for _ in range(_TRIES):
        kind = rng.integers(4)            # cruise, speed change, yaw-rate change, both
        a = rng.uniform(-r.accel_max, r.accel_max) if kind in (1, 3) else 0.0
        alpha = rng.uniform(-r.yaw_accel_max, r.yaw_accel_max) if kind in (2, 3) else 0.0
        d = rng.uniform(*r.segment)
        d, a, alpha = _round(d, 3), _round(a, 4), _round(alpha, 4)   # as the YAML has them
        if _admissible(v, w, a, alpha, d, r):
            return d, a, alpha
    return _round(rng.uniform(*r.segment), 3), 0.0, 0.0   # cruising keeps an admissible state


def sample_case(rng: np.random.Generator, duration: float = 20.0, name: str = 'case',
                ranges: Ranges = RANGES) -> dict:
    """One random scenario mapping (`sim_bridge.scenario.from_mapping` schema) whose
    reference needs at most `ranges.tilt_max` of thrust tilt."""
    for _ in range(ranges.tries):
        case = _draw(rng, duration, name, ranges)
        if required_tilt(case) <= ranges.tilt_max:
            return case
    raise RuntimeError(f'no case within tilt_max {ranges.tilt_max} rad in {ranges.tries} draws')


def required_tilt(case: dict, rate: float = 100.0) -> float:
    """The largest tilt [rad] of the thrust that holds the case's reference point: the point p
    fixed in G accelerates in W by a_W_G + R_W_G (alpha_G x p + omega_G x (omega_G x p)), and
    holding it takes the thrust along that plus g e3 (pi/2 or more: it cannot be held)."""
    from sim_bridge.scenario import from_mapping
    from sim_bridge.ugv import UgvTrajectory
    scenario = from_mapping(case)
    k = UgvTrajectory(scenario.ugv).kinematics(np.arange(0.0, scenario.duration, 1.0 / rate))
    p = np.asarray(scenario.reference.position, dtype=float)
    a_G = np.cross(k.alpha_G, p) + np.cross(k.omega_G, np.cross(k.omega_G, p))
    thrust = k.a_W_G + np.einsum('nij,nj->ni', k.R_W_G, a_G) + GRAVITY * E3
    return float(np.max(np.arccos(np.clip(thrust[:, 2] / np.linalg.norm(thrust, axis=1),
                                          -1.0, 1.0))))


def _draw(rng: np.random.Generator, duration: float, name: str, r: Ranges) -> dict:
    v = _round(rng.uniform(*r.speed), 4)
    w_max = min(r.yaw_rate_max, r.lateral_max / v) if v > 0 else r.yaw_rate_max
    w = _round(rng.uniform(-w_max, w_max) * (1.0 - 1e-4), 4)
    ugv = {'speed': v, 'yaw_rate': w,
           'yaw': _yaw(rng), 'segments': []}
    t = 0.0
    while t < duration:
        d, a, alpha = _segment(rng, v, w, r)
        ugv['segments'].append({'duration': d, 'accel': a, 'yaw_accel': alpha})
        v, w, t = v + a * d, w + alpha * d, t + d
    ugv['terrain'] = {'roll': _round(rng.uniform(0.0, r.terrain_max), 4),
                      'pitch': _round(rng.uniform(0.0, r.terrain_max), 4),
                      'frequency': _round(rng.uniform(*r.terrain_frequency), 3)}
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    lever = direction * r.lever_arm_max * rng.uniform() ** (1.0 / 3.0)    # uniform in the ball
    mount = Rotation.random(random_state=rng).as_euler('xyz')
    offset, bearing = r.reference_offset_max * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
    return {
        'name': name, 'duration': duration, 'seed': int(rng.integers(2**32)),
        'reference': {'position': [_round(offset * math.cos(bearing), 4),
                                   _round(offset * math.sin(bearing), 4),
                                   _round(rng.uniform(*r.reference_height), 4)],
                      'yaw': _yaw(rng)},
        'ugv': ugv,
        'imu': {'lever_arm': [_round(x, 4) for x in lever],
                'mount_rpy': [_round(x, 4) for x in mount]},
    }


def factors(case: dict) -> dict:
    """The sampled factors of a case, one number each (for the report's scatter plots)."""
    segs = case['ugv']['segments']
    v, w, speeds, rates = case['ugv']['speed'], case['ugv']['yaw_rate'], [], []
    for s in segs:
        v, w = v + s['accel'] * s['duration'], w + s['yaw_accel'] * s['duration']
        speeds.append(v)
        rates.append(abs(w))
    return {'max_speed': max([case['ugv']['speed'], *speeds]),
            'max_yaw_rate': max([abs(case['ugv']['yaw_rate']), *rates]),
            'max_accel': max(abs(s['accel']) for s in segs),
            'max_yaw_accel': max(abs(s['yaw_accel']) for s in segs),
            'terrain': max(case['ugv']['terrain']['roll'], case['ugv']['terrain']['pitch']),
            'terrain_frequency': case['ugv']['terrain']['frequency'],
            'lever_arm': float(np.linalg.norm(case['imu']['lever_arm'])),
            'reference_offset': math.hypot(*case['reference']['position'][:2]),
            'reference_height': case['reference']['position'][2],
            'required_tilt': required_tilt(case)}
