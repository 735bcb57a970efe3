"""Speed of the default estimator (per-pad map) on one line: wall and CPU time, simulations.

    python benchmarks/estimation_speed.py [LENGTH_M] [VARIABLE] [NOISE_FRACTION]

Draws a normal pad field (CV 0.15) on the paper's case, measures it with `vtcd run`'s model,
adds white noise (a fraction of each channel's standard deviation) and estimates from the given
variable. Prints the machine load, since the 2-core machine may be shared.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vtcd.estimation.api import estimate
from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import Channel, Measured


def main(length=100.0, variable="rail_displacement_z", noise=0.05):
    settings = [f"line.length={length:g}", "run.seed=11", "random.pad.stiffness_z.cv=0.15"]
    fw = build_forward(load_config(None, settings))
    truth = fw.truth_fields()["pad.stiffness_z"][0]
    ds = fw.simulate("pad.stiffness_z", truth[None]).isel(sample=0)
    rng = np.random.default_rng(1)
    chans = [Channel(variable, w, s) for w in (1, 2, 3, 4) for s in ("left", "right")]
    vals = {}
    for c in chans:
        v = np.asarray(ds[variable].sel(wheelset=c.wheelset, side=c.side).values, float)
        vals[c.name] = v + noise * v.std() * rng.standard_normal(v.size)
    m = Measured(np.asarray(ds["vehicle_position"].values, float), vals, chans, "benchmark")
    load0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        res = estimate(m, None, assignments=settings[:2], cache_dir=Path(tmp),
                       progress=lambda s: print(s, flush=True))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    a = res.arrays
    idx = np.searchsorted(fw.pad_x, a["pad_x"] - 1e-9)
    rmse = float(np.sqrt(np.mean((a["pad_stiffness_z"] / truth[idx] - 1) ** 2)))
    print(f"{length:g} m from {variable}, noise {noise:g} x channel std: wall {wall:.0f} s, "
          f"CPU {cpu:.0f} s, {res.values['n_simulations']} simulations, load average "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f} (2 cores); mean {res.values['mean']:.4g} "
          f"(field {truth[idx].mean():.4g}), cv {res.values['cv']:.4f} "
          f"(field {truth[idx].std() / truth[idx].mean():.4f}), pad RMSE {100 * rmse:.2f} %")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(float(args[0]) if args else 100.0, args[1] if len(args) > 1 else "rail_displacement_z",
         float(args[2]) if len(args) > 2 else 0.05)
