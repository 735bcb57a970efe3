"""The CAM-stiffness map on one synthetic line: accuracy against the line's own CAM values.

    python benchmarks/estimation_cam.py [LENGTH_M] [NOISE_FRACTION] [SEED] [CV] [VARIABLE]
                                        [FAR_FIELD_LIMIT]

A normal CAM field (CV 0.2 per pad position by default, independent) on the default
configuration without random pads (`run.seed = 3` by default), measured by `vtcd run`'s model,
white noise of a fraction of each channel's standard deviation added, then `--target
cam.stiffness_z` from the 8 channels of VARIABLE (rail_displacement_z by default, or
wheel_rail_force_z). FAR_FIELD_LIMIT (the map's default unless given; inf switches the check
off) is the far-field check of vtcd.estimation.padmap.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from vtcd.estimation.api import estimate
from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import export_measured, read_measured


def main(length: float = 30.0, noise: float = 0.05, seed: int = 3, cv: float = 0.2,
         variable: str = "rail_displacement_z", far_field_limit: float | None = None) -> dict:
    base = [f"line.length={length:g}", f"run.seed={int(seed)}", "random=none"]
    fw = build_forward(load_config(None, base + [f"random.cam.stiffness_z.cv={cv:g}"]))
    truth = fw.truth_fields()["cam.stiffness_z"][0]
    ds = fw.simulate("cam.stiffness_z", truth[None]).isel(sample=0)
    folder = Path(tempfile.mkdtemp())
    m = read_measured(export_measured(ds, folder / "m.csv", [variable]))
    rng = np.random.default_rng(1)
    for name, v in m.values.items():
        m.values[name] = v + noise * np.std(v) * rng.standard_normal(v.size)
    options = {} if far_field_limit is None else {"far_field_limit": far_field_limit}
    res = estimate(m, None, assignments=base, target="cam.stiffness_z",
                   cache_dir=Path(".vtcd-cache") / "estimate", progress=print, **options)
    v, a = res.values, res.arrays
    seen = truth[np.searchsorted(fw.pad_x, a["pad_x"] - 1e-9)]
    err = a["cam_stiffness_z"] / seen - 1
    out = {"generator_mean": fw.nominal("cam.stiffness_z"), "generator_cv": cv,
           "seen_mean": float(seen.mean()), "seen_cv": float(seen.std() / seen.mean()),
           "mean": v["mean"], "mean_interval_90": v["mean_interval_90"], "cv": v["cv"],
           "cv_interval_90": v["cv_interval_90"], "iterations": v["iterations"],
           "n_simulations": v["n_simulations"], "wall_time_s": v["wall_time_s"],
           "far_field_records": v["history"][-1]["far_field_records"],
           "map_rmse": float(np.sqrt(np.mean(err**2))),
           "standardised_error_rms": float(np.sqrt(np.mean(
               ((a["cam_stiffness_z"] - seen) / a["cam_stiffness_z_std"]) ** 2)))}
    print(out)
    return out


if __name__ == "__main__":
    args = [float(a) for a in sys.argv[1:5]] + sys.argv[5:6] + [float(a) for a in sys.argv[6:7]]
    main(*args)
