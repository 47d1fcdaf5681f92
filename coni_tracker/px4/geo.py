"""Latitude and longitude <-> PX4's local NED frame (its azimuthal equidistant projection).

PX4 projects WGS84 positions onto the plane tangent at its local origin (GPS_GLOBAL_ORIGIN) on
a sphere of radius `EARTH_RADIUS`: with c the angular distance from the origin (lat0, lon0),

    c = acos(sin lat0 sin lat + cos lat0 cos lat cos dlon),   k = c / sin c,
    north = k R (cos lat0 sin lat - sin lat0 cos lat cos dlon),  east = k R cos lat sin dlon,

and down = -(alt - alt0). `local_ned` and `global_position` are each other's inverse.
"""
from __future__ import annotations

import math

EARTH_RADIUS = 6371000.0
"""[m] PX4's sphere for the local projection."""


def local_ned(lat: float, lon: float, alt: float, origin: tuple[float, float, float]
              ) -> tuple[float, float, float]:
    """(north, east, down) [m] of a position (lat, lon [deg], alt [m] AMSL) around
    origin = (lat0, lon0, alt0)."""
    lat0, lon0, alt0 = origin
    p0, p, dl = math.radians(lat0), math.radians(lat), math.radians(lon - lon0)
    cos_c = math.sin(p0) * math.sin(p) + math.cos(p0) * math.cos(p) * math.cos(dl)
    c = math.acos(min(max(cos_c, -1.0), 1.0))
    k = c / math.sin(c) if c > 1e-12 else 1.0
    north = k * EARTH_RADIUS * (math.cos(p0) * math.sin(p)
                                - math.sin(p0) * math.cos(p) * math.cos(dl))
    east = k * EARTH_RADIUS * math.cos(p) * math.sin(dl)
    return north, east, -(alt - alt0)


def global_position(north: float, east: float, down: float,
                    origin: tuple[float, float, float]) -> tuple[float, float, float]:
    """(lat, lon [deg], alt [m]) of a local NED position around origin = (lat0, lon0, alt0)."""
    lat0, lon0, alt0 = origin
    p0 = math.radians(lat0)
    x, y = north / EARTH_RADIUS, east / EARTH_RADIUS
    c = math.hypot(x, y)
    if c < 1e-15:
        return lat0, lon0, alt0 - down
    sin_c, cos_c = math.sin(c), math.cos(c)
    lat = math.asin(cos_c * math.sin(p0) + x * sin_c * math.cos(p0) / c)
    lon = math.radians(lon0) + math.atan2(y * sin_c,
                                          c * math.cos(p0) * cos_c - x * math.sin(p0) * sin_c)
    return math.degrees(lat), math.degrees(lon), alt0 - down


__all__ = ['EARTH_RADIUS', 'global_position', 'local_ned']
