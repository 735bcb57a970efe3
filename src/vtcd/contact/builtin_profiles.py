"""The built-in wheel and rail profiles: S1002 (EN 13715), 60E1 / UIC60 (EN 13674-1) and CHN60
(TB/T 2344) rails inclined by 1/40 by default, and simple analytic shapes for tests (conical
wheel, circular rail). Coordinates as in :mod:`vtcd.contact.profiles`."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from vtcd.contact.profiles import RAIL, WHEEL, Profile
from vtcd.errors import VtcdError

# S1002 wheel profile, EN 13715 (formerly UIC 510-2) analytic definition, lengths in mm, y from
# the tread datum (70 mm from the flange back) positive towards the field side, z = radius
# increase. Section bounds and coefficients as tabulated from the standard by H. Netter (DLR
# Oberpfaffenhofen), widely reproduced (e.g. Lund University course NUMA41, function s1002).
_S1002_BOUNDS = (-70.0, -62.764705882, -49.662510381, -39.764473993, -38.426669071, -35.0,
                 -26.0, 32.15796, 60.0)
_S1002_B = (0.0, -3.358537058e-02, 1.565681624e-03, -2.810427944e-05, 5.844240864e-08,
            -1.562379023e-08, 5.309217349e-15, -5.957839843e-12, 2.646656573e-13)
_S1002_C = (-4.320221063e+03, -1.038384026e+03, -1.065501873e+02, -6.051367875,
            -2.054332446e-01, -4.169739389e-03, -4.687195829e-05, -2.252755540e-07)


def _s1002_mm(s: np.ndarray) -> np.ndarray:
    """S1002 radius increase (mm) at lateral positions ``s`` (mm), sections H..A."""
    def circle(a, r, c, sign):
        return a + sign * np.sqrt(np.maximum(r * r - (s + c) ** 2, 0.0))

    sections = [
        circle(9.519259302, 20.5, 49.5, +1),             # H: flange back
        circle(16.0, 12.0, 55.0, +1),                    # G: flange top
        circle(8.834924130, 20.0, 58.558326413, +1),     # F: flange face
        -93.576667419 - 2.747477419 * s,                 # E: flange flank (70 deg)
        circle(16.446, 13.0, 26.210665, -1),             # D: flange root
        np.polynomial.polynomial.polyval(s, _S1002_C),   # C: throat
        np.polynomial.polynomial.polyval(s, _S1002_B),   # B: tread
        1.364323640 - 0.066666667 * s,                   # A: chamfer side (1:15)
    ]
    b = _S1002_BOUNDS
    conds = [(s >= b[i]) & (s < b[i + 1]) for i in range(8)]
    conds[-1] = (s >= b[7]) & (s <= b[8])
    return np.select(conds, sections, default=np.nan)


def s1002(y_min: float = -0.0696, y_max: float = 0.060, step: float = 1e-4) -> Profile:
    """S1002 wheel (EN 13715), sampled every ``step`` m between ``y_min`` and ``y_max``."""
    if not -0.070 < y_min < y_max <= 0.060:
        raise VtcdError(f"S1002 is defined for -70 mm < y <= 60 mm; got y_min = "
                        f"{y_min * 1e3:g} mm, y_max = {y_max * 1e3:g} mm")
    y = np.linspace(y_min, y_max, int(round((y_max - y_min) / step)) + 1)
    return Profile(y, _s1002_mm(y * 1e3) * 1e-3, WHEEL, "s1002",
                   meta={"source": "EN 13715 S1002 analytic definition"})


@dataclass(frozen=True)
class ArcRailHead:
    """A rail head built from tangent circular arcs, symmetric about its axis (mm).

    ``radii`` from the crown outwards; ``tangent_y[i]`` is the lateral position where arc i
    meets arc i+1; the last arc ends where its tangent reaches the head flank, a line
    inclined ``flank`` (horizontal per vertical) that runs down to ``depth`` below the top.
    """

    radii: tuple[float, ...]
    tangent_y: tuple[float, ...]
    flank: float = 1.0 / 20.0
    depth: float = 35.0

    def arcs(self) -> tuple[list[tuple[np.ndarray, float, float, float]], tuple[float, float]]:
        """The arcs as (centre, radius, start angle, end angle) and the flank start (y, z).

        Angles are those of the outward normal from the upward vertical; a point on an arc is
        ``centre + radius * (sin t, -cos t)`` (z down).
        """
        out = []
        centre = np.array([0.0, self.radii[0]])
        theta0 = 0.0
        ends = [*self.tangent_y, None]
        for k, radius in enumerate(self.radii):
            if k > 0:
                step_in = self.radii[k - 1] - radius
                centre = centre + step_in * np.array([math.sin(theta0), -math.cos(theta0)])
            if ends[k] is None:
                theta1 = math.atan(1.0 / self.flank)
            else:
                theta1 = math.asin((ends[k] - centre[0]) / radius)
            out.append((centre, radius, theta0, theta1))
            theta0 = theta1
        centre, radius, _, theta1 = out[-1]
        start = (centre[0] + radius * math.sin(theta1), centre[1] - radius * math.cos(theta1))
        return out, start

    def half_profile(self, step: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
        """Points (y >= 0, z down, mm) of one half of the head, from the top down the flank."""
        arcs, (y_end, z_end) = self.arcs()
        ys, zs = [np.zeros(1)], [np.zeros(1)]
        for centre, radius, t0, t1 in arcs:
            n = max(int(math.ceil(radius * (t1 - t0) / step)), 2)
            t = np.linspace(t0, t1, n + 1)[1:]
            ys.append(centre[0] + radius * np.sin(t))
            zs.append(centre[1] - radius * np.cos(t))
        zf = np.linspace(z_end, self.depth, max(int((self.depth - z_end) / step), 2) + 1)[1:]
        ys.append(y_end + (zf - z_end) * self.flank)
        zs.append(zf)
        return np.concatenate(ys), np.concatenate(zs)

    def profile(self, name: str, inclination: float, step: float = 0.1) -> Profile:
        """The full head as a rail `Profile` (m), inclined towards the track centre."""
        hy, hz = self.half_profile(step)
        y = np.concatenate([-hy[:0:-1], hy]) * 1e-3
        z = np.concatenate([hz[:0:-1], hz]) * 1e-3
        prof = Profile(y, z, RAIL, name, meta={"inclination": inclination})
        return prof.inclined(inclination) if inclination else prof

    def head_half_width(self) -> float:
        """Half-width (mm) where the last arc meets the flank."""
        return float(self.arcs()[1][0])


# 60E1 (UIC60), EN 13674-1: crown R300 to y = 20.456/2 mm, R80 to 52.053/2 mm, R13 corner,
# then a 1:20 head flank (dimensions of the EN 13674-1 drawing as transcribed in the
# rohrbecka/EN13674 profile library; the head is 72 mm wide where the R13 arc meets the flank).
HEAD_60E1 = ArcRailHead(radii=(300.0, 80.0, 13.0), tangent_y=(20.456 / 2, 52.053 / 2))


def _chn60_head() -> ArcRailHead:
    """CHN60 (TB/T 2344): R300/R80/R13 with a 73 mm head (assumption: the R300 crown as in
    60E1; the R80/R13 tangent point solved so that the head is 73 mm wide at the flank)."""
    def width_error(x2: float) -> float:
        return ArcRailHead((300.0, 80.0, 13.0), (20.456 / 2, x2)).head_half_width() - 36.5

    x2 = brentq(width_error, 24.0, 30.0, xtol=1e-9)
    return ArcRailHead(radii=(300.0, 80.0, 13.0), tangent_y=(20.456 / 2, x2))


def rail_60e1(inclination: float = 1.0 / 40.0) -> Profile:
    """60E1 (UIC60) rail head, EN 13674-1, inclined by ``inclination`` (top at z = 0)."""
    return HEAD_60E1.profile("60e1", _check_inclination(inclination))


def rail_chn60(inclination: float = 1.0 / 40.0) -> Profile:
    """CHN60 rail head (TB/T 2344 radii R300, R80, R13; 73 mm head), inclined."""
    return _chn60_head().profile("chn60", _check_inclination(inclination))


def _check_inclination(value: float) -> float:
    if not 0.0 <= value <= 0.1:
        raise VtcdError(f"rail inclination {value!r} is not plausible; give a slope in "
                        "[0, 0.1], e.g. 0.025 for 1:40")
    return float(value)


def conical_wheel(slope: float, y_min: float = -0.040, y_max: float = 0.060,
                  step: float = 5e-4) -> Profile:
    """A straight cone (no flange): radius increase ``-slope * y`` (test profile)."""
    y = np.arange(y_min, y_max + step / 2, step)
    return Profile(y, -slope * y, WHEEL, f"cone-{slope:g}")


def circular_rail(radius: float, half_width: float | None = None, n: int = 401) -> Profile:
    """A rail head that is one circular arc of ``radius`` (m), top at the origin (test profile).
    ``half_width`` defaults to 0.9 radius (capped at 36 mm)."""
    if radius <= 0:
        raise VtcdError(f"circular rail radius {radius!r} must be > 0 (m)")
    half = min(0.9 * radius, 0.036) if half_width is None else half_width
    if not 0 < half < radius:
        raise VtcdError(f"half_width {half!r} must be in (0, radius = {radius})")
    y = np.linspace(-half, half, n)
    return Profile(y, radius - np.sqrt(radius**2 - y**2), RAIL, f"arc-{radius:g}")


BUILTIN: dict[str, tuple[str, Callable[..., Profile]]] = {
    "s1002": (WHEEL, s1002),
    "60e1": (RAIL, rail_60e1),
    "uic60": (RAIL, rail_60e1),
    "chn60": (RAIL, rail_chn60),
}


def builtin_profile(name: str, kind: str | None = None, **options) -> Profile:
    """A built-in profile by name; rails accept ``inclination`` (default 1/40)."""
    key = name.strip().lower()
    if key not in BUILTIN:
        raise VtcdError(f"unknown built-in profile {name!r}; choose one of "
                        f"{', '.join(sorted(BUILTIN))}")
    own_kind, make = BUILTIN[key]
    if kind is not None and kind != own_kind:
        raise VtcdError(f"built-in profile {name!r} is a {own_kind} profile, not a {kind} "
                        "profile")
    if own_kind == WHEEL:
        options.pop("inclination", None)
    return make(**options)
