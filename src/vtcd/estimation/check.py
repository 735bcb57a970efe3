"""Blind checks: hidden truths from a broad prior, measurements from a finer model plus noise.

Each case draws a family (normal, log-normal, uniform; eq. 18), a mean parameter in 2-6e7 N/m
(for another target than the pads, 0.5-1.5 times its nominal value), a CV parameter in 0.03-0.3 and a correlation length in 0-5 m, simulates the line with half the
time step and a 50 % longer track window (the estimators' own model is the default one: this is
the model mismatch), exports the measured channels, adds white noise of a given fraction of
each channel's standard deviation, and runs every method from the configuration with the
nominal pad stiffness (4e7 N/m) and no knowledge of the truth. Metrics against the truth's own
distribution (its actual mean and CV): relative mean and CV errors, Wasserstein-1 distance and
differential-entropy difference of the PDFs, per-pad map RMSE, and whether the 90 % intervals
contain the truth.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from vtcd.config import RandomTable
from vtcd.estimation.api import estimate
from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import export_measured, read_measured
from vtcd.fields import make_marginal

PRIOR = {"families": ("normal", "lognormal", "uniform"), "mean": (2e7, 6e7),
         "cv": (0.03, 0.3), "correlation_length": (0.0, 5.0)}
# the pad prior's mean range as a fraction of the nominal 4e7 N/m; another target (the CA
# mortar's 2.4e8 N/m) draws its means over the same fractions of its own nominal value
MEAN_FRACTIONS = (0.5, 1.5)


def draw_truth(rng, mean_range=PRIOR["mean"]) -> dict:
    return {"distribution": str(rng.choice(PRIOR["families"])),
            "mean": float(rng.uniform(*mean_range)), "cv": float(rng.uniform(*PRIOR["cv"])),
            "correlation_length": float(rng.uniform(*PRIOR["correlation_length"]))}


def _settings(length: float, seed: int, irregularity: Path | None = None) -> list[str]:
    out = [f"line.length={length:g}", f"run.seed={seed}"]
    if irregularity is not None:
        out.append(f"irregularity.file={irregularity}")
    return out


def irregularity_file(length: float, seed: int, path: Path, before: float = 120.0) -> Path:
    """A TB/T 3352 irregularity written as a file in user line coordinates (x from -before m),
    so that models with different track windows run over the same rails (a synthesis over the
    model's own internal line would differ with the window length)."""
    from vtcd.irregularity import synthesize, write_csv

    irr = synthesize("tbt3352", length + before + 60.0, 0.25, 1.0, 120.0, seed)
    write_csv(irr, path)
    lines = path.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")] + [lines[sum(ln.startswith("#")
                                                                  for ln in lines)]]
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=len(head))
    data[:, 0] -= before
    with open(path, "w") as f:
        f.write("\n".join(head) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.17g")
    return path


def synthetic_measurement(truth: dict, length: float, seed: int, noise: float, folder: Path,
                          rng, irregularity: Path, target: str = "pad.stiffness_z"
                          ) -> tuple[Path, np.ndarray, np.ndarray]:
    """Finer-model measurement of a truth of ``target`` (the other parameters uniform at their
    nominal values): CSV path, pad positions and the true field."""
    base = _settings(length, seed, irregularity)
    cfg = load_config(None, base + [f"{target}={truth['mean']:.6g}", "run.dt=2.5e-5",
                                    "record.every=20", "line.window_slabs=12"])
    table = {k: truth[k] for k in ("distribution", "cv", "correlation_length")}
    cfg = cfg.replace(random=(RandomTable.from_table(target, table),))
    fw = build_forward(cfg)
    field = fw.truth_fields()[target][0]
    ds = fw.simulate(target, field[None]).isel(sample=0)
    path = export_measured(ds, folder / "measured.csv")
    m = read_measured(path)
    for name, v in m.values.items():
        m.values[name] = v + noise * np.std(v) * rng.standard_normal(v.size)
    _write(m, path)
    return path, fw.pad_x, field


def _write(m, path: Path) -> None:
    names = list(m.values)
    with open(path, "w") as f:
        f.write("# units: SI\nx," + ",".join(names) + "\n")
        np.savetxt(f, np.column_stack([m.x] + [m.values[n] for n in names]), delimiter=",",
                   fmt="%.9g")


def pdf_metrics(pdf_x, pdf, marginal) -> dict:
    """Wasserstein-1 (integral of |F_est - F_true|) and differential-entropy difference."""
    x = np.asarray(pdf_x, float)
    f = np.asarray(pdf, float)
    lo = min(x[0], marginal.ppf(1e-5))
    hi = max(x[-1], marginal.ppf(1 - 1e-5))
    grid = np.linspace(lo, hi, 4000)
    fe = np.interp(grid, x, f, left=0.0, right=0.0)
    fe /= np.trapezoid(fe, grid)
    Fe = np.concatenate([[0], np.cumsum(0.5 * (fe[1:] + fe[:-1]) * np.diff(grid))])
    w1 = float(np.trapezoid(np.abs(Fe - marginal.cdf(grid)), grid))
    with np.errstate(divide="ignore", invalid="ignore"):
        h_est = -np.trapezoid(np.where(fe > 0, fe * np.log(fe), 0.0), grid)
    return {"wasserstein_1": w1, "entropy_difference": float(h_est - marginal.entropy())}


def score(res, truth: dict, pad_x, field) -> dict:
    v = res.values
    marg = make_marginal(truth["distribution"], truth["mean"], truth["cv"])
    t_mean, t_cv = float(marg.mean()), float(marg.std() / marg.mean())
    out = {"mean_error": v["mean"] / t_mean - 1, "cv_error": v["cv"] / t_cv - 1,
           "mean_covered": bool(v["mean_interval_90"][0] <= t_mean <= v["mean_interval_90"][1]),
           "cv_covered": bool(v["cv_interval_90"][0] <= t_cv <= v["cv_interval_90"][1]),
           "family": v["family"], "true_mean": t_mean, "true_cv": t_cv,
           "mean": v["mean"], "cv": v["cv"], "n_simulations": v["n_simulations"],
           "wall_time_s": v["wall_time_s"]}
    out.update(pdf_metrics(res.arrays["pdf_x"], res.arrays["pdf"], marg))
    # against the line's own field (the pads the record covers): what the data can tell
    lo, hi = pad_x[0], pad_x[-1]
    if "pad_x" in res.arrays:
        lo, hi = np.min(res.arrays["pad_x"]), np.max(res.arrays["pad_x"])
    seen = field[(pad_x >= lo - 1e-9) & (pad_x <= hi + 1e-9)]
    out["field_mean_error"] = v["mean"] / seen.mean() - 1
    out["field_cv_error"] = v["cv"] / (seen.std() / seen.mean()) - 1
    var = res.target.replace(".", "_")
    if var in res.arrays:
        idx = np.searchsorted(pad_x, res.arrays["pad_x"] - 1e-9)
        err = res.arrays[var] / field[idx] - 1
        out["pad_rmse"] = float(np.sqrt(np.mean(err**2)))
        if var + "_std" in res.arrays:   # error over the reported sd: near 1 when honest
            z = (res.arrays[var] - field[idx]) / res.arrays[var + "_std"]
            out["pad_z_rms"] = float(np.sqrt(np.mean(z**2)))
    if v.get("history"):
        out["far_field_records"] = v["history"][-1].get("far_field_records", 0)
    return out


def run_checks(n_cases: int, noise: float, length: float, variables, methods, seed: int,
               out_dir, progress=None, target: str = "pad.stiffness_z", **map_options) -> str:
    """All cases x variables x methods; writes results.json, a table and a figure.
    ``map_options`` go to the map method's settings (vtcd.estimation.padmap.MapSettings)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    variables = variables or ["rail_displacement_z", "wheel_rail_force_z"]
    mean_range = PRIOR["mean"]
    if target != "pad.stiffness_z":
        nominal = build_forward(load_config(None, _settings(length, seed))).nominal(target)
        mean_range = tuple(f * nominal for f in MEAN_FRACTIONS)
    rows = []
    for case in range(n_cases):
        truth = draw_truth(rng, mean_range)
        folder = out_dir / f"case{case}"
        folder.mkdir(exist_ok=True)
        t0 = time.perf_counter()
        irr = irregularity_file(length, seed + case, folder / "irregularity.csv")
        path, pad_x, field = synthetic_measurement(truth, length, seed + case, noise, folder,
                                                   rng, irr, target)
        if progress:
            progress(f"case {case}: truth {truth} measured in {time.perf_counter() - t0:.0f} s")
        m_all = read_measured(path)
        for var in variables:
            m = m_all.select([c.name for c in m_all.channels if c.variable == var])
            for method in methods:
                kw = {"n_samples": 8, "segments": 4, "diagnose": False} if method == "paper" \
                    else map_options if method == "map" else {}
                res = estimate(m, None, assignments=_settings(length, seed + case, irr),
                               method=method, target=target, cache_dir=out_dir / "cache", **kw)
                row = {"case": case, "variable": var, "method": method, "truth": truth,
                       **score(res, truth, pad_x, field)}
                rows.append(row)
                if progress:
                    progress(_row_text(row))
    (out_dir / "results.json").write_text(json.dumps(rows, indent=2))
    table = summary_table(rows)
    (out_dir / "summary.txt").write_text(table + "\n")
    _figure(rows, out_dir / "check.png")
    return table


def _row_text(r) -> str:
    return (f"  {r['variable']:<20} {r['method']:<5} mean {100 * r['mean_error']:+6.2f} %  "
            f"cv {100 * r['cv_error']:+6.1f} %  W1 {r['wasserstein_1']:.3g}  "
            f"dH {r['entropy_difference']:+.3f}  pad RMSE "
            f"{100 * r.get('pad_rmse', np.nan):.2f} %  covered {r['mean_covered']}/"
            f"{r['cv_covered']}; vs the line's own field: mean "
            f"{100 * r['field_mean_error']:+.2f} %, cv {100 * r['field_cv_error']:+.1f} %")


def summary_table(rows) -> str:
    lines = ["variable             method  cases  |mean err|  |cv err|   W1 (N/m)  |dH|    "
             "pad RMSE  cover mean  cover cv  |mean err| field  |cv err| field"]
    keys = sorted({(r["variable"], r["method"]) for r in rows})
    for var, method in keys:
        rs = [r for r in rows if r["variable"] == var and r["method"] == method]

        def avg(k, f=abs, rs=rs):
            vals = [f(r[k]) for r in rs if k in r]
            return float(np.mean(vals)) if vals else float("nan")

        lines.append(f"{var:<20} {method:<6} {len(rs):>5}  {100 * avg('mean_error'):8.2f} %"
                     f"  {100 * avg('cv_error'):6.1f} %  {avg('wasserstein_1'):9.3g}"
                     f"  {avg('entropy_difference'):.3f}  {100 * avg('pad_rmse'):6.2f} %"
                     f"  {avg('mean_covered', float):10.2f}  {avg('cv_covered', float):8.2f}"
                     f"  {100 * avg('field_mean_error'):13.2f} %  "
                     f"{100 * avg('field_cv_error'):11.1f} %")
    return "\n".join(lines)


def _figure(rows, path) -> None:
    from vtcd.plotting import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    for (var, method) in sorted({(r["variable"], r["method"]) for r in rows}):
        rs = [r for r in rows if r["variable"] == var and r["method"] == method]
        lab = f"{var.split('_')[0]} {var.split('_')[1]}, {method}"
        axes[0].plot([r["true_mean"] / 1e6 for r in rs], [r["mean"] / 1e6 for r in rs], "o",
                     label=lab)
        axes[1].plot([r["true_cv"] for r in rs], [r["cv"] for r in rs], "o", label=lab)
    for ax, name in zip(axes, ("mean (MN/m)", "CV")):
        lim = [min(ax.get_xlim()[0], ax.get_ylim()[0]), max(ax.get_xlim()[1], ax.get_ylim()[1])]
        ax.plot(lim, lim, "k--", lw=0.8)
        ax.set(xlabel=f"true {name}", ylabel=f"estimated {name}")
    axes[0].legend(fontsize=7)
    save_figure(fig, path)
