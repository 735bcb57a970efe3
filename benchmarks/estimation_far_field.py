"""The coloured Jacobian's far field on the section 4.2 line, against one-pad differences.

    python benchmarks/estimation_far_field.py [--pad X] [--far X] [--variable V]

At the true pads of ``examples/section42/truth_cv010.toml`` (500 m, CV 0.10), one batch of the
estimator's forward model (``vtcd.estimation.forward`` on ``examples/section42/base.toml``)
holds: the base line, the estimator's
colour batch (every colour's active pads scaled by exp(0.05)), the pad at ``--pad`` alone
scaled by exp(0.05) and exp(0.01), and a pad at ``--far`` alone scaled by exp(0.05), exp(0.01)
and exp(0.002). Printed:

* linearity of the far pad's change (largest change per step) and where it still reaches;
* the pad's coloured column (its colour's change inside the pad's attribution window) against
  its one-pad column per channel: RMS error over all window records and over the records the
  far-field check keeps (``MapProblem.far_field_ratio`` <= ``MapSettings.far_field_limit``);
* the share of records the check leaves out, per channel.

About 24 simulations of the 500 m line (1-2 minutes on one core).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import Channel, Measured
from vtcd.estimation.padmap import MapProblem, MapSettings

ROOT = Path(__file__).resolve().parents[1]
TRUTH = ROOT / "examples" / "section42" / "truth_cv010.toml"
BASE = ROOT / "examples" / "section42" / "base.toml"   # the estimator's configuration
DELTA = 0.05


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pad", type=float, default=210.15, help="pad position (m) to check")
    ap.add_argument("--far", type=float, default=100.3, help="a far pad's position (m)")
    ap.add_argument("--variable", default="wheel_rail_force_z",
                    choices=("wheel_rail_force_z", "rail_displacement_z"))
    args = ap.parse_args()
    key = "pad.stiffness_z"
    truth = np.asarray(build_forward(load_config(TRUTH)).truth_fields()[key], float)[0]
    fw = build_forward(load_config(BASE))
    x = fw.record_x()
    chans = [Channel(args.variable, w, s) for w in (1, 2, 3, 4) for s in ("left", "right")]
    meas = Measured(x, {c.name: np.zeros(x.size) for c in chans}, chans, "zeros")
    prob = MapProblem(fw, key, meas, sigma=1.0, settings=MapSettings(delta=DELTA))
    line = np.log(truth)
    pad = int(np.argmin(np.abs(fw.pad_x - args.pad)))
    far = int(np.argmin(np.abs(fw.pad_x - args.far)))
    rows = list(prob.batch(line))
    extra = [(pad, DELTA), (pad, 0.01), (far, DELTA), (far, 0.01), (far, 0.002)]
    for j, d in extra:
        one = line.copy()
        one[j] += d
        rows.append(one)
    t0 = time.perf_counter()
    ds = fw.simulate(key, np.exp(np.array(rows)))
    print(f"{len(rows)} simulations in {time.perf_counter() - t0:.0f} s; pad {pad} at "
          f"{fw.pad_x[pad]:.2f} m (colour {pad % prob.colours}), far pad at {fw.pad_x[far]:.2f} m")
    arr = ds[args.variable].transpose("sample", "time", "wheelset", "side").values
    sims = {c.name: arr[:, :, c.wheelset - 1, c.side_index][:, prob.mask] for c in chans}
    n_b = 1 + prob.colours
    # far pad: linearity and reach
    for k, (j, d) in enumerate(extra[2:], start=n_b + 2):
        big = max(np.abs(sims[c.name][k] - sims[c.name][0]).max() for c in chans)
        print(f"far pad, step {d:g}: largest change {big:.4g} (per unit ln k {big / d:.4g})")
    xr_ = x[prob.mask]
    for c in chans:
        dfar = np.abs(sims[c.name][n_b + 2] - sims[c.name][0])
        xw = xr_ + fw.wheel_x[c.wheelset - 1]
        beyond = xw > fw.pad_x[far] + 50
        print(f"  {c.name}: largest change 50 m or more behind the far pad "
              f"{dfar[beyond].max():.3g} at x_wheel {xw[beyond][np.argmax(dfar[beyond])]:.1f} m")
    ratio = prob.far_field_ratio({c.name: sims[c.name][:n_b] for c in chans})
    keep = ratio <= prob.settings.far_field_limit
    n_r = xr_.size
    lo, hi = prob.settings.window
    e_all = e_kept = c_all = c_kept = 0.0
    print(f"pad at {fw.pad_x[pad]:.2f} m: coloured against one-pad column (per {DELTA} in ln k)")
    for i, c in enumerate(chans):
        xi = xr_ + fw.wheel_x[c.wheelset - 1] - fw.pad_x[pad]
        win = (xi >= lo) & (xi <= hi)
        base = sims[c.name][0]
        col = sims[c.name][1 + pad % prob.colours] - base
        one = sims[c.name][n_b] - base
        k = keep[i * n_r:(i + 1) * n_r]
        err = (col - one) ** 2
        print(f"  {c.name}: one-pad RMS {np.sqrt(np.mean(one[win] ** 2)):.4g}; error RMS all "
              f"{np.sqrt(np.mean(err[win])):.4g} (largest {np.sqrt(err[win].max()):.4g}), kept "
              f"{np.sqrt(np.mean(err[win & k])):.4g} ({np.mean(k[win]):.0%} of the window kept);"
              f" left out on the line {1 - np.mean(k):.1%}")
        e_all, e_kept = e_all + err[win].sum(), e_kept + err[win & k].sum()
        c_all, c_kept = c_all + (one[win] ** 2).sum(), c_kept + (one[win & k] ** 2).sum()
        lin = sims[c.name][n_b + 1] - base
        if i == 0:
            print(f"    linearity at the pad: change for 0.05 / change for 0.01 = "
                  f"{np.abs(one).max() / np.abs(lin).max():.3f} (5 if linear)")
    print(f"relative column error: all window records {np.sqrt(e_all / c_all):.3f}, "
          f"records kept {np.sqrt(e_kept / c_kept):.3f}; records left out {1 - keep.mean():.1%}")


if __name__ == "__main__":
    main()
