"""Calibration of ``--method sbi`` on the coupled model: truths drawn from the prior.

One configuration (line length, irregularity seed), one bank of prior simulations; each case
is a further, independent prior draw (a bank member beyond those the estimate uses), simulated
by the same model, given white noise of a fraction of each channel's standard deviation, and
estimated from the rail displacement and from the wheel-rail force channels. The bank is built
once and every case reuses it: a case costs one simulation (its measurement).

    python benchmarks/estimation_sbi_coverage.py LENGTH BANK CASES NOISE [OUT.json] [KEY=VALUE ...]

e.g. ``python benchmarks/estimation_sbi_coverage.py 20 512 40 0.05``. Prints the 90 % interval
coverage of mean, CV and correlation length with its binomial standard error, the mean absolute
errors and the wall times. KEY=VALUE pairs are further sbi settings (e.g. ``pilot_fraction=1``
for the summaries fitted on the whole bank, ``rounds=2``); ``first=K`` starts the truths at the K-th
draw after the default one (another set of cases).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from vtcd.estimation.api import estimate
from vtcd.estimation.bank import Bank, default_prior
from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import Channel, Measured
from vtcd.estimation.padmap import under_wheel_channels
from vtcd.estimation.sbi import actual_moments

VARIABLES = ("rail_displacement_z", "wheel_rail_force_z")


def settings(length: float) -> list[str]:
    return [f"line.length={length:g}", "run.seed=5", "pad.stiffness_z=4e7"]


def measurements(fw, bank: Bank, first: int, n_cases: int, noise: float, rng):
    """Truths (theta dicts) and their noisy Measured records, one per variable."""
    thetas, fields = zip(*(bank.member(first + k) for k in range(n_cases)))
    ds = fw.simulate("pad.stiffness_z", np.stack(fields))
    chans = under_wheel_channels(ds)
    x = np.asarray(fw.record_x(), float)
    keep = (x >= 0) & (x <= fw.length)
    status = np.asarray(ds["run_status"].values)
    ran = np.flatnonzero(status == 0)
    if ran.size < n_cases:
        print(f"{n_cases - ran.size} of {n_cases} truths did not run (run_status "
              f"{status[status != 0]}); left out", flush=True)
    thetas = [thetas[k] for k in ran]
    out = []
    for k in ran:
        per_var = {}
        for var in VARIABLES:
            cs = [Channel(var, w, s) for w in (1, 2, 3, 4) for s in ("left", "right")]
            vals = {}
            for c in cs:
                v = np.asarray(chans[c.name][k], float)[keep]
                vals[c.name] = v + noise * np.std(v) * rng.standard_normal(v.size)
            per_var[var] = Measured(x[keep], vals, cs, f"case {k}")
        out.append(per_var)
    return thetas, out


def flag_summary(rs) -> dict:
    """How often the estimate names features outside the bank, and the coverage of the mean
    and CV intervals with and without that flag."""
    def covered(r, k):
        lo, hi = r[f"{k}_interval_90"]
        return lo <= r[f"true_{k}"] <= hi

    out = {"flagged": float(np.mean([bool(r["features_outside_bank"]) for r in rs]))}
    for label, sel in (("flagged", True), ("unflagged", False)):
        part = [r for r in rs if bool(r["features_outside_bank"]) == sel]
        out[f"coverage_90_{label}"] = {k: (float(np.mean([covered(r, k) for r in part]))
                                           if part else None) for k in ("mean", "cv")}
        out[f"n_{label}"] = len(part)
    return out


def main(length: float, n_bank: int, n_cases: int, noise: float, out=None,
         options=None, first: int = 0) -> dict:
    fw = build_forward(load_config(None, settings(length)))
    cache = Path(".vtcd-cache") / "estimate"
    bank = Bank(fw, "pad.stiffness_z", default_prior(4e7), cache, progress=print)
    t0 = time.perf_counter()
    bank.baseline()
    bank.ensure(n_bank)
    t_bank = time.perf_counter() - t0
    rng = np.random.default_rng([2026, first] if first else 2026)
    t0 = time.perf_counter()
    thetas, meas = measurements(fw, bank, n_bank + 100_000 + first, n_cases, noise, rng)
    t_meas = time.perf_counter() - t0
    names = bank.prior.families
    rows = []
    for th, per_var in zip(thetas, meas):
        fam = np.array([names.index(th["family"])])
        t_mean, t_cv = (float(a[0]) for a in actual_moments(fam, np.array([th["mean"]]),
                                                              np.array([th["cv"]]), names))
        for var, m in per_var.items():
            res = estimate(m, None, assignments=settings(length), method="sbi",
                           cache_dir=cache, n_simulations=n_bank, **(options or {}))
            v = res.values
            rows.append({"variable": var, "truth": th, "true_mean": t_mean, "true_cv": t_cv,
                         "mean": v["mean"], "cv": v["cv"], "family": v["family"],
                         "correlation_length": v["correlation_length"],
                         "mean_interval_90": v["mean_interval_90"],
                         "cv_interval_90": v["cv_interval_90"],
                         "correlation_length_interval_90": v["correlation_length_interval_90"],
                         "wall_time_s": v["wall_time_s"],
                         "features_outside_bank": v["features_outside_bank"],
                         "n_new_simulations": v["n_new_simulations"]})
    summary = {"length_m": length, "bank": n_bank, "cases": n_cases, "noise": noise,
               "options": options or {}, "first": first,
               "bank_wall_s": round(t_bank, 1), "measurements_wall_s": round(t_meas, 1)}
    for var in VARIABLES:
        rs = [r for r in rows if r["variable"] == var]
        n = len(rs)
        cover = {k: float(np.mean([r[f"{k}_interval_90"][0] <= t <= r[f"{k}_interval_90"][1]
                                   for r, t in zip(rs, [r[f"true_{k}"] if k != "correlation_length"
                                                        else r["truth"]["correlation_length"]
                                                        for r in rs])]))
                 for k in ("mean", "cv", "correlation_length")}
        summary[var] = {"coverage_90": cover, "coverage_se": float(np.sqrt(0.09 / n)),
                        "mean_abs_error_mean": float(np.mean([abs(r["mean"] / r["true_mean"] - 1)
                                                              for r in rs])),
                        "mean_abs_error_cv": float(np.mean([abs(r["cv"] / r["true_cv"] - 1)
                                                            for r in rs])),
                        "family_right": float(np.mean([r["family"] == r["truth"]["family"]
                                                       for r in rs])),
                        "estimate_wall_s": float(np.mean([r["wall_time_s"] for r in rs])),
                        **flag_summary(rs)}
    print(json.dumps(summary, indent=2))
    if out:
        Path(out).write_text(json.dumps({"summary": summary, "rows": rows}, indent=2))
    return summary


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 4:
        sys.exit(__doc__)
    pairs = {k: (int(v) if v.isdigit() else float(v))
             for k, v in (kv.split("=", 1) for kv in a[5:])}
    start = int(pairs.pop("first", 0))
    main(float(a[0]), int(a[1]), int(a[2]), float(a[3]), a[4] if len(a) > 4 else None, pairs,
         start)
