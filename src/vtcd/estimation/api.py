"""``estimate(measured, config, ...)``: the public entry point of track-state estimation.

Methods:

* ``map`` (default): per-pad stiffness map by Gauss-Newton on the coupled model
  (:mod:`vtcd.estimation.padmap`), then theta from the map (:mod:`vtcd.estimation.hierarchical`).
* ``paper``: the paper's Section 3 method (:mod:`vtcd.estimation.paper`).
* ``sbi``: simulation-based inference over theta on a reusable bank of prior simulations
  (:mod:`vtcd.estimation.sbi`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError
from vtcd.estimation.forward import TARGETS, build_forward, load_config
from vtcd.estimation.measured import Measured, read_measured

METHODS = ("map", "paper", "sbi")
DEFAULT_CACHE = Path(".vtcd-cache") / "estimate"


@dataclass
class EstimateResult:
    method: str
    target: str
    values: dict                               # the result fields (JSON-ready)
    arrays: dict = field(default_factory=dict)  # per-pad and pdf arrays

    def as_dict(self) -> dict:
        out = dict(self.values)
        out.update({k: np.asarray(v).tolist() for k, v in self.arrays.items()})
        return out

    def to_dataset(self):
        import json

        import xarray as xr

        a = self.arrays
        var = self.target.replace(".", "_")
        data = {"pdf": (("pdf_x",), a["pdf"], {"units": "m/N", "long_name":
                                                  f"estimated PDF of {self.target}"})}
        coords = {"pdf_x": ("pdf_x", a["pdf_x"], {"units": "N/m"})}
        if var in a:
            coords["pad_x"] = ("pad", a["pad_x"], {"units": "m", "long_name": "pad position"})
            data[var] = (("pad",), a[var], {"units": "N/m", "long_name": f"{self.target} map"})
            data[var + "_std"] = (("pad",), a[var + "_std"],
                                  {"units": "N/m", "long_name": "posterior standard deviation"})
        attrs = {}
        for k, v in self.values.items():
            attrs[k] = json.dumps(v) if isinstance(v, (dict, list, tuple)) or v is None else v
        return xr.Dataset(data, coords=coords, attrs=attrs)


def prepare(measured, config=None, assignments=(), channels=None):
    """The forward model of the configuration and the measured channels to use."""
    cfg = load_config(config, assignments)
    fw = build_forward(cfg)
    m = measured if isinstance(measured, Measured) else read_measured(measured, fw.speed)
    if channels:
        m = m.select(channels)
    return fw, m


def estimate(measured, config=None, *, assignments=(), channels=None, method: str = "map",
             noise=None, target: str = "pad.stiffness_z", cache_dir=DEFAULT_CACHE,
             progress=None, **options) -> EstimateResult:
    """Estimate the distribution of ``target`` along the line from a measured record."""
    if method not in METHODS:
        raise VtcdError(f"--method {method!r}: use one of {', '.join(METHODS)}")
    if target not in TARGETS:
        raise VtcdError(f"--target {target!r}: use one of {', '.join(TARGETS)}")
    t0 = time.perf_counter()
    fw, m = prepare(measured, config, assignments, channels)
    if method == "map":
        res = _map_method(fw, m, target, noise, cache_dir, progress, **options)
    elif method == "sbi":
        from vtcd.estimation.sbi import sbi_method

        res = sbi_method(fw, m, target, noise=noise, cache_dir=cache_dir, progress=progress,
                         **options)
    else:
        from vtcd.estimation.paper import paper_method

        res = paper_method(fw, m, target, noise=noise, progress=progress,
                           cache_dir=cache_dir, **options)
    res.values["wall_time_s"] = round(time.perf_counter() - t0, 2)
    res.values["channels"] = [c.name for c in m.channels]
    return res


def _map_method(fw, m, target, noise, cache_dir, progress, **options):
    from vtcd.estimation.hierarchical import (estimate_theta, estimate_theta_information,
                                              field_posterior)
    from vtcd.estimation.padmap import MapProblem, MapSettings, estimate_map

    if target == "cam.stiffness_z":
        # the CAM acts through the slab: a wider influence window and an adaptive damping
        # (see vtcd.estimation.padmap); the far-field check keeps its default (on 30 m lines
        # it leaves out 0-1 % of the displacement records and 1-11 % of the force records and
        # moves mean, CV and map by tenths of a per cent; of two 60 m force maps one is
        # closer with it, in half the simulations: docs/section42/results.md)
        options = {"window": (-9.0, 16.0), "damping_change": 10.0, "max_iter": 8, **options}
    settings = MapSettings(**options)
    prob = MapProblem(fw, target, m, sigma=noise, settings=settings, cache_dir=cache_dir,
                      progress=progress)
    pm = estimate_map(prob)
    if target == "cam.stiffness_z":
        # through the slab the data do not resolve each CAM value: theta from the map's
        # likelihood in information form, not from moments (vtcd.estimation.hierarchical)
        k = pm.stiffness
        sd = np.sqrt(np.diag(pm.cov_likelihood) * np.mean(k**2))
        Hk, bk = pm.stiffness_information()
        th = estimate_theta_information(k, Hk, bk, pm.pad_x, fw.pad_spacing, sd)
        # the reported map: each value's posterior with theta as the field's prior
        pad_k, pad_sd = field_posterior(Hk, bk, pm.pad_x, th)
        map_note = "per-pad posterior with the estimated theta as the field's prior"
    else:
        th = estimate_theta(pm.stiffness, pm.cov_likelihood, pm.pad_x, fw.pad_spacing)
        pad_k, pad_sd = pm.stiffness, pm.stiffness_std
        map_note = "Gauss-Newton map (weak prior around the configuration's value)"
    var = target.replace(".", "_")
    values = {"method": "map", "target": target, "family": th.family,
              "family_probabilities": th.family_probabilities, "mean": th.mean, "cv": th.cv,
              "correlation_length": th.correlation_length,
              "mean_interval_90": list(th.mean_interval_90),
              "cv_interval_90": list(th.cv_interval_90),
              "correlation_length_interval_90": list(th.correlation_length_interval_90),
              "moments": "mean and cv: the estimated distribution's own mean and std / mean; "
                         "mean_eq18 and cv_eq18: the eq.-18 parameters of its family (as a "
                         "[random] table gives them; equal for a normal)",
              "mean_eq18": th.mean_eq18, "cv_eq18": th.cv_eq18,
              "mean_eq18_interval_90": list(th.mean_eq18_interval_90),
              "cv_eq18_interval_90": list(th.cv_eq18_interval_90), "naive_cv": th.naive_cv,
              "noise_sigma": pm.sigma, "n_simulations": pm.n_simulations,
              "iterations": pm.iterations, "history": pm.history,
              "n_pads": int(pm.pad_x.size), "map": map_note,
              "predictive_check": predictive_check(pm),
              "prior": {"centre": prob.k0, "sd_ln": settings.prior_sd},
              "diagnostics": prior_notes(fw, target, prob.k0) + list(th.notes)}
    arrays = {"pdf_x": th.pdf_x, "pdf": th.pdf, "pad_x": pm.pad_x, var: pad_k,
              var + "_std": pad_sd}
    return EstimateResult("map", target, values, arrays)


def prior_notes(fw, target: str, centre: float) -> list[str]:
    """What the map method takes from the configuration's [random] tables, in words: the
    target's table only through its mean (the start and the prior's centre); other tables are
    not simulated (the forward model keeps their keys at the nominal values)."""
    notes = []
    for table in fw.config.random:
        spec = table.spec()
        if table.key == target:
            shape = ", ".join(f"{k} {spec[k]:g}" if isinstance(spec[k], float) else
                              f"{k} {spec[k]}" for k in spec if k != "mean")
            notes.append(f'CONFIG\'s [random."{target}"] table ({shape}) is the prior only '
                         f"through its mean {centre:.4g} N/m (the start and the centre of the "
                         "weak per-pad prior, sd 1 in ln k); the map is fitted pad by pad and "
                         "the distribution estimated from it, so the table's family, CV and "
                         "correlation length do not enter --method map")
        else:
            notes.append(f'CONFIG\'s [random."{table.key}"] table is not simulated by the '
                         f"estimator: {table.key} stays at its nominal value")
    return notes


def predictive_check(pm) -> dict:
    """Residual RMS per variable: against the uniform-pad response Z(t | Omega) and against
    the fitted map's response; with the estimated noise, the fit should leave only the noise."""
    out = {}
    by_var: dict[str, list] = {}
    for name in pm.measured:
        by_var.setdefault(name.rsplit("_w", 1)[0], []).append(name)
    for var, names in by_var.items():
        y = np.concatenate([pm.measured[n] for n in names])
        z0 = np.concatenate([pm.baseline[n] for n in names])
        zf = np.concatenate([pm.fitted[n] for n in names])
        out[var] = {"rms_vs_uniform_pads": float(np.sqrt(np.mean((y - z0) ** 2))),
                    "rms_vs_map": float(np.sqrt(np.mean((y - zf) ** 2))),
                    "noise_sigma": float(pm.sigma[var]),
                    "explained_fraction": float(1 - np.var(y - zf) / max(np.var(y - z0),
                                                                         1e-300))}
    return out
