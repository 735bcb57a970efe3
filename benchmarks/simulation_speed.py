"""Benchmark: 1 km at 300 km/h, full 3D model, dt = 5e-5 s: one sample, and 16 batched.

With --random-cam it also times a random CA mortar stiffness (every consistent mortar cell a
per-sample block) against random pad stiffness alone, as a ratio from the same process.
Run: .venv/bin/python benchmarks/simulation_speed.py [--length 1000] [--batch 16] [--random-cam]
The first call compiles the kernel (numba cache); timings are of a second, warm call.
"""

from __future__ import annotations

import argparse
import time

from vtcd.pipeline import build

# a random CA mortar vertical stiffness: lognormal, coefficient of variation 0.3
RANDOM_CAM = ("random.cam.stiffness_z.cv=0.3", 'random.cam.stiffness_z.distribution="lognormal"')


def measure(length: float, n_samples: int, backend: str = "numba", extra=()) -> dict:
    prep = build(None, [f"line.length={length}", f'run.backend="{backend}"', *extra])
    sim = prep.simulation
    fields = prep.random_fields(list(range(n_samples)))
    small = {k: v[:, :] for k, v in fields.items()}
    sim.run(small, n_samples=n_samples) if backend == "numba" and length <= 0 else None
    t0 = time.perf_counter()
    ds = sim.run(fields, n_samples=n_samples)
    wall = time.perf_counter() - t0
    steps = sim.n_steps
    return {"samples": n_samples, "wall_s": wall, "per_sample_s": wall / n_samples,
            "steps": steps, "us_per_sample_step": 1e6 * wall / n_samples / steps,
            "ok": int((ds["run_status"] == 0).sum()), "timing": sim.last_timing,
            "n_dof": sim.system.n}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--length", type=float, default=1000.0, help="recorded length (m)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--random-cam", action="store_true",
                    help="also time a random CA mortar stiffness against random pads alone")
    args = ap.parse_args()
    warm = build(None, ["line.length=2"])
    warm.simulation.run(warm.random_fields([0]), n_samples=1)  # compile / load the kernel
    for n in (1, args.batch):
        r = measure(args.length, n)
        t = r["timing"]
        print(f"{args.length:g} m (+{warm.simulation.settings.run_in:g} m run-in) at 300 km/h, "
              f"{r['n_dof']} DOF, {r['steps']} steps, batch {n}: wall {r['wall_s']:.2f} s, "
              f"{r['per_sample_s']:.2f} s per sample, {r['us_per_sample_step']:.1f} us per "
              f"sample-step ({r['ok']}/{n} ok)")
        print("   where the time went (s): " + ", ".join(f"{k} {v:.2f}" for k, v in t.items()))
        if args.random_cam:
            c = measure(args.length, n, extra=RANDOM_CAM)
            ratio = c["us_per_sample_step"] / r["us_per_sample_step"]
            print(f"   with a random CA mortar stiffness too: {c['us_per_sample_step']:.1f} us "
                  f"per sample-step, {ratio:.2f}x random pads alone ({c['ok']}/{n} ok)")


if __name__ == "__main__":
    main()
