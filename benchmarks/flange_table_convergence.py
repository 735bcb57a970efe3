"""Flange contact against the contact table's resolution and the time step: a 10 mm lateral
alignment step of both rails over 0.5 m at 300 km/h throws the leading wheelset onto its
throat and flange (``vtcd.coupled.flange_check.flange_step_run``); the peak wheel loads P and
lateral forces Y of that wheelset, the largest contact angle of a loaded point, and the
largest wheelset and rail lateral displacements and rail roll.

--tables: uniform tables of several steps and the refined table (uniform 0.25 mm, bisected
around the contact jumps down to ``refine_to``), at --dt.
--dt-study: the default table at dt = 5e-5 ... 6.25e-6 s, each against the finest, the peaks
read at every step of each run and at the instants of the coarsest (the flange transient is
shorter than 5e-5 s: read every 5e-5 s, the same dynamics peak 2.5 % lower).
--roll-root: the rail's roll inside an element under a flange contact, phi = gt N(phi) m_n:
the plain fixed-point passes against the root the contact uses.

Run (about a minute for --dt-study, four for --tables):
    .venv/bin/python benchmarks/flange_table_convergence.py --dt-study --roll-root
"""

from __future__ import annotations

import argparse

import numpy as np

from vtcd.contact.wheelrail import T_NP, build_tables
from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.flange_check import flange_step_run, flanging_state
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import hertz_in_series
from vtcd.params import load_set
from vtcd.vehicle import build_vehicle

HEAD = ("P left/right (kN)    Y left/right (kN)   angle   wheel y  rail y  rail roll   s\n"
        "                                           (rad)    (mm)     (mm)   (mrad)")


def row(r) -> str:
    return (f"{r.P[0]:7.1f} {r.P[1]:7.1f}    {r.Y[0]:7.1f} {r.Y[1]:7.1f}    {r.angle:6.3f}  "
            f"{r.wheel_y:6.2f}  {r.rail_y:6.3f}  {r.rail_roll:6.2f}  {r.seconds:5.1f}")


def table_study(vehicle, params, steps, refine, dt):
    print(f"dt = {dt:g} s; peaks on the leading wheelset")
    print(f"table                          nodes   {HEAD}")
    cases = [(f"uniform {s * 1e3:.3f} mm", dict(step=s, refine_to=None)) for s in steps]
    cases += [(f"refined to {r * 1e6:.1f} um", dict(refine_to=r)) for r in refine]
    for label, kw in cases:
        tables = build_tables(**kw)
        r = flange_step_run(vehicle, params, tables, dt=dt)
        print(f"{label:28s} {tables.data.shape[2]:7d}   {row(r)}")


def dt_study(vehicle, params, dts):
    """Each step's peaks read at its every step, and at the coarsest step's instants: the
    second is the time-step error of the dynamics, the first adds what a coarser sampling of
    the short flange transient misses."""
    tables = build_tables()
    for label, sample_dt in (("read at every step of each run", None),
                             (f"read every {dts[0]:g} s in each run", dts[0])):
        print(f"default table; peaks on the leading wheelset, {label}")
        print(f"dt (s)       {HEAD}")
        runs = [flange_step_run(vehicle, params, tables, dt=dt, sample_dt=sample_dt)
                for dt in dts]
        for r in runs:
            print(f"{r.dt:9.3g}    {row(r)}")
        ref = runs[-1]
        print(f"against dt = {ref.dt:g} s (max over both wheels of |peak / peak_ref - 1|):")
        for r in runs[:-1]:
            dp = np.max(np.abs(r.P / ref.P - 1)) * 100
            dy = np.max(np.abs(r.Y / ref.Y - 1)) * 100
            print(f"{r.dt:9.3g}    P {dp:5.2f} %   Y {dy:5.2f} %")


def roll_root(vehicle, params, d=6.4e-3, approach=3e-4, s=0.25, passes=6):
    """A wheel on its right flange at d, a quarter of an element from a rail node (the rail
    undeformed): N and the roll phi inside the element from plain fixed-point passes
    phi <- gt N(phi) m_n(phi), and the root by bisection of r(phi) = phi - gt N m_n."""
    sim = Simulation(vehicle, params, build_tables(), None, RunSettings(length=5.0, run_in=1.0))
    sysm, tb = sim.system, sim.system.tables
    x = float(sim.track.layout.rail_x[40] + s * sysm.track.rail_h)
    _, _, g, _, _ = sysm.rail_interp(x)
    _, _, gt = sysm.rail_roll_interp(x)
    g, gt = g[1], gt[1]
    X, _ = flanging_state(sim, d, approach=approach)
    iy, iz, iroll = sysm.ws_dofs[0, :3]
    yw, zw, rw = X[iy, 0], X[iz, 0], X[iroll, 0]
    o = T_NP
    arms = tb.at(1, yw)
    ey, hc = arms[TF["EY"] + o], arms[TF["HC"] + o]

    def normal(phi):
        r = tb.over_rail(1, yw - hc * phi, rw)
        ca, sa = r[TF["COS"] + o], r[TF["SIN"] + o]
        dz = tb.approach(1, yw - hc * phi, zw, rw)[1] - ey * phi
        n = float(hertz_in_series(np.array([max(dz * ca, 0.0)]), r[TF["GH"] + o], g * ca * ca)[0])
        return n, ey * ca + hc * sa

    print(f"right wheel on its flange at d = {d * 1e3:.1f} mm, {s:.2f} of an element from a "
          f"node: gt = {gt:.3e} rad/(N m)")
    phi = 0.0
    for k in range(passes):
        n, m_n = normal(phi)
        print(f"  fixed-point pass {k + 1}: phi = {phi * 1e3:8.4f} mrad  N = {n / 1e3:7.2f} kN")
        phi = gt * n * m_n
    lo, hi = 0.0, gt * normal(0.0)[0] * normal(0.0)[1]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        n, m_n = normal(mid)
        lo, hi = (mid, hi) if mid - gt * n * m_n < 0 else (lo, mid)
    n, m_n = normal(lo)
    gh, sin = tb.at(1, yw)[TF["GH"] + o], tb.at(1, yw)[TF["SIN"] + o]
    factor = gt * 1.5 * normal(0.0)[0] ** (1 / 3) / gh * (hc * sin) ** 2
    print(f"  root: phi = {lo * 1e3:.4f} mrad, N = {n / 1e3:.2f} kN; the passes' contraction "
          f"factor at phi = 0, gt k_n (hc sin)^2 = {factor:.1f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tables", action="store_true", help="the table-step study")
    ap.add_argument("--steps", type=float, nargs="*", default=[2.5e-4, 1e-4, 5e-5, 2e-5, 1e-5],
                    help="uniform table steps (m)")
    ap.add_argument("--refine", type=float, nargs="*", default=[1e-5, 1e-6],
                    help="refined tables: smallest step around jumps (m)")
    ap.add_argument("--dt", type=float, default=5e-5, help="time step of the table study (s)")
    ap.add_argument("--dt-study", action="store_true", help="the time-step study")
    ap.add_argument("--dts", type=float, nargs="*", default=[5e-5, 2.5e-5, 1.25e-5, 6.25e-6],
                    help="time steps of the dt study (s), the last the reference")
    ap.add_argument("--roll-root", action="store_true",
                    help="fixed-point passes against the root of the roll inside an element")
    args = ap.parse_args()
    vehicle, params = build_vehicle("seed-paper-vehicle"), load_set("seed-paper-slab-track")
    if not (args.tables or args.dt_study or args.roll_root):
        args.tables = True
    if args.roll_root:
        roll_root(vehicle, params)
    if args.dt_study:
        dt_study(vehicle, params, args.dts)
    if args.tables:
        table_study(vehicle, params, args.steps, args.refine, args.dt)


if __name__ == "__main__":
    main()
