"""The paper's Section 4.2: estimating the rail-pad stiffness distribution (Figures 12-15).

Cases: normal pads (4e7 N/m) with CV 0.05, 0.10 and 0.20 on a TB/T 3352 irregularity with a fixed
seed (Figure 12). Figure 13 sets the rail displacement under wheelset 1 for uniform pads
Z(t | Omega), for the true field Z(t | X) and the range of the generator's samples Z(t | M_X).
Figures 14 (from rail displacement) and 15 (from wheel-rail force) compare, per CV, the assumed
(true) PDF with: the paper's method fed the true CV, the paper's method fed a wrong CV (0.10 for
the 0.05 and 0.20 cases, 0.20 for the 0.10 case), the per-pad map method and simulation-based
inference (one bank of prior simulations serves all three cases: they differ only in the
truth); with the entropy differences H(estimate) - H(assumed) in nats (the paper reports 0.002,
0.01 and 0.008).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vtcd.estimation.api import estimate
from vtcd.estimation.check import pdf_metrics
from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import Channel, Measured
from vtcd.fields import make_marginal

CVS = (0.05, 0.10, 0.20)
WRONG_CV = {0.05: 0.10, 0.10: 0.20, 0.20: 0.10}
PAPER_ENTROPY_DIFFERENCE = {0.05: 0.002, 0.10: 0.01, 0.20: 0.008}   # Section 4.2, Fig. 14
SEED = 42
MEAN = 4.0e7
ZOOM_LENGTH = 20.0  # m: the stretch Figure 13 also shows close up


def case_settings(length: float, cv: float) -> list[str]:
    return [f"line.length={length:g}", f"run.seed={SEED}", f"pad.stiffness_z={MEAN:g}",
            f"random.pad.stiffness_z.cv={cv:g}", "random.pad.stiffness_z.correlation_length=0"]


def measure(length: float, cv: float, config=None):
    """The 'measurement' of one case: the true field and the run's Dataset. ``config``: a run
    configuration file (e.g. examples/section42/base.toml) under the case's settings."""
    fw = build_forward(load_config(config, case_settings(length, cv)))
    field = fw.truth_fields()["pad.stiffness_z"][0]
    ds = fw.simulate("pad.stiffness_z", field[None]).isel(sample=0)
    return fw, field, ds


def as_measured(ds, variable: str) -> Measured:
    chans = [Channel(variable, w, s) for w in (1, 2, 3, 4) for s in ("left", "right")]
    values = {c.name: np.asarray(ds[variable].sel(wheelset=c.wheelset, side=c.side).values,
                                 float) for c in chans}
    return Measured(np.asarray(ds["vehicle_position"].values, float), values, chans, "section42")


def figure13(length: float, folder, n_samples: int = 8, config=None) -> Path:
    """Rail displacement under wheelset 1 (left): Z(t|Omega), Z(t|X), range of Z(t|M_X)."""
    from vtcd.estimation.paper import draw_generator, generator_table
    from vtcd.plotting import pyplot, save_figure

    fw, field, ds = measure(length, 0.20, config)
    uniform = fw.simulate("pad.stiffness_z", np.full((1, field.size), MEAN)).isel(sample=0)
    gen = draw_generator(fw, "pad.stiffness_z", generator_table(fw, "pad.stiffness_z"),
                         n_samples, SEED + 1)
    many = fw.simulate("pad.stiffness_z", gen)
    sel = dict(wheelset=1, side="left")
    x = ds["vehicle_position"].values
    curves = {"Z(t|Omega)": uniform["rail_displacement_z"].sel(**sel).values * 1e3,
              "Z(t|X), CV 0.20": ds["rail_displacement_z"].sel(**sel).values * 1e3}
    mx = many["rail_displacement_z"].sel(**sel).values * 1e3
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.6))
    zoom = (x >= x[x.size // 2] - ZOOM_LENGTH / 2) & (x <= x[x.size // 2] + ZOOM_LENGTH / 2)
    for ax, keep in zip(axes, (np.ones_like(zoom), zoom)):
        ax.fill_between(x[keep], mx.min(axis=0)[keep], mx.max(axis=0)[keep], color="0.8",
                        label=f"Z(t|M_X) range, {n_samples} samples")
        for label, z in curves.items():
            ax.plot(x[keep], z[keep], lw=0.8, label=label)
        ax.set(xlabel="car-body position x (m)", ylabel="rail displacement (mm)")
    axes[0].set_title("Figure 13: rail vertical displacement, wheelset 1 left")
    axes[1].set_title(f"the middle {ZOOM_LENGTH:g} m", fontsize=9)
    axes[0].legend(fontsize=8, ncol=3)
    fig.tight_layout()
    return save_figure(fig, Path(folder) / "figure13.png")


def estimate_figure(variable: str, length: float, folder, n_samples: int = 16,
                    segments: int = 8, cache_dir=None, config=None,
                    sbi_simulations: int | None = 256) -> dict:
    """Figure 14 (rail_displacement_z) or 15 (wheel_rail_force_z): estimates per CV."""
    from vtcd.plotting import pyplot, save_figure

    folder = Path(folder)
    number = 14 if variable == "rail_displacement_z" else 15
    summary = {}
    plt = pyplot()
    fig, axes = plt.subplots(1, len(CVS), figsize=(12, 3.6))
    for ax, cv in zip(axes, CVS):
        _, field, ds = measure(length, cv, config)
        m = as_measured(ds, variable)
        base = case_settings(length, cv)
        runs = {"paper, true CV": dict(method="paper", generator_cv=cv),
                f"paper, CV {WRONG_CV[cv]:g}": dict(method="paper", generator_cv=WRONG_CV[cv]),
                "map": dict(method="map")}
        if sbi_simulations:
            runs["sbi"] = dict(method="sbi", n_simulations=sbi_simulations)
        truth = make_marginal("normal", MEAN, cv)
        grid = np.linspace(truth.ppf(1e-4), truth.ppf(1 - 1e-4), 300)
        ax.plot(grid / 1e6, truth.pdf(grid) * 1e6, "k", lw=2, label="assumed")
        summary[cv] = {"field_mean": float(field.mean()),
                       "field_cv": float(field.std() / field.mean()),
                       "paper_entropy_difference": PAPER_ENTROPY_DIFFERENCE[cv]}
        for label, kw in runs.items():
            extra = {"n_samples": n_samples, "segments": segments, "diagnose": False} \
                if kw["method"] == "paper" else {}
            res = estimate(m, config, assignments=base, cache_dir=cache_dir, **kw, **extra)
            met = pdf_metrics(res.arrays["pdf_x"], res.arrays["pdf"], truth)
            summary[cv][label] = {"mean": res.values["mean"], "cv": res.values["cv"],
                                  "mean_interval_90": res.values["mean_interval_90"],
                                  "cv_interval_90": res.values["cv_interval_90"], **met,
                                  "n_simulations": res.values["n_simulations"],
                                  "wall_time_s": res.values["wall_time_s"]}
            ax.plot(np.asarray(res.arrays["pdf_x"]) / 1e6, np.asarray(res.arrays["pdf"]) * 1e6,
                    lw=1, label=f"{label} (dH {met['entropy_difference']:+.3f})")
        ax.set(title=f"CV {cv:g}", xlabel="pad stiffness (MN/m)", ylabel="PDF (1/(MN/m))")
        ax.legend(fontsize=6)
    fig.suptitle(f"Figure {number}: estimated vs assumed PDF from {variable}")
    save_figure(fig, folder / f"figure{number}.png")
    (folder / f"figure{number}.json").write_text(json.dumps(summary, indent=2))
    return summary


def sbi_cases(length: float, config=None, n_simulations: int = 256, cache_dir=None,
              rounds: int = 1) -> dict:
    """The sbi estimate of each Section 4.2 case from each variable (one bank serves all six:
    the cases differ only in the truth; each further round simulates 128 members of its own)."""
    out = {}
    for cv in CVS:
        _, field, ds = measure(length, cv, config)
        truth = make_marginal("normal", MEAN, cv)
        for variable in ("rail_displacement_z", "wheel_rail_force_z"):
            res = estimate(as_measured(ds, variable), config,
                           assignments=case_settings(length, cv), method="sbi",
                           n_simulations=n_simulations, cache_dir=cache_dir, rounds=rounds)
            v = res.values
            out[f"cv {cv:g}, {variable}"] = {
                **{k: v[k] for k in ("family", "mean", "mean_interval_90", "cv",
                                     "cv_interval_90", "n_simulations", "n_new_simulations",
                                     "features_outside_bank", "round_regions",
                                     "correlation_length", "correlation_length_interval_90",
                                     "wall_time_s")},
                "field_mean": float(field.mean()), "field_cv": float(field.std() / field.mean()),
                **pdf_metrics(res.arrays["pdf_x"], res.arrays["pdf"], truth)}
    return out
