"""How much the wheel-rail forces change when the car starts a tiny distance further on.

A smooth model changes its forces by about the relative size of the shift; a switch in the
model that a wheel crosses (a jump of a slope, a branch) shows as a change far beyond it. The
runs are the default configuration (TB/T 3352 irregularity, 300 km/h, dt = 5e-5 s) without
random pads, from the static state, stepping ``--length`` m; the contact outputs of every step
are compared in double precision (the recorded Dataset keeps float32, whose resolution, 6e-8,
hides changes below it).

    PYTHONPATH=src python benchmarks/start_position_sensitivity.py [--length 3]
        [--backend numba|numpy] [--smooth] [--shifts 1e-14,1e-12,1e-10]

Prints, per shift, the largest change of the vertical and lateral wheel-rail forces P and Q
over all steps and wheels, relative to each force's largest magnitude, and the first step at
which the change exceeds 1e-9.

    ... --through-shift [--length 9] [--shifts 1e-10,-1e-11,-1e-10,-5e-10]

runs ``Simulation.run`` over a length that takes the cyclic window through its first shift
(at 6.5 m, the car landing exactly on the shift position) and compares the recorded forces
(float32: changes below about 1e-7 read as round-off) and rail accelerations under the wheels.
"""

from __future__ import annotations

import argparse

import numpy as np

import vtcd
from vtcd.coupled.simulation import _buffers
from vtcd.coupled.variables import O


def contact_outputs(sim, x_start: float, n_steps: int) -> np.ndarray:
    """The contact outputs (n_steps, 4, 2, OUT) of one sample stepped from its static state
    at car position x_start (the first track window; no window shift within n_steps)."""
    lines = sim.line_stations(None, 1)
    sysm = sim.system
    sysm.partition({k: float(v.flat[0]) for k, v in lines.items() if np.all(v == v.flat[0])})
    gw = sim.window_stations(lines, 0)
    X = sim.static_state(gw, x_start, 0.0)
    V = np.zeros_like(X)
    sysm.yaw_force = None
    A, _ = sysm.accelerations(X, V, gw, x_start, 0.0)
    bufs = _buffers(sim, 1, n_steps)
    sim._stepper()(X, V, A, A.copy(), gw, x_start, 0.0, n_steps, first=True, n0=-1, every=1,
                   bufs=bufs)
    return bufs[0][..., 0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=3.0, help="m stepped")
    ap.add_argument("--backend", default="numba", choices=("numba", "numpy"))
    ap.add_argument("--smooth", action="store_true", help="no irregularity")
    ap.add_argument("--shifts", default="1e-14,1e-12,1e-10", help="m, comma-separated")
    ap.add_argument("--through-shift", action="store_true",
                    help="whole runs through the first window shift (recorded forces)")
    args = ap.parse_args(argv)
    sets = ["random=none", f"run.backend={args.backend}", f"line.length={args.length}",
            "line.run_in=0", "record.every=1"]
    if args.smooth:
        sets.append("irregularity.spectrum=none")
    sim = vtcd.build(set=sets).simulation
    if args.through_shift:
        return through_shift(sim, [float(v) for v in args.shifts.split(",")])
    s = sim.settings
    n_steps = int(np.ceil(args.length / (s.speed * s.dt)))
    if sim.x_start + args.length > s.window_slabs * sim.pitch / 2 + sim.pitch:
        raise SystemExit("--length reaches the first window shift; give a shorter length")
    ref = contact_outputs(sim, sim.x_start, n_steps)
    print(f"{args.backend}, {'smooth' if args.smooth else 'TB/T 3352'} track, {n_steps} steps "
          f"({args.length:g} m), car centre from x = {sim.x_start:g} m")
    for shift in (float(v) for v in args.shifts.split(",")):
        out = contact_outputs(sim, sim.x_start + shift, n_steps)
        line = [f"shift {shift:8.1e} m:"]
        first = n_steps
        for name in ("P", "Q"):
            a, b = ref[:, :, :, O[name]], out[:, :, :, O[name]]
            change = np.abs(a - b).reshape(n_steps, -1).max(axis=1) / np.abs(a).max()
            over = np.flatnonzero(change > 1e-9)
            first = min(first, over[0] if over.size else n_steps)
            line.append(f"max |d{name}| / max |{name}| = {change.max():.2e}")
        line.append(f"first step over 1e-9: {first if first < n_steps else 'none'}")
        print("  ".join(line))


def through_shift(sim, shifts):
    """Recorded responses of whole runs started ``shifts`` m further on, against the run from
    the default start."""
    x0 = sim.x_start
    names = ("wheel_rail_force_z", "wheel_rail_force_y", "rail_acceleration_z")
    ref = sim.run(n_samples=1)
    print(f"{sim.settings.backend}: whole runs of {sim.n_steps} steps from x = {x0:g} m, "
          f"{len(sim.window_firsts())} track windows")
    for shift in shifts:
        sim.x_start = x0 + shift
        ds = sim.run(n_samples=1)
        line = [f"shift {shift:9.1e} m:"]
        for name in names:
            a, b = (np.asarray(d[name].values[0], dtype=float) for d in (ref, ds))
            change = np.abs(a - b).reshape(a.shape[0], -1).max(axis=1) / np.abs(a).max()
            over = np.flatnonzero(change > 1e-6)
            step = int(round(float(ref["time"][over[0]]) / sim.settings.dt)) if over.size else 0
            line.append(f"{name} {change.max():.1e}" + (f" (from step {step})" if step else ""))
        print("  ".join(line))
    sim.x_start = x0


if __name__ == "__main__":
    main()
