"""Wheel-rail contact as the coupled simulation uses it: per-side lookup tables in the track
frame of the dynamics (x forward, y right, z down) and the contact force law.

For each side the table is indexed by the wheel's lateral displacement relative to its rail,
d = y_wheelset - y_rail (m, right positive), at nodes D (m, increasing; refined around the
contact jumps), and holds the wheelset's rigid-contact roll ROLL (rad, right side down) and
centre rise VERT (m), the wheel's own lateral position over its rail Q = D - RQ ROLL (m,
increasing; RQ the nominal radius, m, the same at every node: a roll phi moves the wheel's
contact points by about -RQ phi laterally), and for each of two contact points (the primary,
where the wheel touches the rail in the rigid configuration, and a secondary one within the
two-point tolerance, e.g. tread and flange; the secondary's fields end in "2"):

    ANGLE, RADIUS  contact angle (rad, towards the flange positive) and rolling radius (m),
    YC             lateral position of the contact from the wheelset centre (m, signed),
    GH             Hertz constant G with approach = G N^(2/3) (m N^-2/3),
    A1, B1         semi-axes per N^(1/3) (a along x),
    C11..C33       Kalker's coefficients at the patch's a/b,
    COS, SIN       cosine and sine of the contact angle (tabulated, not recomputed per step),
    RY, RZ         the contact point on the rail head in rail-profile coordinates: lateral (m,
                   towards the field side) and depth below the rail top (m),
    EY, HC         lever arms of the contact point about the rail's shear centre (m): lateral
                   offset in the dynamics frame (y right) and height above the shear centre;
                   zero (loads on the rail's centre line) until `with_rail_section` sets them,
    GAP            vertical gap (m) of the point in the rigid configuration: 0 for the
                   primary; NO_POINT where there is no second point (its other fields then
                   repeat the nearest node's second point, so that interpolation stays inside
                   one point's geometry where the point can touch),
    ARM            the vertical approach per unit wheelset roll at the point, the roll taken
                   about the rigid configuration at the same Q: YC - s tan(ANGLE) (RADIUS - RQ)
                   (s = -1 left, +1 right: the point's lateral move -RADIUS phi, of which Q
                   holds -RQ phi, seen vertically through the contact slope).

The elastic approach of a wheel at a contact point is its vertical displacement there beyond
the rigid-contact configuration that puts this wheel at the same lateral position over its own
rail (the usual "contact table + elastic normal" treatment, as in Zhai's coupling model, with
the table read per wheel), less the point's gap. With every field read where Q equals the
wheel's own position q:

    q  = d - RQ * phi_w,
    dz = z_w + VERT(q) - GAP(q) + ARM(q) * (phi_w - ROLL(q)) - z_rail - z_irregularity,
    N  = (max(dz cos(angle), 0) / GH) ** 1.5      (Hertz, lift-off without tension).

Each wheel's approach thus depends on that wheel's position over its own rail alone: a lateral
shift u of one rail changes it by about tan(angle) u, as one wheel on one rail does. Where the
wheelset is at its rigid-contact roll for d (phi_w = ROLL(d)), q reads the table at d and the
formula is ``z_w + phi_w yc + VERT(d) - ROLL(d) yc - GAP(d)``, that of a table read at d for
both wheels together; that form alone misses a roll's lateral move of the contact point, which
on the flange flank (tan(angle) RADIUS about 1.2 m against yc = 0.75 m) makes a shift of one
rail change that wheel's approach about 6 times too much (benchmarks/one_rail_shift.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vtcd.contact.creep import kalker_coefficients
from vtcd.contact.geometry import SIDE_FIELDS, WheelsetGeometry, contact_table
from vtcd.contact.normal import hertz_patch
from vtcd.contact.profiles import load_profile
from vtcd.contact.builtin_profiles import builtin_profile
from vtcd.errors import VtcdError
from vtcd.params.materials import STEEL_POISSON_RATIO, STEEL_SHEAR_MODULUS

POINT_FIELDS = ("ANGLE", "RADIUS", "YC", "GH", "A1", "B1", "C11", "C22", "C23", "C33", "COS",
                "SIN", "RY", "RZ", "EY", "HC", "GAP", "ARM")
FIELDS = (("ROLL", "VERT", "D", "Q", "RQ") + POINT_FIELDS
          + tuple(name + "2" for name in POINT_FIELDS))
F = {name: i for i, name in enumerate(FIELDS)}
# named columns for the compiled kernel (numba freezes module-level integers as constants);
# the second point's column is the first's + T_NP
(T_ROLL, T_VERT, T_D, T_Q, T_RQ, T_ANGLE, T_RADIUS, T_YC, T_GH, T_A1, T_B1, T_C11, T_C22,
 T_C23, T_C33, T_COS, T_SIN, T_RY, T_RZ, T_EY, T_HC, T_GAP, T_ARM) = range(5 + len(POINT_FIELDS))
T_NP = len(POINT_FIELDS)
NO_POINT = 1.0  # m: the gap of an absent second point (never closed)
TWO_POINT_TOL = 1e-3  # m: a second point is tabulated while its gap is below this


@dataclass(frozen=True)
class ContactMaterial:
    shear_modulus: float = STEEL_SHEAR_MODULUS   # Pa (vtcd.params.materials)
    poisson_ratio: float = STEEL_POISSON_RATIO
    friction: float = 0.3

    def __post_init__(self):
        if not 1e10 <= self.shear_modulus <= 2e11:
            raise VtcdError(f"contact shear modulus {self.shear_modulus:g} Pa is outside "
                            "[1e10, 2e11] Pa")
        if not 0.0 <= self.poisson_ratio <= 0.5:
            raise VtcdError(f"contact Poisson's ratio {self.poisson_ratio:g} is outside [0, 0.5]")
        if not 0.0 < self.friction <= 1.0:
            raise VtcdError(f"friction coefficient {self.friction:g} is outside (0, 1]")


@dataclass(frozen=True)
class WheelRailTables:
    d0: float            # first relative lateral displacement of the nodes (m)
    dd: float            # step of the uniform grid the nodes start from (m)
    data: np.ndarray     # (2 sides, len(FIELDS), n); row D holds the nodes
    material: ContactMaterial
    nominal_radius: float
    names: tuple[str, str]

    @property
    def nodes(self) -> np.ndarray:
        """The relative displacements d (m) of the table's nodes, increasing."""
        return self.data[0, F["D"]]

    @property
    def own_radius(self) -> float:
        """RQ (m): the radius of the own-position abscissa Q = D - RQ ROLL."""
        return float(self.data[0, F["RQ"], 0])

    def at(self, side: int, d):
        """Table values of one side at relative displacement(s) d (linear between the nodes,
        clamped at the ends; NaN reads the first node): the rigid configuration at d."""
        return self._between(side, self.nodes, d)

    def over_rail(self, side: int, d, roll):
        """Table values of one side for its wheel at relative displacement(s) d on a wheelset
        at roll ``roll`` (rad): read where the wheel's own position over its rail,
        q = d - RQ roll, equals Q (the same as `at` where roll = ROLL(d))."""
        q = np.asarray(d, dtype=float) - self.own_radius * np.asarray(roll, dtype=float)
        return self._between(side, self.data[0, F["Q"]], q)

    def approach(self, side: int, d, z, roll) -> np.ndarray:
        """The vertical approach dz (m) of the wheel of one side into a rigid rail at its two
        points (2, ...), for the relative displacement d (m), the wheelset's height z (m, down,
        from the centred rigid contact) and roll (rad): the module docstring's formula
        without the rail's motion."""
        row = self.over_rail(side, d, roll)
        return np.stack([z + row[F["VERT"]] - row[F["GAP" + p]]
                         + row[F["ARM" + p]] * (roll - row[F["ROLL"]]) for p in ("", "2")])

    def _between(self, side, nodes, x):
        x = np.nan_to_num(np.asarray(x, dtype=float), nan=nodes[0])
        k = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, nodes.size - 2)
        w = np.clip((x - nodes[k]) / (nodes[k + 1] - nodes[k]), 0.0, 1.0)
        return self.data[side][:, k] * (1 - w) + self.data[side][:, k + 1] * w

    def with_rail_section(self, shear_centre_depth: float, inclination: float):
        """The tables with the lever arms EY, HC of the contact point about the rail's shear
        centre, which lies ``shear_centre_depth`` (m) below the crown on the rail's axis, the
        axis tilted by ``inclination`` (rad) towards the track centre as the built-in profiles
        are (the rail-profile origin is the crown on the axis; the crown's rise from the tilt,
        below 0.1 mm, is neglected). The moment of a contact force (f_y, f_z) about the shear
        centre is then EY f_z + HC f_y (about +x, dynamics frame)."""
        if not 0.02 <= shear_centre_depth <= 0.4:
            raise VtcdError(f"shear-centre depth {shear_centre_depth!r} m below the rail top is "
                            "outside [0.02, 0.4] m (rail height minus shear-centre height)")
        data = self.data.copy()
        y_sc = shear_centre_depth * math.sin(inclination)  # rail-profile y of the shear centre
        z_sc = shear_centre_depth * math.cos(inclination)
        for side, field_side in enumerate((-1.0, 1.0)):  # left rail's field side at -y
            for p in ("", "2"):
                data[side, F["EY" + p]] = field_side * (data[side, F["RY" + p]] - y_sc)
                data[side, F["HC" + p]] = z_sc - data[side, F["RZ" + p]]
        return replace(self, data=np.ascontiguousarray(data))


def _profile(spec, kind):
    try:
        return builtin_profile(spec, kind)
    except VtcdError:
        return load_profile(spec, kind)


def build_tables(wheel="s1002", rail="chn60", nominal_radius=0.43, material=ContactMaterial(),
                 half_range=0.012, step=0.00025, gauge=1.435, refine_to=1e-6) -> WheelRailTables:
    """Tabulate the per-side contact data once (built-in profile names or profile files).

    The shifts start on a uniform grid of ``step`` (m) over +-``half_range``; with
    ``refine_to`` (m) every interval across which either wheel's contact angle changes by more
    than ANGLE_TOL is bisected until it is shorter than ``refine_to``: the contact running up
    the flange root is resolved, and a jump between tread and flange, where the table holds
    both points (TWO_POINT_ANGLE), lies within ``refine_to`` of where the geometry puts it,
    whatever the grid (``refine_to=None``: the uniform grid alone)."""
    if refine_to is not None and not 1e-8 <= refine_to <= step:
        raise VtcdError(f"refine_to = {refine_to!r} m must lie in [1e-8, step = {step:g}] m "
                        "(or be None for a uniform table)")
    n = int(round(2 * half_range / step)) + 1
    geo = WheelsetGeometry(gauge=gauge, nominal_radius=nominal_radius)
    profiles = (_profile(wheel, "wheel"), _profile(rail, "rail"))

    def tabulate(shifts):
        return contact_table(*profiles, shifts, geo, two_point_tol=TWO_POINT_TOL)

    shifts = np.linspace(-half_range, half_range, n)  # geometry frame: positive to the left
    table = tabulate(shifts)
    if refine_to is not None:
        table = _refined(table, tabulate, refine_to)
    data = _table_data(table, material, wheel, rail, nominal_radius)
    return WheelRailTables(float(data[0, F["D"], 0]), 2 * half_range / (n - 1), data, material,
                           nominal_radius, (str(wheel), str(rail)))


# A larger change of the contact angle between nodes is refined: the contact running up the
# flange root or jumping between tread and flange. The near-conformal jump of S1002 on a 1:40
# rail near the centre (0.03 to 0.06 rad, the contact point moving 11 mm across the tread) is
# one wide patch whose centre moves across the tread; it stays spread over one table step.
ANGLE_TOL = 0.05  # rad
# A second point is a separate contact (its own Hertz patch) when its contact angle differs
# from the first's by more than this; closer, the two belong to one near-conformal patch.
TWO_POINT_ANGLE = 0.1  # rad


# Between nodes the table is linear; an interval is bisected while the geometry at its
# midpoint departs from that line by more than these (the rigid-contact rise and a point's
# gap in m, against Hertz approaches of 50-200 um; the contact angle in rad).
VERTICAL_TOL = 1e-6  # m
ANGLE_ERROR_TOL = 0.01  # rad


def _second_present(table) -> np.ndarray:
    """(2, n): a second point distinct from the first (see TWO_POINT_ANGLE) is tabulated."""
    sec = table.secondary
    return np.isfinite(sec["gap"]) & (
        np.abs(sec["contact_angle"] - table.contact_angle) > TWO_POINT_ANGLE)


def _jumps(table) -> np.ndarray:
    """Left nodes of the intervals where either wheel's contact angle jumps or turns fast,
    or where its second point appears or vanishes."""
    da = np.abs(np.diff(table.contact_angle, axis=1)).max(axis=0)
    two = _second_present(table)
    return np.flatnonzero((da > ANGLE_TOL) | np.any(two[:, 1:] != two[:, :-1], axis=0))


def _conformal_jumps(table) -> np.ndarray:
    """(n - 1,) intervals across which either wheel's contact point moves more than 2 mm on
    the wheel while its angle changes less than ANGLE_TOL: the near-conformal jump, kept
    spread over its interval (see ANGLE_TOL)."""
    da = np.abs(np.diff(table.contact_angle, axis=1))
    dy = np.abs(np.diff(table.wheel_contact_y, axis=1))
    return np.any((dy > 2e-3) & (da <= ANGLE_TOL), axis=0)


def _midpoint_error(table, mid, k) -> np.ndarray:
    """Whether the geometry at the midpoints ``mid`` of intervals k departs from the table's
    linear interpolation by more than the tolerances (per interval)."""
    def lin(arr):
        return 0.5 * (arr[..., k] + arr[..., k + 1])

    half = 0.5 * table.geometry.gauge
    bad = np.abs(mid.vertical - lin(table.vertical)) > VERTICAL_TOL
    bad |= np.abs(mid.roll - lin(table.roll)) * half > VERTICAL_TOL
    bad |= np.any(np.abs(mid.contact_angle - lin(table.contact_angle)) > ANGLE_ERROR_TOL, 0)
    gap, gap_lin = mid.secondary["gap"], lin(table.secondary["gap"])
    both = np.isfinite(gap) & np.isfinite(gap_lin)
    bad |= np.any(both & (np.abs(np.where(both, gap - gap_lin, 0.0)) > VERTICAL_TOL), 0)
    return bad


def _refined(table, tabulate, refine_to):
    """Bisect the intervals of ``table`` (see `build_tables`) until they are shorter than
    ``refine_to`` where the contact jumps (`_jumps`), and elsewhere until their midpoints lie on
    the table's lines (`_midpoint_error`); the new rows come from ``tabulate(shifts)``."""
    check = np.ones(table.lateral_shift.size - 1, bool)  # intervals whose midpoint to test
    for _ in range(64):
        y = table.lateral_shift
        long = np.diff(y) > refine_to
        jump = np.zeros_like(long)
        jump[_jumps(table)] = True
        k = np.flatnonzero(long & (jump | (check & ~_conformal_jumps(table))))
        if k.size == 0:
            return table
        mid = tabulate(0.5 * (y[k] + y[k + 1]))
        split = jump[k] | _midpoint_error(table, mid, k)
        if not np.any(split):
            return table
        # split the intervals that were off at their midpoints; test their halves next
        k = k[split]
        halves = np.zeros(y.size - 1 + k.size, bool)
        pos = k + np.arange(k.size)  # left half of interval k in the merged table
        halves[pos] = True
        halves[pos + 1] = True
        table = _merged(table, _subset(mid, split))
        check = halves
    raise VtcdError("the contact-table refinement did not settle; check the profiles")


def _subset(table, keep):
    """The rows ``keep`` (booleans over the shifts) of a contact table."""
    fields = {name: getattr(table, name)[keep] for name in ("lateral_shift", "roll", "vertical")}
    for name in SIDE_FIELDS:
        fields[name] = getattr(table, name)[:, keep]
    secondary = {k: v[:, keep] for k, v in table.secondary.items()}
    return replace(table, secondary=secondary, _heights=None, **fields)


def _merged(a, b):
    """Two contact tables of the same geometry as one, the shifts in increasing order."""
    y = np.concatenate([a.lateral_shift, b.lateral_shift])
    order = np.argsort(y)
    fields = {}
    for name in ("roll", "vertical"):
        fields[name] = np.concatenate([getattr(a, name), getattr(b, name)])[order]
    for name in SIDE_FIELDS:
        fields[name] = np.concatenate([getattr(a, name), getattr(b, name)], axis=1)[:, order]
    secondary = {k: np.concatenate([a.secondary[k], b.secondary[k]], axis=1)[:, order]
                 for k in a.secondary}
    return replace(a, lateral_shift=y[order], secondary=secondary, _heights=None, **fields)


def _table_data(table, material, wheel, rail, own_radius) -> np.ndarray:
    """The kernel's (2 sides, len(FIELDS), n) array from a geometry table; ``own_radius`` (m)
    is RQ of the own-position abscissa Q."""
    shifts = table.lateral_shift
    # dynamics frame: d (right positive) = -shift; reverse so that d increases
    rev = slice(None, None, -1)
    data = np.zeros((2, len(FIELDS), shifts.size))
    for side in (0, 1):
        primary = {name: getattr(table, name)[side][rev] for name in SIDE_FIELDS}
        primary["gap"] = np.zeros(shifts.size)
        A, B = primary["curvature_long"], primary["curvature_lat"]
        if np.any(~(A > 0)) or np.any(~(B > 0)):
            bad = float(shifts[rev][np.argmax(~((A > 0) & (B > 0)))])
            raise VtcdError(f"non-Hertzian (conformal) contact at a lateral shift of {bad:g} m "
                            f"for {wheel} on {rail}; reduce the table range or use other profiles")
        second = {name: arr[side][rev] for name, arr in table.secondary.items()}
        distinct = np.abs(second["contact_angle"] - primary["contact_angle"]) > TWO_POINT_ANGLE
        hertz = (second["curvature_long"] > 0) & (second["curvature_lat"] > 0)
        second["gap"] = np.where(distinct & hertz, np.maximum(second["gap"], 0.0), np.nan)
        for suffix, slot in zip(("", "2"), _slots(primary, second, -shifts[rev])):
            for name, arr in _slot_rows(slot, side, material).items():
                data[side, F[name + suffix]] = arr
        data[side, F["ROLL"]] = table.roll[rev]
        data[side, F["VERT"]] = table.vertical[rev]
        data[side, F["D"]] = -shifts[rev]
        data[side, F["RQ"]] = own_radius
        data[side, F["Q"]] = _own_position(data[side, F["D"]], data[side, F["ROLL"]],
                                           own_radius, wheel, rail)
        for p in ("", "2"):
            data[side, F["ARM" + p]] = data[side, F["YC" + p]] - (-1.0, 1.0)[side] * (
                data[side, F["SIN" + p]] / data[side, F["COS" + p]]
                * (data[side, F["RADIUS" + p]] - own_radius))
    return np.ascontiguousarray(data)


def _own_position(d, roll, radius, wheel, rail) -> np.ndarray:
    """Q = d - radius roll at the nodes, which must increase with d (the rigid-contact roll
    falls as the wheelset moves right, for coned or worn treads alike)."""
    q = d - radius * roll
    if np.any(np.diff(q) <= 0):
        bad = float(d[1:][np.argmax(np.diff(q) <= 0)])
        raise VtcdError(f"the wheel's own lateral position d - r roll does not increase with d "
                        f"near d = {bad:g} m for {wheel} on {rail} (the rigid-contact roll "
                        "rises faster than 1/r there); use other profiles or a smaller range")
    return q


def _slots(primary, second, d):
    """The contact points per node in two slots that each follow one point along d: where
    there are two, the one nearer the field side on the wheel (the tread) is slot 0; a single
    point joins the slot whose last point, walking out from d = 0, lay nearest on the wheel
    (slot 0 until a second point has appeared). An empty slot has a NaN gap."""
    n = d.size
    slots = [{k: np.full(n, np.nan) for k in primary} for _ in range(2)]
    two = np.isfinite(second["gap"])
    centre = int(np.argmin(np.abs(d)))
    for order in (range(centre, n), range(centre, -1, -1)):
        last = [None, None]
        for i in order:
            pts = [primary, second] if two[i] else [primary]
            if two[i]:
                pts.sort(key=lambda p: -p["wheel_contact_y"][i])
                where = [0, 1]
            elif last[1] is None:
                where = [0]
            else:
                y = primary["wheel_contact_y"][i]
                where = [int(abs(y - last[1]) < abs(y - last[0]))]
            for p, j in zip(pts, where):
                for k in primary:
                    slots[j][k][i] = p[k][i]
                last[j] = p["wheel_contact_y"][i]
    return slots


def _slot_rows(slot, side, material):
    """POINT_FIELDS of one slot: where it is empty the gap is NO_POINT and the other fields
    repeat the nearest node that has a point in the slot (a harmless far copy if none has)."""
    ok = np.isfinite(slot["gap"])
    if not np.any(ok):
        return _absent(slot, side, material)
    rows = _point_rows(_nearest_fill(slot, ok), side, material)
    rows["GAP"] = np.where(ok, slot["gap"], NO_POINT)
    return rows


def _point_rows(pt, side, material):
    """POINT_FIELDS of one contact point per node from its geometry (None if non-Hertzian)."""
    A, B = pt["curvature_long"], pt["curvature_lat"]
    if np.any(~(A > 0)) or np.any(~(B > 0)):
        return None
    unit = hertz_patch(1.0, A, B, material.shear_modulus, material.poisson_ratio)
    # Kalker's table ends at a/b = 10 (very narrow flange patches): clamp to its range
    c11, c22, c23, c33 = kalker_coefficients(np.clip(unit.a / unit.b, 0.1, 10.0),
                                             material.poisson_ratio)
    ang = pt["contact_angle"]
    sign = -1.0 if side == 0 else 1.0  # left contact at negative y
    return {"ANGLE": ang, "RADIUS": pt["rolling_radius"], "YC": sign * pt["track_contact_y"],
            "GH": unit.approach, "A1": unit.a, "B1": unit.b, "C11": c11, "C22": c22,
            "C23": c23, "C33": c33, "COS": np.cos(ang), "SIN": np.sin(ang),
            "RY": pt["rail_contact_y"], "RZ": -pt["track_contact_z"],
            "EY": np.zeros_like(ang), "HC": np.zeros_like(ang), "GAP": pt["gap"]}


def _absent(pt, side, material):
    """Rows of a second point that no node has: a far copy of a harmless geometry."""
    n = pt["gap"].size
    dummy = {name: np.full(n, value) for name, value in (
        ("contact_angle", 0.0), ("rolling_radius", 0.43), ("track_contact_y", 0.75),
        ("curvature_long", 1.0), ("curvature_lat", 1.0), ("rail_contact_y", 0.0),
        ("track_contact_z", 0.0), ("gap", NO_POINT))}
    return _point_rows(dummy, side, material)


def _nearest_fill(pt, ok):
    """Every field of pt with the entries where not ok taken from the nearest ok node."""
    idx = np.flatnonzero(ok)
    pos = np.arange(ok.size)
    k = np.clip(np.searchsorted(idx, pos), 0, idx.size - 1)
    left = idx[np.maximum(k - 1, 0)]
    right = idx[k]
    near = np.where(np.abs(pos - left) <= np.abs(right - pos), left, right)
    return {name: np.asarray(arr)[near] for name, arr in pt.items()}
