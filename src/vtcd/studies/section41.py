"""The paper's Section 4.1 study (Figures 6-11): its cases, responses and statistics.

Each figure needs a few ensembles of the coupled vehicle-slab-track run (smooth track, 300
km/h, one track key random along the line, CV 0.2, eq. 18 matched marginals, independent
pads). :mod:`vtcd.studies.section41_run` (``vtcd study figureN -o DIR``) runs them into
``DIR/<case>.zarr`` (a complete store is reused, an interrupted one completed with
``--resume``); the statistics here read those stores with :func:`vtcd.stats.response_statistics`.

The cases (configuration text: :func:`case_toml`; the same files are in
``examples/section41/``, written by ``vtcd study configs``):

* ``pad_vertical_{uniform,normal,lognormal}``: ``pad.stiffness_z`` random (Figures 6, 7).
* ``pad_lateral_{uniform,normal}`` and ``pad_lateral_lognormal_high``: ``pad.stiffness_y``
  random (Figures 8-10). The paper: "the stiffness coefficients following log-normal
  distribution are given higher values" (Figure 9). Read here as: the log-normal case has twice
  the nominal mean (``HIGH_FACTOR`` x 1.5e7 N/m), the same CV 0.2, its 1 %/99 % quantiles those
  of the normal of that mean (eq. 18); uniform and normal keep the nominal mean. A control
  ``pad_lateral_lognormal`` at the nominal mean separates the distribution's effect from the
  magnitude's.
* ``cam_vertical_{uniform,normal,lognormal}``: ``cam.stiffness_z`` random (Figure 11).
* ``nominal``: the same line with every pad at its nominal value (a normal field of CV 1e-6,
  a few samples): the response of the homogeneous track, the reference of Figures 10 and 11.

All cases use the same base seed, so sample i of every case is driven by the same standard
normal numbers (common random numbers): the three distributions are compared sample by sample.

Responses (one wheel / one rail, as the paper's single curves): the front wheelset
(``wheelset=1``) on the right rail (``side="right"``; both rails carry the same field and the
track is smooth, so the sides are mirror images, and on the right rail the lateral force and
displacement are positive towards the field side); rail vertical displacement both under the
wheel (``rail_displacement_z``, what the vehicle sees) and at the fixed probe in the middle of
the line (``probe_rail_displacement_z``, the record of a track point during the vehicle's passage:
car-body centre within ``PASSAGE_HALF`` = 12.5 m of the probe); the slab vertical displacement
is recorded at the probe only (same passage window). Entropies are in
nats for the values in SI units (N, m); the summary gives them in kN / mm as well, since a
differential entropy shifts by ln c when the unit changes by c, and so do relative differences
and relative convergence tests.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SEED = 1
CV = 0.2
SPEED = 300 / 3.6
HIGH_FACTOR = 2.0  # the log-normal lateral case's mean, x the nominal pad.stiffness_y
STUDY_KEYS = ("pad.stiffness_z", "pad.stiffness_y", "cam.stiffness_z")
NOMINAL_CV = 1.0e-6  # the homogeneous reference: a field with (almost) no variation
NOMINAL_SAMPLES = 8
DISTRIBUTIONS = ("uniform", "normal", "lognormal")
LABELS = {"uniform": "uniform", "normal": "normal", "lognormal": "log-normal"}
ABS_TOL_NAT = 0.01  # unit-free convergence tolerance (a 1 % change of the response's scale)


# --------------------------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One ensemble: a random track key, its marginal (eq. 18), CV and (optional) mean."""

    name: str
    key: str
    distribution: str
    label: str
    cv: float = CV
    mean: float | None = None  # None: the track set's nominal value
    samples: int | None = None  # None: the study's --samples
    note: str = ""


def nominal_values() -> dict[str, float]:
    """The nominal value (N/m) of each key the study makes random: that of the track parameter
    set the cases run on (the run configuration's default track, since no case names one);
    the mean of every case that gives none."""
    from vtcd.config import RunConfig

    params = RunConfig().track_parameters()
    return {key: float(params[key]) for key in STUDY_KEYS}


NOMINAL = nominal_values()


def _cases() -> dict[str, Case]:
    cases = {}
    for d in DISTRIBUTIONS:
        cases[f"pad_vertical_{d}"] = Case(f"pad_vertical_{d}", "pad.stiffness_z", d, LABELS[d])
        cases[f"cam_vertical_{d}"] = Case(f"cam_vertical_{d}", "cam.stiffness_z", d, LABELS[d])
    for d in ("uniform", "normal"):
        cases[f"pad_lateral_{d}"] = Case(f"pad_lateral_{d}", "pad.stiffness_y", d, LABELS[d])
    high = HIGH_FACTOR * NOMINAL["pad.stiffness_y"]
    cases["pad_lateral_lognormal_high"] = Case(
        "pad_lateral_lognormal_high", "pad.stiffness_y", "lognormal",
        f"log-normal, {HIGH_FACTOR:g}x mean", mean=high,
        note=f"paper Figure 9: the log-normal lateral stiffness is 'given higher values'; here "
             f"its mean is {HIGH_FACTOR:g} x the nominal {NOMINAL['pad.stiffness_y']:.3g} N/m")
    cases["pad_lateral_lognormal"] = Case(
        "pad_lateral_lognormal", "pad.stiffness_y", "lognormal", "log-normal, nominal mean",
        note="control: log-normal at the nominal mean (not in the paper)")
    cases["nominal"] = Case("nominal", "pad.stiffness_z", "normal", "homogeneous (nominal)",
                            cv=NOMINAL_CV, samples=NOMINAL_SAMPLES,
                            note="reference: every pad at its nominal value (CV 1e-6)")
    return cases


CASES = _cases()


def probe_position(length: float) -> float:
    """The probe: the middle of the recorded line (250 m for the paper's 500 m)."""
    return float(length) / 2.0


RUN_IN = 30.0  # m, the package default (DEFAULT_CONFIG): not written into the TOML


def case_toml(case: Case | str, length: float = 500.0, run_in: float = RUN_IN) -> str:
    """The run configuration (TOML) of a case on a line of `length` m after `run_in` m (the
    run-in is written only when it differs from the package default of 30 m)."""
    c = CASES[case] if isinstance(case, str) else case
    what = {"pad.stiffness_z": "rail-pad vertical stiffness",
            "pad.stiffness_y": "rail-pad lateral stiffness",
            "cam.stiffness_z": "CA-mortar vertical stiffness"}[c.key]
    mean = f"mean = {c.mean!r}\n" if c.mean is not None else ""
    lines = [
        f"# vtcd study, paper Section 4.1, case {c.name}: {what} {c.label}, CV {c.cv:g}",
        "# (eq. 18: same 1 %/99 % quantiles as the normal), independent pads, smooth track,",
        "# 300 km/h. Written by `vtcd study configs`; run with",
        f"#   vtcd ensemble {c.name}.toml -n {c.samples or 200} --batch 16 -o {c.name}.zarr",
    ]
    if c.note:
        lines.append(f"# {c.note}")
    return "\n".join(lines) + f"""
[line]
length = {float(length)!r}
{f"run_in = {float(run_in)!r}" + chr(10) if float(run_in) != RUN_IN else ""}
[run]
speed = {SPEED!r}
seed = {SEED}

[irregularity]
spectrum = "none"

[random."{c.key}"]
distribution = "{c.distribution}"
cv = {c.cv!r}
correlation_length = 0.0
{mean}
[record]
every = 10
probes = [{probe_position(length)!r}]
"""


# --------------------------------------------------------------------------------------------
# Responses
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Response:
    """A response variable of the stores, the selection along its other dimensions, and how it
    is shown (label, display unit and the factor from SI to it)."""

    name: str
    variable: str
    label: str
    unit: str
    scale: float
    select: Mapping = field(default_factory=dict)
    probe: bool = False

    def selection(self, ds) -> dict:
        """The selection in `ds` (JSON-able; :func:`selection_for_xarray` makes it usable).

        A probe response: the store's exact label of the middle probe, and the records of the
        vehicle's passage over it (``time`` from ``t0`` to ``t1``: the car-body centre within
        ``PASSAGE_HALF`` m of the probe, which holds all four wheelsets with a 2.5 m margin;
        the speed is constant, so the times are those of every sample).
        """
        sel = dict(self.select)
        if self.probe:
            probes = np.asarray(ds["probe"].values, dtype=float)
            want = probe_position(float(ds.attrs.get("length_m", 2 * probes.mean())))
            p = float(probes[int(np.argmin(abs(probes - want)))])
            sel["probe"] = p
            x = np.asarray(ds["vehicle_position"].isel(sample=0).values, dtype=float)
            t = np.asarray(ds["time"].values, dtype=float)
            inside = np.flatnonzero(abs(x - p) <= PASSAGE_HALF)
            if inside.size >= 2:
                sel["time"] = {"start": float(t[inside[0]]), "stop": float(t[inside[-1]])}
        return sel


def selection_for_xarray(sel: Mapping) -> dict:
    """A response's JSON selection as ``.sel`` arguments (a time range as a slice)."""
    return {k: slice(v["start"], v["stop"]) if isinstance(v, Mapping) else v
            for k, v in sel.items()}


PASSAGE_HALF = 12.5  # m: half the span of the probe records kept (wheelsets at +-10 m)
WHEEL = {"wheelset": 1, "side": "right"}
RESPONSES = {
    "wheel_rail_force_z": Response("wheel_rail_force_z", "wheel_rail_force_z",
                                   "wheel-rail vertical force", "kN", 1e-3, WHEEL),
    "rail_displacement_z": Response("rail_displacement_z", "rail_displacement_z",
                                    "rail vertical displacement under the wheel", "mm", 1e3,
                                    WHEEL),
    "probe_rail_displacement_z": Response("probe_rail_displacement_z",
                                          "probe_rail_displacement_z",
                                          "rail vertical displacement at the probe (passage)",
                                          "mm", 1e3,
                                          {"side": "right"}, probe=True),
    "probe_slab_displacement_z": Response("probe_slab_displacement_z",
                                          "probe_slab_displacement_z",
                                          "track-slab vertical displacement at the probe "
                                          "(passage)", "mm", 1e3, {"side": "right"},
                                          probe=True),
    "wheel_rail_force_y": Response("wheel_rail_force_y", "wheel_rail_force_y",
                                   "wheel-rail lateral force (towards the field side)", "kN",
                                   1e-3, WHEEL),
    "rail_displacement_y": Response("rail_displacement_y", "rail_displacement_y",
                                    "rail lateral displacement under the wheel (+ field side)",
                                    "mm", 1e3, WHEEL),
}
VERTICAL = ("wheel_rail_force_z", "rail_displacement_z", "probe_rail_displacement_z",
            "probe_slab_displacement_z")


# --------------------------------------------------------------------------------------------
# Figures: which cases, which responses
# --------------------------------------------------------------------------------------------

PAD_Z = tuple(f"pad_vertical_{d}" for d in DISTRIBUTIONS)
PAD_Y = ("pad_lateral_uniform", "pad_lateral_normal", "pad_lateral_lognormal_high",
         "pad_lateral_lognormal")
CAM_Z = tuple(f"cam_vertical_{d}" for d in DISTRIBUTIONS)
FIGURES = {  # name -> (cases, responses, what it shows)
    "figure6": (PAD_Z, VERTICAL, ("mean PDFs of vertical responses, random rail-pad vertical "
                                 "stiffness")),
    "figure7": (PAD_Z, ("wheel_rail_force_z",), ("entropy of the wheel-rail vertical force per "
                                                "sample and its running mean")),
    "figure8": (PAD_Y, ("wheel_rail_force_y", "rail_displacement_y"),
                ("mean PDFs of lateral responses, random rail-pad lateral stiffness (and "
                "Figure 9)")),
    "figure9": (PAD_Y, (), "rail-pad lateral stiffness of one pad over the samples"),
    "figure10": (PAD_Y + ("pad_vertical_normal", "nominal"),
                 ("rail_displacement_z", "probe_rail_displacement_z", "wheel_rail_force_z"),
                 "vertical responses under random rail-pad lateral stiffness"),
    "figure11": (CAM_Z + ("pad_vertical_normal", "nominal"), VERTICAL,
                 "mean PDFs of vertical responses, random CAM vertical stiffness"),
}


# --------------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------------


def case_statistics(store: str | Path, response: Response):
    """:func:`vtcd.stats.response_statistics` of one response of one store (its selection in
    the result's attributes); the same numbers as ``response_statistics(open_store(store),
    variable, select=...)``."""
    from vtcd.stats import open_store, response_statistics

    ds = open_store(store)
    sel = response.selection(ds)
    sub = ds[[response.variable, "run_status"]].sel(selection_for_xarray(sel)).load()
    res = response_statistics(sub, response.variable)
    res.attrs["selection"] = ", ".join(
        f"{k}={v['start']:.4g}..{v['stop']:.4g} s" if isinstance(v, Mapping) else f"{k}={v}"
        for k, v in sel.items())
    res.attrs["selection_json"] = json.dumps(sel)
    ds.close()
    return res


def response_summary(res, response: Response) -> dict:
    """:func:`vtcd.stats.summarize` plus the response's level and spread, the entropy in the
    display unit and unit-free convergence counts."""
    from vtcd.stats import convergence_count, summarize

    s = summarize(res)
    running = res["running_mean_entropy"].values
    final = float(running[-1])
    shift = math.log(response.scale)  # H(c x) = H(x) + ln c
    h_disp = s["mean_entropy_nat"] + shift
    final_disp = final + shift
    s.update({
        "select": json.loads(res.attrs["selection_json"]),
        "display_unit": response.unit,
        "mean_entropy_nat_display_unit": h_disp,
        "mean_response": float(np.nanmean(res["response_mean"].values)),
        "mean_response_std": float(np.nanmean(res["response_std"].values)),
        "convergence_n_samples_display_unit": int(convergence_count(
            running + shift, s["convergence_rtol"])),
        "convergence_abs_tol_nat": ABS_TOL_NAT,
        "convergence_n_samples_abs": int(convergence_count(
            running, ABS_TOL_NAT / abs(final) if final else math.inf)),
        "entropy_range_nat": [float(np.nanmin(res["entropy"].values)),
                              float(np.nanmax(res["entropy"].values))],
        "final_running_mean_entropy_nat_display_unit": final_disp,
    })
    return s


def relative_differences(by_case: Mapping[str, dict], pairs: Sequence[tuple[str, str]]) -> dict:
    """Mean-entropy differences: in nats, relative to |H_b| in SI and in the display unit, and
    as the ratio of the responses' scales exp(dH)."""
    out = {}
    for a, b in pairs:
        if a not in by_case or b not in by_case:
            continue
        ha, hb = by_case[a]["mean_entropy_nat"], by_case[b]["mean_entropy_nat"]
        da, db = (by_case[a]["mean_entropy_nat_display_unit"],
                  by_case[b]["mean_entropy_nat_display_unit"])
        out[f"{a} vs {b}"] = {
            "dH_nat": ha - hb,
            "relative_SI": (ha - hb) / abs(hb),
            "relative_display_unit": (da - db) / abs(db),
            "scale_ratio_exp_dH": math.exp(ha - hb),
            "std_ratio": by_case[a]["mean_response_std"] / by_case[b]["mean_response_std"],
        }
    return out


def field_summary(store: str | Path, key: str, at: float | None = None) -> dict:
    """The drawn field of `key` over all samples and pads (mean, std, CV, 1 %/99 %
    quantiles) and, with `at` (m), the values of the pad nearest `at` per sample."""
    import xarray as xr

    var = key.replace(".", "_")
    with xr.open_zarr(store) as ds:
        v = np.asarray(ds[var].values, dtype=float)
        x = np.asarray(ds["x_pad"].values, dtype=float)
        desc = ds[var].attrs.get("description", "")
    flat = v[np.isfinite(v)]
    out = {"key": key, "description": desc, "mean": float(flat.mean()),
           "std": float(flat.std()), "cv": float(flat.std() / flat.mean()),
           "q01": float(np.quantile(flat, 0.01)), "q99": float(np.quantile(flat, 0.99)),
           "min": float(flat.min()), "max": float(flat.max())}
    if at is not None:
        j = int(np.argmin(abs(x - at)))
        out["pad"] = j
        out["pad_x"] = float(x[j])
        out["pad_values"] = v[:, j].tolist()
    return out


def _pairs(cases) -> list[tuple[str, str]]:
    pairs = []
    for group in (PAD_Z, CAM_Z, PAD_Y[:3]):
        g = [c for c in group if c in cases]
        pairs += [(g[i], g[j]) for i in range(len(g)) for j in range(i + 1, len(g))]
    if "pad_lateral_lognormal_high" in cases and "pad_lateral_lognormal" in cases:
        pairs.append(("pad_lateral_lognormal_high", "pad_lateral_lognormal"))
    for c in cases:
        if c != "nominal" and "nominal" in cases:
            pairs.append((c, "nominal"))
    return pairs


def _influence(by_case: Mapping[str, dict]) -> dict:
    """Per case: the response's mean spread (std over time), and that spread in excess of the
    homogeneous track's (sqrt(std^2 - std_nominal^2)) relative to the mean level."""
    out = {}
    nom = by_case.get("nominal")
    for c, s in by_case.items():
        d = {"mean_response": s["mean_response"], "mean_response_std": s["mean_response_std"],
             "relative_std": s["mean_response_std"] / abs(s["mean_response"])
             if s["mean_response"] else math.nan}
        if nom is not None:
            excess2 = s["mean_response_std"] ** 2 - nom["mean_response_std"] ** 2
            d["excess_std_over_nominal"] = math.sqrt(excess2) if excess2 > 0 else 0.0
            d["std_ratio_to_nominal"] = s["mean_response_std"] / nom["mean_response_std"]
            d["mean_shift_relative_to_nominal"] = (s["mean_response"] - nom["mean_response"]) \
                / abs(nom["mean_response"])
        out[c] = d
    return out


def _plain(value):
    """JSON fallback for the summaries: the package's plain values, else the text."""
    from vtcd.plain import plain

    out = plain(value)
    return str(value) if out is value else out


def write_configs(folder: str | Path, length: float = 500.0) -> list[Path]:
    """Write every case's TOML into `folder` (the files of ``examples/section41/``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, case in CASES.items():
        p = folder / f"{name}.toml"
        p.write_text(case_toml(case, length))
        paths.append(p)
    return paths
