"""One rigid wheel over its rail, straight from the two profile curves: the vertical
penetration of the wheel into the rail for a wheelset at a given lateral position, height and
roll, each side on its own. An answer independent of the contact tables (it neither solves the
two-rail contact nor interpolates), for checking how they place a wheel over a rail that has
moved on its own.

Dynamics frame (x forward, y right, z down), as `vtcd.coupled.system`: the wheelset centre at
(y_w, Z) with roll phi about +x (the right side moves down), a rail at lateral position y_r.
Placement as `vtcd.contact.geometry` defines it: the rail's gauge point (``gauge_height``
below its top, on its gauge side) at ``gauge / 2`` from the rail's centre line and its top at
z = 0, the wheel profile's origin (nominal radius) at ``flange_back / 2 - flange_back_y``
from the wheelset centre; profile coordinates as `vtcd.contact.profiles` (y towards the field
side, z down).

A wheel point at profile coordinate u lies, before the roll, at (f (b + u), r0 + w(u)) from
the centre (f = -1 on the left, +1 on the right; b the wheel-profile offset); the roll turns it
to (y cos phi - z sin phi, y sin phi + z cos phi). A rail point at profile coordinate v lies at
(y_r + f (gauge / 2 + v - v_gauge), rail(v) - rail_top). The penetration at a lateral position
is the wheel's z less the rail's there (positive: overlap); the wheel's penetration is its
largest value over the lateral positions both surfaces cover.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from vtcd.contact.geometry import WheelsetGeometry
from vtcd.contact.profiles import Profile
from vtcd.errors import VtcdError

SIDE_SIGN = (-1.0, 1.0)  # left rail's field side at -y, right at +y
STEEPEST = 5.0  # |dz/dy| of the profile parts searched (79 deg; S1002's flank is 70 deg)
SAMPLE = 2e-5   # m: the sampling of the coarse search


class WheelOverRail:
    """The rigid-wheel penetration of one wheel into its rail, both sides alike."""

    def __init__(self, wheel: Profile, rail: Profile, geometry: WheelsetGeometry | None = None):
        geo = WheelsetGeometry() if geometry is None else geometry
        self.wheel, self.rail, self.geo = wheel, rail, geo
        self.offset = geo.flange_back / 2.0 - geo.flange_back_y
        self.rail_top = _rail_top(rail)
        self.v_gauge = _gauge_point(rail, self.rail_top + geo.gauge_height)
        self.u = _gentle(wheel)
        self.v = _gentle(rail)
        self.z_centre = 0.0
        self.z_centre = -self.penetration(1, 0.0, 0.0, 0.0)  # centred wheelset just touching

    def penetration(self, side: int, y_rel: float, z: float, roll: float,
                    rail_window: tuple[float, float] | None = None) -> float:
        """Largest penetration (m) of the wheel of ``side`` (0 left, 1 right) into its rail,
        for the wheelset centre ``y_rel`` = y_w - y_r (m) right of the rail's centre line, at
        height ``z`` (m, down) over the centred wheelset that just touches, and ``roll``
        (rad); ``rail_window`` limits the search to rail-profile coordinates (v_lo, v_hi)."""
        if side not in (0, 1):
            raise VtcdError(f"side {side!r} is not valid; use 0 (left) or 1 (right)")
        v = self.v
        if rail_window is not None:
            v = v[(v >= rail_window[0]) & (v <= rail_window[1])]
            if v.size < 3:
                raise VtcdError(f"rail window {rail_window!r} m holds no part of the rail")
        f = SIDE_SIGN[side]
        zc = self.z_centre + z
        yw, zw = self._wheel_points(self.u, f, y_rel, zc, roll)
        order = np.argsort(yw)
        yr, zr = self._rail_points(v, f)
        pen = np.interp(yr, yw[order], zw[order], left=np.nan, right=np.nan) - zr
        if not np.any(np.isfinite(pen)):
            raise VtcdError(f"at y_rel = {y_rel:g} m the wheel does not lie over its rail")
        i = int(np.nanargmax(pen))
        lo, hi = v[max(i - 2, 0)], v[min(i + 2, v.size - 1)]
        res = minimize_scalar(lambda t: -self._penetration_at(t, f, y_rel, zc, roll),
                              bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
        return float(max(-res.fun, pen[i]))

    def _wheel_points(self, u, f, y_rel, zc, roll):
        c, s = math.cos(roll), math.sin(roll)
        y0, z0 = f * (self.offset + u), self.geo.nominal_radius + self.wheel(u)
        return y_rel + y0 * c - z0 * s, zc + y0 * s + z0 * c

    def _rail_points(self, v, f):
        return f * (0.5 * self.geo.gauge + v - self.v_gauge), self.rail(v) - self.rail_top

    def _penetration_at(self, v: float, f, y_rel, zc, roll) -> float:
        """Penetration at the lateral position of rail point v (the wheel point found there)."""
        y_target = float(self._rail_points(v, f)[0])

        def miss(u):
            return float(self._wheel_points(u, f, y_rel, zc, roll)[0]) - y_target

        u_lo, u_hi = self.u[0], self.u[-1]
        if miss(u_lo) * miss(u_hi) > 0:
            return -np.inf
        u = brentq(miss, u_lo, u_hi, xtol=1e-14)
        return float(self._wheel_points(u, f, y_rel, zc, roll)[1]
                     - (self.rail(v) - self.rail_top))


def _gentle(profile: Profile) -> np.ndarray:
    """Sample points of the longest stretch of a profile no steeper than STEEPEST."""
    y = np.arange(profile.y_min, profile.y_max, SAMPLE)
    ok = np.abs(profile.slope(y)) <= STEEPEST
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    k = int(np.argmax(edges[1::2] - edges[::2]))
    return y[edges[2 * k]:edges[2 * k + 1]]


def _rail_top(rail: Profile) -> float:
    """Smallest z of the rail profile (its top)."""
    y = np.linspace(rail.y_min, rail.y_max, 4001)
    i = int(np.argmin(rail(y)))
    res = minimize_scalar(lambda t: float(rail(t)), bounds=(y[max(i - 1, 0)], y[i + 1]),
                          method="bounded", options={"xatol": 1e-13})
    return float(res.fun)


def _gauge_point(rail: Profile, z: float) -> float:
    """Gauge-side (smallest y) rail-profile coordinate at depth z."""
    y = np.linspace(rail.y_min, rail.y_max, 4001)
    below = np.flatnonzero(rail(y) <= z)
    if below.size == 0 or below[0] == 0:
        raise VtcdError(f"{rail.label} does not reach the gauge-measuring depth {z * 1e3:g} mm "
                        "on its gauge side; give a smaller gauge_height or a fuller profile")
    k = int(below[0])
    return float(brentq(lambda t: float(rail(t)) - z, y[k - 1], y[k], xtol=1e-14))
