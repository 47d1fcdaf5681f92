"""Collective thrust [m/s^2] <-> PX4's normalized thrust [0, 1].

The model is linear through the origin and the hover point:

    throttle = hover_throttle * T / g,      T = g * throttle / hover_throttle

with T the mass-normalized collective thrust the controller commands and `hover_throttle` the
normalized thrust that holds the vehicle in hover (PX4's MPC_THR_HOVER). It is what PX4 flies
when its thrust curve is linearised (THR_MDL_FAC calibrated, PX4's own assumption for
MPC_THR_HOVER). Calibrate `hover_throttle` with `coni-tracker-thrust-cal BAG`; the MPC's
residual-acceleration filter absorbs a small error, a large one shows as a steady height error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from coni_tracker.frames import GRAVITY


@dataclass(frozen=True)
class ThrustModel:
    hover_throttle: float = 0.5
    throttle_min: float = 0.0
    throttle_max: float = 1.0

    def __post_init__(self):
        if not 0.0 <= self.throttle_min < self.throttle_max <= 1.0:
            raise ValueError(f'throttle range [{self.throttle_min}, {self.throttle_max}] must '
                             'lie in [0, 1] and not be empty')
        if not self.throttle_min < self.hover_throttle < self.throttle_max:
            raise ValueError(f'hover_throttle {self.hover_throttle} must lie inside the '
                             f'throttle range ({self.throttle_min}, {self.throttle_max})')

    def throttle(self, thrust: float) -> float:
        """Normalized thrust for T [m/s^2], clipped to the throttle range (NaN -> ValueError)."""
        if not math.isfinite(thrust):
            raise ValueError(f'thrust {thrust} is not finite')
        x = self.hover_throttle * thrust / GRAVITY
        return min(max(x, self.throttle_min), self.throttle_max)

    def thrust(self, throttle: float) -> float:
        """T [m/s^2] produced by a normalized thrust."""
        return GRAVITY * throttle / self.hover_throttle

    def describe(self) -> str:
        return (f'throttle = {self.hover_throttle:.3f} * T / {GRAVITY:g} m/s^2, clipped to '
                f'[{self.throttle_min:g}, {self.throttle_max:g}]')


__all__ = ['ThrustModel']
