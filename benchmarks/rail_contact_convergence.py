"""Wheel-rail force against the rail mesh: rail elements per bay (pad spacing) 1, 2, 4, 8.

For each case (smooth uniform track; TB/T 3352 irregularities with uniform pads), rail beam
(Timoshenko, Euler-Bernoulli) and mesh, the paper's vehicle runs at 300 km/h; printed: the
time step used (the default 5e-5 s or just under the mesh's stability limit), the vertical
wheel-rail force's standard deviation and peak over the 8 wheels, and the amplitude of its
spectrum at the pad-passing frequency V / spacing and its harmonics. A mesh artefact shows as
a line at the element-passing frequency (n_per_bay x pad passing) that changes with the mesh;
a converged model gives the same numbers from 2 to 8 elements per bay.

Run: .venv/bin/python benchmarks/rail_contact_convergence.py [--length 40] [--meshes 1 2 4 8]
"""

from __future__ import annotations

import argparse

from vtcd.contact.wheelrail import build_tables
from vtcd.coupled.mesh_study import HARMONICS, run_mesh
from vtcd.coupled.system import RailIrregularity
from vtcd.params import load_set
from vtcd.vehicle import build_vehicle

SPEED = 300 / 3.6
# Euler elements stiffen fast with the mesh: 8 per bay needs dt ~ 1.7e-6 s
EULER_MAX_PER_BAY = 4


def irregularity(case: str, length: float):
    if case == "smooth":
        return None
    from vtcd.irregularity import synthesize

    irr = synthesize("tbt3352", length=length, dx=0.1, seed=3)
    z, y = irr.rails()
    return RailIrregularity(irr.x0, irr.dx, z, y)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--length", type=float, default=40.0, help="recorded length (m)")
    ap.add_argument("--run-in", type=float, default=20.0)
    ap.add_argument("--meshes", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--beams", nargs="+", default=["timoshenko", "euler"])
    ap.add_argument("--cases", nargs="+", default=["smooth", "tbt3352"])
    args = ap.parse_args()
    vehicle, tables = build_vehicle("seed-paper-vehicle"), build_tables()
    base = load_set("seed-paper-slab-track")
    spacing = float(base["pad.spacing"])
    print(f"300 km/h, {args.length:g} m recorded after {args.run_in:g} m; pad passing "
          f"{SPEED / spacing:.1f} Hz; P over the 8 wheels (std: mean of the wheels')")
    print(f"{'case':>8} {'beam':>10} {'/bay':>4} {'dt s':>8} {'P std kN':>9} {'P min kN':>9} "
          f"{'P max kN':>9}  line amplitude kN at k x pad passing (k = 1, 2, 4, 8)   wall s")
    for case in args.cases:
        irr = irregularity(case, args.length + args.run_in + 120.0)
        for beam in args.beams:
            params = base.with_values({"rail.beam": beam})
            for n in args.meshes:
                if beam == "euler" and n > EULER_MAX_PER_BAY:
                    continue
                r = run_mesh(vehicle, tables, params, irr, n, args.length, args.run_in, SPEED)
                lines = "  ".join(f"{r.lines.get(k, float('nan')) / 1e3:6.3f}" for k in HARMONICS)
                print(f"{case:>8} {beam:>10} {n:4d} {r.dt:8.2e} {r.std / 1e3:9.3f} "
                      f"{r.low / 1e3:9.2f} {r.peak / 1e3:9.2f}  {lines}   {r.wall:6.1f}",
                      flush=True)


if __name__ == "__main__":
    main()
