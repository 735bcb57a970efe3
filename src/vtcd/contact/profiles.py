"""Wheel and rail profiles: readers, built-in standard profiles, and a smooth interpolant.

Coordinate convention (one side of the track, both wheel and rail, SI units):

- ``y`` is lateral, positive towards the **field side** (away from the track centre), so the
  wheel flange and the rail gauge face lie at negative ``y``.
- ``z`` is vertical, positive **downwards**. For a wheel, ``z`` is the increase of the radius
  over the nominal radius at the profile origin (tread datum): the flange has ``z > 0``. For a
  rail, ``z`` is the depth below the profile origin (usually the top of the rail).

This is the convention in which SIMPACK profile files are used once their header operations
are applied (and the one of Vollebregt's CONTACT, which ships the Manchester-benchmark files
``MBench_S1002_v3.prw`` / ``MBench_UIC60_v3.prr``). The same profile describes the left and
the right side; the contact geometry mirrors it.

Files: SIMPACK ``.prw`` (wheel) and ``.prr`` (rail) with the header keys ``units.len.f``,
``units.ang.f``, ``shift.y/z``, ``rotate``, ``bound.y/z.min/max``, ``mirror.y/z``, ``inversion``
and ``point.dist.min``, applied in SIMPACK's order; plain two-column text files ``y z`` in mm
in the convention above (options to mirror either axis).

Built-in profiles (:mod:`vtcd.contact.builtin_profiles`): ``s1002`` (EN 13715 wheel), ``60e1`` (EN 13674-1 rail, alias ``uic60``) and
``chn60`` (TB/T 2344 rail), rails inclined by 1/40 by default.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline
from scipy.optimize import brentq, minimize_scalar

from vtcd.errors import VtcdError

WHEEL = "wheel"
RAIL = "rail"
KINDS = (WHEEL, RAIL)
MIN_POINTS = 5
MAX_SPAN = 0.5  # m: a wider profile is almost certainly given in mm, not m
MIN_SPAN = 0.005  # m


# --------------------------------------------------------------------------------------------
# Profile
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Profile:
    """A wheel or rail profile ``z(y)`` in m (see the module docstring for the axes).

    ``y`` must be strictly monotone (it is stored increasing); the interpolant is a cubic
    spline through the points (``smoothing > 0``: a smoothing spline with that ``lam``).
    """

    y: np.ndarray
    z: np.ndarray
    kind: str
    name: str = ""
    smoothing: float = 0.0
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise VtcdError(f"profile kind {self.kind!r} is not valid; use 'wheel' or 'rail'")
        y, z = _validated_points(self.y, self.z, self.label)
        if self.smoothing < 0:
            raise VtcdError(f"{self.label}: smoothing = {self.smoothing} must be >= 0")
        if self.smoothing > 0:
            spline = make_smoothing_spline(y, z, lam=self.smoothing)
        else:
            spline = CubicSpline(y, z)
        y.setflags(write=False)
        z.setflags(write=False)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "meta", dict(self.meta))  # a copy (kept picklable)
        object.__setattr__(self, "_spline", spline)

    @property
    def label(self) -> str:
        """Name used in messages, e.g. ``wheel profile 's1002'``."""
        return f"{self.kind} profile {self.name!r}" if self.name else f"{self.kind} profile"

    @property
    def y_min(self) -> float:
        return float(self.y[0])

    @property
    def y_max(self) -> float:
        return float(self.y[-1])

    def __call__(self, y, nu: int = 0):
        """``z`` (or its ``nu``-th derivative) at lateral position(s) ``y`` (m)."""
        return self._spline(y, nu)

    def slope(self, y):
        """dz/dy at ``y``."""
        return self._spline(y, 1)

    def curvature(self, y):
        """Signed profile curvature (1/m), positive where the body is convex.

        Rail: material lies at larger ``z``, so convex means z'' > 0. Wheel: material lies at
        smaller ``z`` (towards the axle), so convex means z'' < 0.
        """
        d1, d2 = self._spline(y, 1), self._spline(y, 2)
        kappa = d2 / (1.0 + d1 * d1) ** 1.5
        return kappa if self.kind == RAIL else -kappa

    def with_points(self, y, z, name: str | None = None, trim_foldback: bool = False) -> Profile:
        """A profile of the same kind through new points."""
        if trim_foldback:
            y, z = longest_monotone_run(y, z)
        return Profile(y, z, self.kind, self.name if name is None else name, self.smoothing,
                       self.meta)

    def transformed(self, shift_y: float = 0.0, shift_z: float = 0.0, rotate: float = 0.0,
                    mirror_y: bool = False, mirror_z: bool = False) -> Profile:
        """Rotate by ``rotate`` (rad, (y, z) -> (y cos - z sin, y sin + z cos)), then shift,
        then mirror. Points that fold back after the rotation (near-vertical faces) are dropped.
        """
        c, s = math.cos(rotate), math.sin(rotate)
        y = c * self.y - s * self.z + shift_y
        z = s * self.y + c * self.z + shift_z
        y = -y if mirror_y else y
        z = -z if mirror_z else z
        return self.with_points(y, z, trim_foldback=rotate != 0.0)

    def inclined(self, inclination: float) -> Profile:
        """The rail tilted towards the track centre by ``inclination`` (e.g. 1/40), about the
        origin; the field side rises. Then shifted so that the top of the rail is at z = 0."""
        _require_rail(self, "inclined")
        prof = self.transformed(rotate=-math.atan(inclination))
        _, z_top = prof.top()
        return prof.transformed(shift_z=-z_top)

    def top(self) -> tuple[float, float]:
        """(y, z) of the highest point (smallest z) of a rail profile."""
        _require_rail(self, "top")
        grid = np.linspace(self.y_min, self.y_max, 2001)
        i = int(np.argmin(self(grid)))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        res = minimize_scalar(lambda t: float(self(t)), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        return float(res.x), float(res.fun)

    def gauge_point(self, height: float = 0.014, reference: str = "top") -> float:
        """Lateral position of the gauge point of a rail profile: the gauge-side (smaller y)
        point ``height`` below the top (``reference="top"``; EN 13848-1 measures the gauge
        14 mm below the running surface) or below the profile's ``z = 0`` line
        (``reference="origin"``, as for the EN 15302 reference rail A)."""
        _require_rail(self, "gauge_point")
        if reference not in ("top", "origin"):
            raise VtcdError(f"gauge reference {reference!r} is not valid; use 'top' or 'origin'")
        y_top, z_top = self.top()
        target = (z_top if reference == "top" else 0.0) + height
        if self(self.y_min) < target or self(y_top) > target:
            raise VtcdError(
                f"{self.label} does not reach {height * 1e3:g} mm below its {reference} on the "
                f"gauge side (it ends at y = {self.y_min * 1e3:.2f} mm, z = "
                f"{self(self.y_min) * 1e3:.2f} mm); give a profile that covers the gauge face"
            )
        return float(brentq(lambda t: float(self(t)) - target, self.y_min, y_top, xtol=1e-13))

    def to_text(self) -> str:
        """Two-column text (y z in mm, this module's convention), readable by `read_text`."""
        lines = [f"# {self.label}: y [mm] (towards field side)  z [mm] (downwards)"]
        lines += [f"{a * 1e3:.9f} {b * 1e3:.9f}" for a, b in zip(self.y, self.z)]
        return "\n".join(lines) + "\n"


def _require_rail(profile: Profile, what: str) -> None:
    if profile.kind != RAIL:
        raise VtcdError(f"{what}() applies to rail profiles, not to the {profile.label}")


def _validated_points(y, z, label: str) -> tuple[np.ndarray, np.ndarray]:
    y = np.array(y, dtype=float).ravel()
    z = np.array(z, dtype=float).ravel()
    if y.size != z.size:
        raise VtcdError(f"{label}: y has {y.size} points but z has {z.size}; give equal lengths")
    if y.size < MIN_POINTS:
        raise VtcdError(f"{label}: {y.size} points is too few; give at least {MIN_POINTS}")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise VtcdError(f"{label}: the points contain NaN or inf; give finite coordinates")
    if y[-1] < y[0]:
        y, z = y[::-1].copy(), z[::-1].copy()
    dy = np.diff(y)
    if np.any(dy <= 0):
        i = int(np.argmax(dy <= 0))
        raise VtcdError(
            f"{label}: y must be strictly monotone, but it reverses at y = {y[i] * 1e3:.4f} mm "
            f"(point {i + 1}); remove fold-back or duplicate points (trim_foldback=True keeps "
            "the longest monotone part)"
        )
    span = y[-1] - y[0]
    if span > MAX_SPAN:
        raise VtcdError(
            f"{label}: lateral span {span:g} m is implausible for a profile; coordinates "
            "must be in m (for mm divide by 1000)"
        )
    if span < MIN_SPAN:
        raise VtcdError(f"{label}: lateral span {span * 1e3:g} mm is too narrow; give >= 5 mm")
    return y, z


def longest_monotone_run(y, z) -> tuple[np.ndarray, np.ndarray]:
    """The longest stretch of points with strictly increasing (or decreasing) ``y``."""
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    best = (0, 0)
    for sign in (1.0, -1.0):
        ok = sign * np.diff(y) > 0
        start = 0
        for i, good in enumerate(np.append(ok, False)):
            if not good:
                if i - start > best[1] - best[0]:
                    best = (start, i)
                start = i + 1
    lo, hi = best
    return y[lo:hi + 1], z[lo:hi + 1]


# --------------------------------------------------------------------------------------------
# Readers
# --------------------------------------------------------------------------------------------

_KEY_RE = re.compile(r"^([A-Za-z_][\w.]*)\s*=\s*('([^']*)'|\"([^\"]*)\"|[^!]*)")
_SIMPACK_TYPES = {0: RAIL, 1: WHEEL}


def read_simpack(path, kind: str | None = None, *, trim_foldback: bool = False) -> Profile:
    """Read a SIMPACK ``.prw``/``.prr`` profile file into a `Profile` (m).

    The header operations are applied in SIMPACK's order: ``point.dist.min``, ``shift.y/z``,
    ``rotate`` (``units.ang.f`` per rad), ``bound.y`` (drop), ``bound.z`` (clip),
    ``mirror.y``, ``mirror.z``, ``inversion``, then lengths are divided by ``units.len.f``
    (length unit per m; missing means mm). The result is taken in this module's convention.
    ``kind`` defaults to the header ``type`` (0 rail, 1 wheel), else the file extension.
    """
    path = Path(path)
    text = path.read_text(errors="replace")
    header, opts, points = _parse_simpack(text, path)
    kind = _simpack_kind(kind, header, path)
    y, z = _apply_simpack_options(points[:, 0], points[:, 1], opts, path)
    meta = {"source": str(path), "format": "simpack", **header, **opts}
    name = path.stem
    if trim_foldback:
        y, z = longest_monotone_run(y, z)
    return Profile(y, z, kind, name, meta=meta)


def _parse_simpack(text: str, path: Path) -> tuple[dict, dict, np.ndarray]:
    header: dict[str, Any] = {}
    opts: dict[str, Any] = {}
    rows: list[list[float]] = []
    section: list[str] = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("!"):
            continue
        m = re.match(r"^([\w]+)\.(begin|end)\b", line)
        if m:
            name, edge = m.groups()
            if edge == "begin":
                section.append(name)
            elif section and section[-1] == name:
                section.pop()
            continue
        if "point" in section:
            rows.append(_data_row(line, path))
            continue
        km = _KEY_RE.match(line)
        if km:
            key = km.group(1)
            value = km.group(3) if km.group(3) is not None else km.group(4)
            value = value if value is not None else _number(km.group(2).strip())
            (header if "header" in section else opts)[key] = value
    if len(rows) == 0:
        raise VtcdError(f"{path}: no point.begin ... point.end block with data; not a SIMPACK "
                        "profile file?")
    return header, opts, np.array(rows)


def _data_row(line: str, path: Path) -> list[float]:
    parts = line.split("!")[0].replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise VtcdError(f"{path}: cannot read the point line {line!r}; expected 'y z [weight]'")
    if len(values) < 2:
        raise VtcdError(f"{path}: the point line {line!r} has fewer than 2 numbers")
    return values[:2]


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _simpack_kind(kind: str | None, header: dict, path: Path) -> str:
    from_type = _SIMPACK_TYPES.get(header.get("type"))
    from_ext = {".prw": WHEEL, ".prr": RAIL}.get(path.suffix.lower())
    found = from_type or from_ext
    if kind is None:
        if found is None:
            raise VtcdError(f"{path}: cannot tell wheel from rail; pass kind='wheel' or 'rail'")
        return found
    if kind not in KINDS:
        raise VtcdError(f"profile kind {kind!r} is not valid; use 'wheel' or 'rail'")
    if from_type is not None and from_type != kind:
        raise VtcdError(f"{path} is a {from_type} profile (header type = {header['type']}), "
                        f"but a {kind} profile was asked for")
    return kind


def _opt(opts: dict, key: str, default: float, path: Path) -> float:
    value = opts.get(key, default)
    if not isinstance(value, (int, float)):
        raise VtcdError(f"{path}: {key} = {value!r} must be a number")
    return float(value)


def _apply_simpack_options(y, z, opts: dict, path: Path) -> tuple[np.ndarray, np.ndarray]:
    y, z = np.array(y, float), np.array(z, float)
    dist_min = _opt(opts, "point.dist.min", 0.0, path)
    if dist_min > 0:
        keep = [0]
        for i in range(1, y.size):
            if abs(y[i] - y[keep[-1]]) > dist_min:
                keep.append(i)
        y, z = y[keep], z[keep]
    y = y + _opt(opts, "shift.y", 0.0, path)
    z = z + _opt(opts, "shift.z", 0.0, path)
    ang_f = _opt(opts, "units.ang.f", 1.0, path)
    if ang_f <= 0:
        raise VtcdError(f"{path}: units.ang.f = {ang_f} must be > 0 (angle unit per rad)")
    rot = _opt(opts, "rotate", 0.0, path) / ang_f
    if rot:
        c, s = math.cos(rot), math.sin(rot)
        y, z = c * y - s * z, s * y + c * z
    ylo, yhi = _opt(opts, "bound.y.min", 1.0, path), _opt(opts, "bound.y.max", 0.0, path)
    if ylo < yhi:
        keep = (y >= ylo) & (y <= yhi)
        y, z = y[keep], z[keep]
    zlo, zhi = _opt(opts, "bound.z.min", 1.0, path), _opt(opts, "bound.z.max", 0.0, path)
    if zlo < zhi:
        z = np.clip(z, zlo, zhi)
    if int(_opt(opts, "mirror.y", 0, path)) == 1:
        y = -y
    if int(_opt(opts, "mirror.z", 0, path)) == 1:
        z = -z
    if int(_opt(opts, "inversion", 0, path)) == 1:
        y, z = y[::-1], z[::-1]
    len_f = _opt(opts, "units.len.f", 1000.0, path)
    if len_f <= 0:
        raise VtcdError(f"{path}: units.len.f = {len_f} must be > 0 (length unit per m)")
    return y / len_f, z / len_f


def write_simpack(profile: Profile, path) -> None:
    """Write a profile as a SIMPACK file in mm with no header operations."""
    kind_type = 1 if profile.kind == WHEEL else 0
    lines = [
        "! SIMPACK rail-wheel profile written by vtcd",
        "  header.begin",
        "    version = 1",
        f"    type = {kind_type}                 ! 0=rail profile, 1=wheel profile",
        "  header.end",
        "  spline.begin",
        f"    comment = '{profile.name}'",
        "    units.len.f = +1.000000000000000e+03",
        "    units.ang.f = +1.000000000000000e+00",
        "    point.begin",
        *[f"{a * 1e3:.12e}\t{b * 1e3:.12e}" for a, b in zip(profile.y, profile.z)],
        "    point.end",
        "  spline.end",
    ]
    Path(path).write_text("\n".join(lines) + "\n")


def read_text(path, kind: str, *, mirror_y: bool = False, mirror_z: bool = False,
              scale: float = 1e-3, trim_foldback: bool = False) -> Profile:
    """Read a two-column text profile ``y z`` (mm by default; ``scale`` converts to m).

    Columns may be separated by blanks, commas or semicolons; lines starting with ``#``, ``!``
    or ``%`` and non-numeric header lines are skipped. The data must follow this module's
    convention (y towards the field side, z downwards); ``mirror_y`` / ``mirror_z`` flip an
    axis first (e.g. ``mirror_z=True`` for heights measured upwards).
    """
    path = Path(path)
    rows = []
    for raw in path.read_text(errors="replace").splitlines():
        line = raw.strip()
        if not line or line[0] in "#!%":
            continue
        parts = re.split(r"[\s,;]+", line)
        try:
            rows.append([float(parts[0]), float(parts[1])])
        except (ValueError, IndexError):
            if rows:
                raise VtcdError(f"{path}: cannot read the line {line!r}; expected 'y z'")
    if not rows:
        raise VtcdError(f"{path}: no 'y z' data lines found")
    data = np.array(rows) * scale
    y = -data[:, 0] if mirror_y else data[:, 0]
    z = -data[:, 1] if mirror_z else data[:, 1]
    if trim_foldback:
        y, z = longest_monotone_run(y, z)
    return Profile(y, z, kind, path.stem, meta={"source": str(path), "format": "text"})


def load_profile(spec, kind: str, **builtin_options) -> Profile:
    """A `Profile` from a built-in name (``s1002``, ``60e1``, ``uic60``, ``chn60``) or a file
    (``.prw``/``.prr``: SIMPACK, anything else: two-column text in mm)."""
    if isinstance(spec, Profile):
        return spec
    from vtcd.contact.builtin_profiles import BUILTIN, builtin_profile

    key = str(spec).strip().lower()
    if key in BUILTIN:
        return builtin_profile(key, kind=kind, **builtin_options)
    path = Path(spec)
    if not path.exists():
        raise VtcdError(f"{kind} profile {spec!r} is neither a file nor a built-in profile "
                        f"({', '.join(sorted(BUILTIN))})")
    if path.suffix.lower() in (".prw", ".prr"):
        profile = read_simpack(path, kind)
    else:
        profile = read_text(path, kind)
    if kind == WHEEL:
        _check_flange_side(profile, path)
    else:
        _check_rail_shape(profile, path)
    return profile


def _check_rail_shape(profile: Profile, path: Path, depth: float = 0.014) -> None:
    """A rail's top (smallest z) lies inside the profile with both ends below it (z downwards);
    its head, `depth` below the top, is centred on the gauge side of the top, as a rail
    upright or inclined towards the track centre is (y towards the field side)."""
    y_top, z_top = profile.top()
    ends = float(profile(profile.y_min)), float(profile(profile.y_max))
    if min(ends) - z_top < 0.001:
        raise VtcdError(f"{path}: the rail's top (smallest z, at y = {y_top * 1e3:.1f} mm) is "
                        "not above both ends of the profile; z must be the depth below the "
                        "top, positive downwards: mirror z (read_text mirror_z=True, SIMPACK "
                        "mirror.z = 1)")
    if min(ends) < z_top + depth:
        return  # the head's sides are not covered that deep
    def at_depth(t: float) -> float:
        return float(profile(t)) - z_top - depth

    centre = 0.5 * (brentq(at_depth, profile.y_min, y_top) + brentq(at_depth, y_top,
                                                                     profile.y_max))
    if y_top - centre < -0.004:  # an inclination of 1/40 puts the top 7 mm field-side of it
        raise VtcdError(f"{path}: the rail's top lies {(centre - y_top) * 1e3:.1f} mm on the "
                        "gauge side of its head centre, as for a rail inclined towards the "
                        "field side; y must grow towards the field side with the gauge face at "
                        "negative y: mirror y (read_text mirror_y=True, SIMPACK mirror.y = 1)")


def _check_flange_side(profile: Profile, path: Path) -> None:
    """A wheel's flange (its largest radius increase, z > 0) lies at negative y (towards the
    track centre): a profile whose highest point is at its field-side end is mirrored."""
    y, z = profile.y, profile.z
    i = int(np.argmax(z))
    rise = float(z[i] - min(z[0], z[-1]))
    if y[i] > 0.5 * (y[0] + y[-1]) and rise > 0.005:
        raise VtcdError(f"{path}: the wheel's flange ({rise * 1e3:.1f} mm high at y = "
                        f"{y[i] * 1e3:.1f} mm) lies on the field side; y must grow towards the "
                        "field side with the flange at negative y: mirror y (read_text "
                        "mirror_y=True, SIMPACK mirror.y = 1)")
