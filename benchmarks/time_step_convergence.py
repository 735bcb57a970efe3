"""The coupled model against the time step (``vtcd.coupled.step_study``), 300 km/h, default
track and vehicle, on smooth track and on TB/T 3352 irregularities (seed 3):

* the wheel-rail force history over 2.5 m from the static state at dt = 5e-5 / 2^k: the rms of
  the successive differences and the observed orders (Zhai's method: 2 where the steps resolve
  the response);
* the force's standard deviation over --length m at dt = 5e-5 ... 3.125e-6 s, and its change
  against the finest step.

Run (about a minute): .venv/bin/python benchmarks/time_step_convergence.py [--length 20]
"""

from __future__ import annotations

import argparse
import time

from vtcd.contact.wheelrail import build_tables
from vtcd.coupled.step_study import step_convergence
from vtcd.irregularity import synthesize
from vtcd.params import load_set
from vtcd.vehicle import build_vehicle


def tbt3352(length: float):
    return synthesize("tbt3352", length=length, dx=0.1, seed=3).on_rails()


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--length", type=float, default=20.0,
                    help="length (m) of the runs whose force statistics are compared")
    args = ap.parse_args()
    vehicle, params, tables = (build_vehicle("seed-paper-vehicle"),
                               load_set("seed-paper-slab-track"), build_tables())
    for case, irr in (("smooth track", None), ("TB/T 3352 track", tbt3352(args.length + 120))):
        t0 = time.perf_counter()
        h = step_convergence(vehicle, tables, params, irr)
        print(f"{case}: force history over 2.5 m from the static state")
        print("   dt (s)     rms of P(dt) - P(dt/2) (N)   observed order")
        for k, dt in enumerate(h.dts[:-1]):
            order = f"{h.orders[k - 1]:.3f}" if k else "-"
            print(f"   {dt:.3e}  {h.rms_diff[k]:12.4f}                 {order}")
        s = step_convergence(vehicle, tables, params, irr, levels=5, length=args.length)
        print(f"{case}: force standard deviation over {args.length:g} m")
        for dt, std in zip(s.dts, s.std):
            print(f"   {dt:.3e}  {std:9.2f} N  ({100 * (std / s.std[-1] - 1):+.3f} % against "
                  f"{s.dts[-1]:.3e} s)")
        print(f"   ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
