"""Convergence study of the cyclic window length (the paper's cyclic calculation method).

Runs the paper's case (TB/T 3352 irregularities, pads normal with CV 0.2, 300 km/h) over the
same line with windows of several slab counts and with the full line in memory, and prints
the wheel-rail force RMS and peak and the rail displacement under the wheels against the
full-line model. Run: .venv/bin/python benchmarks/window_convergence.py [--length 200]
"""

from __future__ import annotations

import argparse

import numpy as np

from vtcd.pipeline import build


def metrics(ds):
    P = ds["wheel_rail_force_z"].values[0]
    z = ds["rail_displacement_z"].values[0]
    return {"P_rms": np.sqrt(((P - P.mean(0)) ** 2).mean(0)), "P_max": P.max(0),
            "z_max": z.max(0), "z_rms": np.sqrt(((z - z.mean(0)) ** 2).mean(0))}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--length", type=float, default=200.0)
    ap.add_argument("--windows", type=int, nargs="+", default=[8, 9, 10, 12, 16])
    args = ap.parse_args()
    base = [f"line.length={args.length}"]
    n_ref = max(args.windows)
    ref_prep = build(None, base + ['line.window="full"', f"line.window_slabs={n_ref}"])
    fields = ref_prep.random_fields([0])
    ref = metrics(ref_prep.simulation.run(fields))
    print(f"reference: full line ({ref_prep.simulation.system.n_t} track DOF), "
          f"{args.length:g} m recorded")
    print(f"{'window':>8} {'length m':>9} {'P rms %':>8} {'P max %':>8} {'z rms %':>8} "
          f"{'z max %':>8}   (largest deviation over the 8 wheels from the full line)")
    for nw in args.windows:
        prep = build(None, base + [f"line.window_slabs={nw}"])
        sim = prep.simulation
        # the same track in the user's coordinates: shift the pads and the irregularity by
        # the difference in lead-in (the vehicle starts half a window from the line start)
        lead = ref_prep.x_origin - prep.x_origin
        k = int(round(lead / sim.params["pad.spacing"]))
        f = {key: v[:, k:k + sim.n_line_pads] for key, v in fields.items()}
        irr = ref_prep.simulation.system.irr
        sim.system.irr = type(irr)(irr.x0 - lead, irr.dx, irr.z, irr.y)
        m = metrics(sim.run(f))
        dev = {key: 100 * np.max(np.abs(m[key] / ref[key] - 1)) for key in m}
        print(f"{nw:8d} {nw * sim.pitch:9.1f} {dev['P_rms']:8.3f} "
              f"{dev['P_max']:8.3f} {dev['z_rms']:8.3f} {dev['z_max']:8.3f}")


if __name__ == "__main__":
    main()
