"""One rail shifted laterally under a rigid wheelset: the vertical approach of the wheel over
that rail from the contact tables against the one-wheel geometry of the two profile curves
(`vtcd.contact.wheel_on_rail`, which neither solves the two-rail contact nor interpolates).

The wheelset (S1002 on CHN60 1:40, nominal radius 0.43 m) stands in the rigid two-point
configuration of the default tables at d; then one rail moves by u (right positive), the
wheelset staying where it is. Printed per d and side: the contact angle of the wheel's
touching point, the exact approach change per unit shift (its slope, about -s tan(angle)),
the model's (the table read at the wheel's own position, `WheelRailTables.approach`) and that
of the table read at d for both wheels together (``z + phi yc + VERT(d) - ROLL(d) yc -
GAP(d)``, the form that leaves a roll's lateral move of the contact point out), from u = +-u1;
then the approaches themselves at u = +-u2 (um). Each wheel's approach depends on its own rail
alone in both forms, so a shift of both rails under the fixed wheelset gives the same numbers.

Run (a few seconds):
    .venv/bin/python benchmarks/one_rail_shift.py
"""

from __future__ import annotations

import argparse

import numpy as np

from vtcd.contact.builtin_profiles import builtin_profile
from vtcd.contact.geometry import WheelsetGeometry
from vtcd.contact.wheel_on_rail import WheelOverRail
from vtcd.contact.wheelrail import F, build_tables

SIDES = ("left", "right")


def read_at_d(tables, side, d, z, roll):
    """The approach with the table read at d for both wheels (per point)."""
    row = tables.at(side, d)
    return np.array([z + roll * row[F["YC" + p]] + row[F["VERT"]]
                     - row[F["ROLL"]] * row[F["YC" + p]] - row[F["GAP" + p]]
                     for p in ("", "2")])


def shifted(tables, ref, side, d, u):
    """(exact, model, read at d) approaches (m) of the wheel of ``side`` with its rail moved
    by u under the wheelset fixed in the rigid configuration at d."""
    row = tables.at(1, d)
    z, roll = -row[F["VERT"]], row[F["ROLL"]]
    ds = d - u
    exact = ref.penetration(side, ds, z, roll)
    return (exact, float(np.max(tables.approach(side, ds, z, roll))),
            float(np.max(read_at_d(tables, side, ds, z, roll))))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--d", type=float, nargs="*",
                    default=[0.0, 3e-3, 6.0e-3, 6.3e-3, 6.4e-3, 6.5e-3, 7e-3, 8e-3],
                    help="relative displacements of the wheelset (m)")
    ap.add_argument("--u1", type=float, default=5e-5, help="shift for the slopes (m)")
    ap.add_argument("--u2", type=float, default=2e-4, help="larger shift (m)")
    args = ap.parse_args()
    tables = build_tables()
    ref = WheelOverRail(builtin_profile("s1002", "wheel"), builtin_profile("chn60", "rail"),
                        WheelsetGeometry(nominal_radius=0.43))
    print("the wheel's rail shifted by u under the fixed wheelset (u > 0: to the right)")
    print(f"slopes d(dz)/du from u = +-{args.u1 * 1e3:g} mm; approaches at u = "
          f"+-{args.u2 * 1e3:g} mm (um)")
    print("  d (mm) side    angle  -s tan | slope: exact   model  read at d | "
          "u=-u2: exact   model read at d | u=+u2: exact   model read at d")
    for d in args.d:
        for side in (1, 0):
            row = tables.at(side, d)
            touching = "" if row[F["GAP"]] <= row[F["GAP2"]] else "2"
            ang = row[F["ANGLE" + touching]]
            lo = shifted(tables, ref, side, d, -args.u1)
            hi = shifted(tables, ref, side, d, args.u1)
            slopes = [(b - a) / (2 * args.u1) for a, b in zip(lo, hi)]
            far = [shifted(tables, ref, side, d, u) for u in (-args.u2, args.u2)]
            rise = -(-1, 1)[side] * np.tan(ang)
            print(f"  {d * 1e3:6.2f} {SIDES[side]:5s}  {ang:6.3f}  {rise:6.3f}"
                  f" | {slopes[0]:12.4f} {slopes[1]:7.4f} {slopes[2]:10.4f}"
                  f" | {far[0][0] * 1e6:11.2f} {far[0][1] * 1e6:7.2f} {far[0][2] * 1e6:9.2f}"
                  f" | {far[1][0] * 1e6:11.2f} {far[1][1] * 1e6:7.2f} {far[1][2] * 1e6:9.2f}")


if __name__ == "__main__":
    main()
