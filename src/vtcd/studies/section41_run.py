"""The Section 4.1 study run: its ensembles into resumable stores, its figures and summaries.

:func:`run_figure` runs (or reuses, or completes) the ensembles a figure needs through
:func:`vtcd.ensemble.run_ensemble`, computes their statistics with the functions of
:mod:`vtcd.studies.section41` and writes ``DIR/figureN.png`` (plots from
:mod:`vtcd.plotting.study`), ``DIR/figureN.json`` and the Markdown summary ``DIR/figureN.md``
that sets the results beside the paper's statements (:data:`PAPER`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError
from vtcd.studies.section41 import (
    ABS_TOL_NAT,
    CASES,
    CV,
    FIGURES,
    NOMINAL,
    PAD_Y,
    RESPONSES,
    RUN_IN,
    SEED,
    SPEED,
    Case,
    _influence,
    _pairs,
    _plain,
    case_statistics,
    case_toml,
    field_summary,
    probe_position,
    relative_differences,
    response_summary,
)

# --------------------------------------------------------------------------------------------
# Running the ensembles
# --------------------------------------------------------------------------------------------


@dataclass
class Settings:
    samples: int = 200
    length: float = 500.0
    workers: int = 1
    batch: int = 16
    output: Path = Path("results/section41")
    resume: bool = False
    echo: object = print
    run_in: float = RUN_IN


def case_samples(case: Case, settings: Settings) -> int:
    return min(case.samples, settings.samples) if case.samples else settings.samples


def ensure_store(case: Case, settings: Settings) -> dict:
    """Run (or reuse, or complete) the ensemble of `case` into ``DIR/<case>.zarr``.

    A complete store of the same inputs is reused; an incomplete one is completed with
    ``settings.resume``, else an error says to pass --resume. Returns what was done.
    """
    from vtcd.ensemble import DynamicRunner, run_ensemble, store_info, verify_store

    out = Path(settings.output)
    out.mkdir(parents=True, exist_ok=True)
    cfg = out / f"{case.name}.toml"
    text = case_toml(case, settings.length, settings.run_in)
    if not cfg.exists() or cfg.read_text() != text:
        cfg.write_text(text)
    store = out / f"{case.name}.zarr"
    n = case_samples(case, settings)
    resume = False
    if store.exists():
        info = store_info(store)
        if info["config_text"] != text or info["n_samples"] != n:
            raise VtcdError(f"{store} was made with other settings (its configuration or its "
                            f"{info['n_samples']} samples differ from this study's {n}): choose "
                            "another -o DIR or remove the store")
        damage = verify_store(store)
        if damage:
            raise VtcdError(f"{store} is damaged: {damage.describe()}; recompute them with "
                            f"vtcd ensemble {cfg} --resume --repair -o {store}")
        if not info["n_not_run"]:  # complete: reuse as it is, without rebuilding the model
            settings.echo(f"{case.name}: reusing the complete store {store} ({info['n_ok']} "
                          f"ok, {info['n_failed']} failed)")
            return {"case": case.name, "store": str(store), "config": str(cfg),
                    "n_samples": n, "n_computed": 0, "n_ok": info["n_ok"],
                    "n_failed": info["n_failed"], "n_not_run": 0, "wall_time_s": 0.0,
                    "executor": "reused", "reused": True,
                    "stored_sample_time_s": _stored_time(store)}
        if not settings.resume:
            raise VtcdError(f"{store} is incomplete ({info['n_not_run']} of "
                            f"{info['n_samples']} samples not run): pass --resume to complete "
                            "it, or remove it")
        resume = True
    runner = DynamicRunner(str(cfg), [])
    spec = runner.spec(n, None, settings.batch, config_text=text)
    t0 = time.perf_counter()
    try:
        summary = run_ensemble(runner, spec, store, workers=settings.workers, resume=resume,
                               progress=False)
    except VtcdError as exc:
        if resume and "cannot resume" in str(exc):
            raise VtcdError(f"{exc} (the study's store {store} was made with other settings: "
                            "choose another -o DIR or remove the store)") from None
        raise
    wall = time.perf_counter() - t0
    d = summary.to_dict()
    settings.echo(f"{case.name}: {d['n_ok']}/{d['n_samples']} ok, {d['n_failed']} failed; "
                  f"computed {d['n_computed']} samples in {wall:.1f} s")
    return {"case": case.name, "store": str(store), "config": str(cfg), **d,
            "reused": d["n_computed"] == 0, "stored_sample_time_s": _stored_time(store)}


def _stored_time(store: Path) -> float:
    """Total compute time of the store's samples (sum of run_time), s."""
    import xarray as xr

    with xr.open_zarr(store) as ds:
        t = np.asarray(ds["run_time"].values, dtype=float)
    return float(np.nansum(t))


# --------------------------------------------------------------------------------------------
# The figures
# --------------------------------------------------------------------------------------------


def run_figure(name: str, settings: Settings) -> dict:
    """Run the ensembles of figure `name`, write its PNG(s), JSON and markdown summary."""
    if name not in FIGURES:
        raise VtcdError(f"unknown figure {name!r}: use one of {', '.join(FIGURES)}")
    from vtcd.plotting import study as plots

    cases, responses, what = FIGURES[name]
    t0 = time.perf_counter()
    runs = {c: ensure_store(CASES[c], settings) for c in cases}
    out = Path(settings.output)
    stats: dict[str, dict] = {}
    summary: dict = {
        "figure": name, "shows": what,
        "paper": PAPER[name],
        "settings": {"samples": settings.samples, "length_m": settings.length,
                     "run_in_m": settings.run_in,
                     "speed_m_s": SPEED, "cv": CV, "seed": SEED, "batch": settings.batch,
                     "workers": settings.workers, "probe_m": probe_position(settings.length),
                     "irregularity": "none", "correlation_length_m": 0.0,
                     "entropy": "nats for values in SI units (N, m), resubstitution KDE "
                                "estimator of vtcd.stats; *_display_unit: in kN / mm"},
        "cases": {c: {"label": CASES[c].label, "key": CASES[c].key,
                      "distribution": CASES[c].distribution, "cv": CASES[c].cv,
                      "note": CASES[c].note, **runs[c]} for c in cases},
        "responses": {},
    }
    for c in cases:
        summary["cases"][c]["field"] = field_summary(runs[c]["store"], CASES[c].key)
    for r in responses:
        resp = RESPONSES[r]
        stats[r] = {c: case_statistics(runs[c]["store"], resp) for c in cases}
        by_case = {c: response_summary(stats[r][c], resp) for c in cases}
        summary["responses"][r] = {"label": resp.label, "by_case": by_case,
                                   "relative_differences": relative_differences(
                                       by_case, _pairs(cases)),
                                   "influence": _influence(by_case)}
    figures = []
    labels = {c: CASES[c].label for c in cases}
    if name in ("figure6", "figure8", "figure10", "figure11"):
        ref = {c: "reference" for c in cases if c in ("pad_vertical_normal", "nominal")
               and name in ("figure10", "figure11")}
        title = {"figure6": "Figure 6: random rail-pad vertical stiffness (CV 0.2)",
                 "figure8": "Figure 8: random rail-pad lateral stiffness (CV 0.2)",
                 "figure10": "Figure 10: vertical responses, random rail-pad lateral "
                             "stiffness (CV 0.2)",
                 "figure11": "Figure 11: random CAM vertical stiffness (CV 0.2)"}[name]
        if ref:
            labels.update({"pad_vertical_normal": "ref.: random pad vertical stiffness, "
                                                  "normal",
                           "nominal": "ref.: homogeneous track"})
        figures.append(plots.mean_pdf_figure(
            {r: stats[r] for r in responses}, {r: RESPONSES[r] for r in responses}, labels,
            out / f"{name}.png", title=_title(title, settings), reference=ref))
    if name == "figure7":
        r = "wheel_rail_force_z"
        figures.append(plots.entropy_figure(
            stats[r], RESPONSES[r], labels, out / f"{name}.png",
            title=_title("Figure 7: entropy of the wheel-rail vertical force, random rail-pad "
                         "vertical stiffness (CV 0.2)", settings),
            abs_tol=ABS_TOL_NAT))
    if name in ("figure8", "figure9"):
        at = probe_position(settings.length)
        fields = {c: field_summary(runs[c]["store"], CASES[c].key, at) for c in PAD_Y}
        summary["figure9"] = {c: {k: v for k, v in f.items()} for c, f in fields.items()}
        figures.append(plots.field_values_figure(
            {c: np.asarray(f["pad_values"]) for c, f in fields.items()}, labels,
            out / "figure9.png",
            title=_title(f"Figure 9: rail-pad lateral stiffness of pad {fields[PAD_Y[0]]['pad']}"
                         f" (x = {fields[PAD_Y[0]]['pad_x']:.2f} m) over the samples",
                         settings),
            nominal=NOMINAL["pad.stiffness_y"]))
    summary["figures"] = [str(p) for p in figures]
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["compute_time_s"] = sum(r["stored_sample_time_s"] for r in runs.values())
    (out / f"{name}.json").write_text(json.dumps(summary, indent=2, default=_plain))
    (out / f"{name}.md").write_text(markdown(summary))
    settings.echo(f"{name}: wrote {', '.join(summary['figures'])}, {out / name}.json, "
                  f"{out / name}.md ({summary['wall_time_s']:.1f} s)")
    return summary


def _title(text: str, s: Settings) -> str:
    return (f"{text}\nsmooth track, 300 km/h, {s.length:g} m, independent pads, "
            f"{s.samples} samples")


PAPER = {
    "figure6": "Uniformly distributed pad stiffness exerts more effect on the variance of the "
               "responses than normal and log-normal (Section 4.1, Figure 6).",
    "figure7": "Entropy of the wheel-rail vertical force is significantly higher for uniform "
               "pad stiffness; the running mean fluctuates slightly (Figure 7); mean entropy "
               "about 8 % higher for uniform than for normal and log-normal, converging past "
               "about 50 samples (Conclusion 2).",
    "figure8": "Lateral pad stiffness has distinctive effects on the lateral force and rail "
               "lateral displacement; the larger the lateral stiffness, the smaller the lateral "
               "force and the larger the rail lateral displacement; uniform gives the highest "
               "uncertainty (Figure 8).",
    "figure9": "The log-normal lateral stiffness is given higher values (Figure 9).",
    "figure10": "The distribution of the pad lateral stiffness has little influence on the "
                "vertical vibration (Figure 10); vertical stiffness matters more than lateral "
                "(Conclusion 3).",
    "figure11": "CAM vertical stiffness greatly influences the rail and slab responses, "
                "relatively little the wheel-rail forces (Figure 11).",
}


def markdown(summary: dict) -> str:
    """The summary as a markdown page (tables of the numbers in the JSON)."""
    lines = [f"# {summary['figure']}: {summary['shows']}", "",
             f"Paper: {summary['paper']}", ""]
    st = summary["settings"]
    lines += [(f"Settings: {st['samples']} samples, {st['length_m']:g} m line, "
              f"{st['speed_m_s'] * 3.6:.0f} km/h, smooth track, CV {st['cv']:g}, independent "
              f"pads, seed {st['seed']}, probe at {st['probe_m']:g} m. Entropy: "
              f"{st['entropy']}."), "", "## Cases", "",
              ("| case | random key | distribution | samples ok | failed | drawn mean | drawn CV |"
              " drawn q01 | drawn q99 | compute (s) |"), "|" + "---|" * 10]
    for c, d in summary["cases"].items():
        f = d["field"]
        lines.append(f"| {c} | {d['key']} | {d['label']} | {d['n_ok']} | {d['n_failed']} | "
                     f"{f['mean']:.4g} | {f['cv']:.4f} | {f['q01']:.4g} | {f['q99']:.4g} | "
                     f"{d['stored_sample_time_s']:.0f} |")
    for r, block in summary["responses"].items():
        lines += ["", f"## {block['label']} (`{r}`)", "",
                  ("| case | mean H (nat, SI) | mean H (nat, display unit) | std H | "
                  "mean level | mean std | mean CV | conv. n (1 % SI) | conv. n (1 % display) |"
                  " conv. n (0.01 nat) |"), "|" + "---|" * 10]
        for c, s in block["by_case"].items():
            lines.append(
                f"| {c} | {s['mean_entropy_nat']:.4f} | "
                f"{s['mean_entropy_nat_display_unit']:.4f} ({s['display_unit']}) | "
                f"{s['std_entropy_nat']:.4f} | {s['mean_response']:.5g} {s['units']} | "
                f"{s['mean_response_std']:.4g} | {s['mean_cv']:.4g} | "
                f"{s['convergence_n_samples']} | {s['convergence_n_samples_display_unit']} | "
                f"{s['convergence_n_samples_abs']} |")
        if block["relative_differences"]:
            lines += ["", ("| pair | dH (nat) | rel. (SI) | rel. (display unit) | exp(dH) | "
                          "std ratio |"), "|" + "---|" * 6]
            for p, d in block["relative_differences"].items():
                lines.append(f"| {p} | {d['dH_nat']:+.4f} | {100 * d['relative_SI']:+.2f} % | "
                             f"{100 * d['relative_display_unit']:+.2f} % | "
                             f"{d['scale_ratio_exp_dH']:.4f} | {d['std_ratio']:.4f} |")
        inf = block["influence"]
        if any("std_ratio_to_nominal" in d for d in inf.values()):
            lines += ["", ("| case | relative std | std / homogeneous std | excess std | "
                          "mean shift vs homogeneous |"), "|" + "---|" * 5]
            for c, d in inf.items():
                lines.append(f"| {c} | {d['relative_std']:.4g} | "
                             f"{d.get('std_ratio_to_nominal', math.nan):.4g} | "
                             f"{d.get('excess_std_over_nominal', math.nan):.4g} | "
                             f"{100 * d.get('mean_shift_relative_to_nominal', math.nan):+.3f} % |")
    if "figure9" in summary:
        lines += ["", "## Figure 9: lateral stiffness of one pad over the samples", "",
                  "| case | pad | x (m) | mean (N/m) | std | min | max |", "|" + "---|" * 7]
        for c, f in summary["figure9"].items():
            v = np.asarray(f["pad_values"])
            lines.append(f"| {c} | {f['pad']} | {f['pad_x']:.2f} | {v.mean():.4g} | "
                         f"{v.std():.4g} | {v.min():.4g} | {v.max():.4g} |")
    lines += ["", "Figures: " + ", ".join(summary["figures"]),
              (f"Wall time of this command: {summary['wall_time_s']:.0f} s; compute time stored "
              f"in its ensembles: {summary['compute_time_s']:.0f} s."), ""]
    return "\n".join(lines)
