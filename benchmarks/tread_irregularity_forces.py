"""Wheel-rail forces on a tread-only run: the paper's vehicle at 300 km/h over TB/T 3352
irregularities (vertical and lateral, each rail its own, so the two wheels of a wheelset sit
differently over their rails), the slab track with uniform pads. Printed per side over the 8
wheels: the standard deviation and extremes of the wheel load P and lateral force Q, the
largest |wheelset lateral displacement| and Q/P, and the wall time; to compare
contact models or settings back to back on one machine.

Run (a few seconds per case):
    .venv/bin/python benchmarks/tread_irregularity_forces.py [--length 60] [--seed 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vtcd.contact.wheelrail import build_tables
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import RailIrregularity
from vtcd.irregularity import synthesize
from vtcd.params import load_set
from vtcd.vehicle import build_vehicle


def run(length: float, seed: int, speed: float, parts: str = "both"):
    vehicle, params = build_vehicle("seed-paper-vehicle"), load_set("seed-paper-slab-track")
    settings = RunSettings(speed=speed, length=length, run_in=10.0)
    probe = Simulation(vehicle, params, build_tables(), None, settings)
    irr = synthesize("tbt3352", length=probe.n_line_slabs * probe.pitch + 20.0, dx=0.1,
                     seed=seed)
    z, y = irr.rails()
    z, y = (z if parts != "lateral" else 0 * z), (y if parts != "vertical" else 0 * y)
    sim = Simulation(vehicle, params, build_tables(), RailIrregularity(irr.x0, irr.dx, z, y),
                     settings)
    t0 = time.perf_counter()
    ds = sim.run()
    return ds, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--length", type=float, default=60.0, help="recorded length (m)")
    ap.add_argument("--seed", type=int, default=3, help="irregularity seed")
    ap.add_argument("--speed", type=float, default=300.0, help="km/h")
    ap.add_argument("--parts", choices=("both", "vertical", "lateral"), default="both",
                    help="the irregularities applied (vertical: z of both rails alone)")
    args = ap.parse_args()
    ds, seconds = run(args.length, args.seed, args.speed / 3.6, args.parts)
    P = ds["wheel_rail_force_z"].values[0] / 1e3  # (wheelset, time, side), kN
    Q = ds["wheel_rail_force_y"].values[0] / 1e3
    print(f"TB/T 3352 seed {args.seed} ({args.parts}), {args.length:g} m at {args.speed:g} km/h "
          f"({seconds:.1f} s); over the 8 wheels, per side (left, right):")
    for name, v in (("P", P), ("Q", Q)):
        for side in (0, 1):
            x = v[..., side]
            print(f"  {name} {('left', 'right')[side]:5s}  std {np.nanstd(x):7.3f} kN  "
                  f"min {np.nanmin(x):8.3f}  max {np.nanmax(x):8.3f} kN")
    y = np.nanmax(np.abs(ds["wheelset_displacement_y"].values[0])) * 1e3
    qp = np.nanmax(ds["derailment_coefficient"].values[0])
    print(f"  largest |wheelset y| {y:.4f} mm, largest Q/P {qp:.4f}")


if __name__ == "__main__":
    main()
