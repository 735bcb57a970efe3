"""Statistics of responses over an ensemble of random-track samples (paper Section 4.1).

Per sample (one simulation with its own random track), the values of a response (e.g. the
wheel-rail vertical force over time) give:

* a PDF by Gaussian kernel density estimation on a grid common to all samples (a fast binned
  KDE by default, or ``scipy.stats.gaussian_kde``), and the statistical mean PDF over the
  samples (paper Figure 6);
* the coefficient of variation CV = sigma / mu of the values (eq. 19);
* the differential entropy H = E[-ln p(z)] in nats (eq. 20), and its running mean against the
  number of samples (paper Figure 7b), with the number of samples after which it stays within
  1 % of its final value.

Entropy estimators (``estimator``):

* ``"resubstitution"`` (default): H = -(1/n) sum_i ln p_hat(z_i) over the sample's own points,
  the direct Monte-Carlo reading of the expectation in eq. 20. For a normal it is unbiased to
  O(h^4 / sigma^4) (the kernel's widening nearly cancels between the two terms).
* ``"integral"``: H = -integral p_hat ln p_hat dz on the grid, the entropy of the smoothed
  density; it is larger than the true entropy by about (1/2) ln(1 + h^2/sigma^2) for a normal.

A differential entropy depends on the unit of the values (H shifts by ln c when the values are
multiplied by c): results are in nats for the values in their stored SI unit.

The arrays API works on a 2-D array ``(n_samples, n_points)`` or a list of 1-D arrays;
:func:`response_statistics` works on an xarray Dataset / DataArray with a ``sample`` dimension.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal
from scipy import stats as sstats

from vtcd.errors import VtcdError

ESTIMATORS = ("resubstitution", "integral")
KDE_METHODS = ("binned", "scipy")
_TINY = 1e-300

__all__ = [
    "ESTIMATORS", "KDE_METHODS", "ResponseStatistics", "bandwidth_rule", "common_grid",
    "kde_on_grid", "entropy_from_kde", "entropy_kde", "coefficient_of_variation", "running_mean",
    "convergence_count", "response_pdfs", "response_statistics", "summarize", "open_store",
]


# --------------------------------------------------------------------------------------------
# Single-sample pieces
# --------------------------------------------------------------------------------------------


def _finite(values) -> np.ndarray:
    v = np.asarray(values, dtype=float).ravel()
    return v[np.isfinite(v)]


def _spread(v: np.ndarray) -> float:
    return float(v.max() - v.min()) if v.size else 0.0


def bandwidth_rule(values, rule="scott") -> float:
    """Kernel standard deviation h in the values' unit.

    "scott": h = s n^(-1/5); "silverman": h = s (3 n / 4)^(-1/5) (the rules of
    ``scipy.stats.gaussian_kde`` in 1-D, s the sample standard deviation); a number: h itself.
    """
    if not isinstance(rule, str):
        h = float(rule)
        if not (np.isfinite(h) and h > 0):
            raise VtcdError(f"bandwidth={rule!r} must be a positive number in the values' unit, "
                            "or 'scott' / 'silverman'")
        return h
    v = _finite(values)
    if v.size < 2:
        return math.nan
    s = float(np.std(v, ddof=1))
    if rule == "scott":
        return s * v.size ** (-0.2)
    if rule == "silverman":
        return s * (0.75 * v.size) ** (-0.2)
    raise VtcdError(f"bandwidth={rule!r}: use 'scott', 'silverman' or a positive number")


def common_grid(samples: Sequence[np.ndarray], bandwidths, n_grid: int = 512,
                points_per_bandwidth: float = 8.0, max_points: int = 2**17) -> np.ndarray:
    """A uniform grid covering every sample's KDE (data range +- 5 h), fine enough for all.

    Its spacing is at most min(h) / points_per_bandwidth, so that the binned KDE is accurate;
    at least n_grid points, at most max_points (a warning says when that caps the spacing).
    """
    h = np.asarray(bandwidths, dtype=float)
    ok = np.isfinite(h) & (h > 0)
    if not np.any(ok):
        raise VtcdError("no sample has two or more distinct finite values: no PDF can be estimated")
    lo = min(float(s.min()) - 5 * hi for s, hi, k in zip(samples, h, ok) if k)
    hi_ = max(float(s.max()) + 5 * hj for s, hj, k in zip(samples, h, ok) if k)
    need = int(math.ceil((hi_ - lo) / (h[ok].min() / points_per_bandwidth))) + 1
    if need > max_points:
        warnings.warn(f"KDE grid capped at {max_points} points (needed {need}): the samples' "
                      "spreads differ widely; the narrowest PDFs are under-resolved", stacklevel=2)
    return np.linspace(lo, hi_, int(min(max(n_grid, need), max_points)))


def kde_on_grid(values, grid, bandwidth: float, method: str = "binned") -> np.ndarray:
    """Gaussian KDE of the values with kernel std `bandwidth`, evaluated on a uniform grid.

    "binned": linear binning onto the grid and convolution with the sampled, normalised kernel
    (sum(pdf) * spacing = 1); "scipy": ``scipy.stats.gaussian_kde`` (exact, O(n * grid)).
    """
    v, grid = _finite(values), np.asarray(grid, dtype=float)
    if method == "scipy":
        kde = sstats.gaussian_kde(v, bw_method=bandwidth / np.std(v, ddof=1))
        return kde(grid)
    if method != "binned":
        raise VtcdError(f"method={method!r}: use one of {', '.join(KDE_METHODS)}")
    d = grid[1] - grid[0]
    pos = (v - grid[0]) / d
    i = np.clip(np.floor(pos).astype(np.int64), 0, grid.size - 2)
    frac = np.clip(pos - i, 0.0, 1.0)
    counts = np.bincount(i, 1.0 - frac, grid.size) + np.bincount(i + 1, frac, grid.size)
    half = int(min(math.ceil(6.0 * bandwidth / d), grid.size))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * d / bandwidth) ** 2)
    kernel /= kernel.sum() * d
    pdf = signal.fftconvolve(counts, kernel, mode="same") / v.size
    return np.maximum(pdf, 0.0)


def entropy_from_kde(values, grid, pdf, estimator: str = "resubstitution") -> float:
    """Eq. 20, H = E[-ln p], in nats from a KDE on a grid (see the module text for the two)."""
    if estimator == "resubstitution":
        p = np.interp(_finite(values), grid, pdf)
        return float(-np.mean(np.log(np.maximum(p, _TINY))))
    if estimator == "integral":
        d = grid[1] - grid[0]
        p = pdf[pdf > 0]
        return float(-np.sum(p * np.log(p)) * d)
    raise VtcdError(f"estimator={estimator!r}: use one of {', '.join(ESTIMATORS)}")


def entropy_kde(values, bandwidth="scott", estimator: str = "resubstitution",
                method: str = "binned", n_grid: int = 512) -> float:
    """Differential entropy (eq. 20, nats) of one sample of values by Gaussian KDE."""
    v = _finite(values)
    h = bandwidth_rule(v, bandwidth)
    grid = common_grid([v], [h], n_grid)
    if method == "scipy" and estimator == "resubstitution":
        kde = sstats.gaussian_kde(v, bw_method=h / np.std(v, ddof=1))
        return float(-np.mean(np.log(np.maximum(kde(v), _TINY))))
    return entropy_from_kde(v, grid, kde_on_grid(v, grid, h, method), estimator)


def coefficient_of_variation(values) -> float:
    """Eq. 19, CV = sigma / mu of the values (population std); NaN when the mean is 0."""
    v = _finite(values)
    mu = float(np.mean(v)) if v.size else math.nan
    return float(np.std(v)) / abs(mu) if mu else math.nan


def running_mean(x) -> np.ndarray:
    """Mean of the first n values for n = 1..len(x) (paper Figure 7b)."""
    x = np.asarray(x, dtype=float)
    return np.cumsum(x) / np.arange(1, x.size + 1)


def convergence_count(running, rtol: float = 0.01) -> int:
    """Smallest n after which the running mean stays within rtol * |final| of its final value.

    Returns len(running) when only the last value qualifies (not converged before the end).
    """
    r = np.asarray(running, dtype=float)
    if r.size == 0:
        return 0
    off = np.abs(r - r[-1]) > rtol * abs(r[-1])
    bad = np.flatnonzero(off)
    return int(bad[-1] + 2) if bad.size else 1


# --------------------------------------------------------------------------------------------
# Many samples, numpy arrays
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ResponseStatistics:
    """Per-sample KDE PDFs on a common grid, entropies (eq. 20) and CVs (eq. 19)."""

    grid: np.ndarray  # (n_grid,) values, in the response's unit
    pdf: np.ndarray  # (n_samples, n_grid), 1 / unit; NaN rows for degenerate samples
    entropy: np.ndarray  # (n_samples,) nats
    cv: np.ndarray  # (n_samples,)
    mean: np.ndarray  # (n_samples,)
    std: np.ndarray  # (n_samples,)
    bandwidth: np.ndarray  # (n_samples,) kernel std, in the unit
    n_points: np.ndarray  # (n_samples,) finite values used
    estimator: str
    method: str

    @property
    def mean_pdf(self) -> np.ndarray:
        """Statistical mean PDF over the samples (paper Figure 6)."""
        return np.nanmean(self.pdf, axis=0)

    @property
    def running_mean_entropy(self) -> np.ndarray:
        return running_mean(self.entropy[np.isfinite(self.entropy)])

    def convergence(self, rtol: float = 0.01) -> int:
        return convergence_count(self.running_mean_entropy, rtol)


def response_pdfs(samples, *, bandwidth="scott", estimator: str = "resubstitution",
                  method: str = "binned", n_grid: int = 512, grid=None) -> ResponseStatistics:
    """KDE PDF, entropy (eq. 20) and CV (eq. 19) of each sample (a row, or a 1-D array each).

    Non-finite values are dropped; a sample with fewer than two distinct values gets NaN.
    """
    if estimator not in ESTIMATORS:
        raise VtcdError(f"estimator={estimator!r}: use one of {', '.join(ESTIMATORS)}")
    rows = [_finite(s) for s in (samples if not isinstance(samples, np.ndarray) or
                                 samples.ndim > 1 else [samples])]
    if not rows:
        raise VtcdError("no samples given: pass an array (n_samples, n_points) or a list of arrays")
    h = np.array([bandwidth_rule(r, bandwidth) if _spread(r) > 0 else math.nan
                  for r in rows])
    grid = common_grid(rows, h, n_grid) if grid is None else np.asarray(grid, dtype=float)
    if np.ptp(np.diff(grid)) > 1e-9 * (grid[-1] - grid[0]):
        raise VtcdError("grid must be uniformly spaced (use numpy.linspace)")
    pdf = np.full((len(rows), grid.size), np.nan)
    ent = np.full(len(rows), np.nan)
    for k, (r, hk) in enumerate(zip(rows, h)):
        if np.isfinite(hk):
            pdf[k] = kde_on_grid(r, grid, hk, method)
            ent[k] = entropy_from_kde(r, grid, pdf[k], estimator)
    return ResponseStatistics(
        grid=grid, pdf=pdf, entropy=ent,
        cv=np.array([coefficient_of_variation(r) for r in rows]),
        mean=np.array([np.mean(r) if r.size else np.nan for r in rows]),
        std=np.array([np.std(r) if r.size else np.nan for r in rows]),
        bandwidth=h, n_points=np.array([r.size for r in rows]), estimator=estimator,
        method=method)


# --------------------------------------------------------------------------------------------
# xarray
# --------------------------------------------------------------------------------------------


def _pick_variable(data, variable):
    import xarray as xr

    if isinstance(data, xr.DataArray):
        return None, data
    if not isinstance(data, xr.Dataset):
        raise VtcdError(f"expected an xarray Dataset or DataArray, got {type(data).__name__}")
    names = [v for v in data.data_vars if v != "run_status"]
    if variable is None:
        if len(names) != 1:
            raise VtcdError(f"name the response variable: one of {', '.join(map(str, names))}")
        variable = names[0]
    if variable not in data.data_vars:
        raise VtcdError(f"no variable {variable!r} in the data: choose one of "
                        f"{', '.join(map(str, names))}")
    if not np.issubdtype(data[variable].dtype, np.number):
        numeric = [n for n in names if np.issubdtype(data[n].dtype, np.number)]
        raise VtcdError(f"{variable!r} holds {data[variable].dtype} values, not numbers: choose "
                        f"a response such as {', '.join(map(str, numeric[:6]))}")
    return data, data[variable]


def _select(da, select: Mapping):
    """Label selection (``wheelset=1``); positional for a dimension without coordinates."""
    for dim, value in dict(select).items():
        if dim not in da.dims:
            raise VtcdError(f"cannot select {dim}={value!r}: {da.name!r} has dimensions "
                            f"{', '.join(map(str, da.dims))}")
        try:
            da = da.sel({dim: value})
        except (KeyError, IndexError, TypeError, ValueError):
            labels = da[dim].values
            raise VtcdError(f"{dim}={value!r} is not a label of {dim}: choose from "
                            f"{', '.join(map(str, labels[:10]))}") from None
    return da


def _status_ok(ds, da, sample_dim: str, status_var: str) -> np.ndarray:
    n = da.sizes[sample_dim]
    if ds is None or status_var not in ds or sample_dim not in ds[status_var].dims:
        return np.ones(n, dtype=bool)
    status = ds[status_var]
    other = [d for d in status.dims if d != sample_dim]
    bad = (status != 0).any(dim=other) if other else (status != 0)
    return ~np.asarray(bad.values, dtype=bool)


def response_statistics(data, variable: str | None = None, *, select: Mapping | None = None,
                        sample_dim: str = "sample", status_var: str = "run_status",
                        bandwidth="scott", estimator: str = "resubstitution",
                        method: str = "binned", n_grid: int = 512, rtol: float = 0.01):
    """Per-sample PDFs, mean PDF, entropy (eq. 20), its running mean and CV (eq. 19).

    `data` is a Dataset (name the `variable`) or a DataArray with a `sample_dim` dimension;
    `select` picks along other dimensions first (e.g. ``{"wheelset": 0, "side": 0}``); all
    remaining non-sample dimensions (time, ...) are flattened into the sample's values.
    Samples whose `status_var` is not 0 (if that variable exists), or without two distinct
    finite values, are excluded; the result's attributes say which.

    Returns a Dataset with ``pdf(sample, value)``, ``mean_pdf(value)``, ``entropy(sample)``,
    ``running_mean_entropy(n_samples)``, ``cv(sample)``, ``response_mean(sample)``,
    ``response_std(sample)``, ``bandwidth(sample)`` and ``n_points(sample)``.
    """
    import xarray as xr

    ds, da = _pick_variable(data, variable)
    da = _select(da, select or {})
    if sample_dim not in da.dims:
        raise VtcdError(f"{da.name!r} has no {sample_dim!r} dimension (dims: "
                        f"{', '.join(map(str, da.dims))}): statistics need an ensemble")
    labels = (da[sample_dim].values if sample_dim in da.coords
              else np.arange(da.sizes[sample_dim]))
    ok = _status_ok(ds, da, sample_dim, status_var)
    rows, kept, failed, empty = [], [], labels[~ok].tolist(), []
    for i in np.flatnonzero(ok):
        r = _finite(da.isel({sample_dim: int(i)}).values)
        if _spread(r) > 0:
            rows.append(r)
            kept.append(labels[i])
        else:
            empty.append(labels[i])
    if not rows:
        raise VtcdError(f"no usable samples of {da.name!r}: {len(failed)} with {status_var} != 0,"
                        f" {len(empty)} without two distinct finite values")
    res = response_pdfs(rows, bandwidth=bandwidth, estimator=estimator, method=method,
                        n_grid=n_grid)
    return _to_dataset(xr, da, res, kept, failed, empty, select, sample_dim, status_var, rtol)


def _to_dataset(xr, da, res: ResponseStatistics, kept, failed, empty, select, sample_dim,
                status_var, rtol):
    name = str(da.name)
    unit = str(da.attrs.get("units", "1"))
    long = str(da.attrs.get("long_name", name))
    inv = "1" if unit in ("", "1") else f"1/({unit})"
    running = res.running_mean_entropy
    conv = convergence_count(running, rtol)
    note = _exclusion_note(failed, empty, status_var)
    s = (sample_dim,)
    out = xr.Dataset(
        {
            "pdf": (s + ("value",), res.pdf, {"units": inv, "long_name":
                    f"kernel density estimate of {long} per sample"}),
            "mean_pdf": (("value",), res.mean_pdf, {"units": inv, "long_name":
                         f"statistical mean PDF of {long} over samples"}),
            "entropy": (s, res.entropy, {"units": "nat", "long_name":
                        f"differential entropy H = E[-ln p] of {long} in {unit} (eq. 20)"}),
            "running_mean_entropy": (("n_samples",), running, {"units": "nat", "long_name":
                                     f"running mean of the entropy of {long} over samples"}),
            "cv": (s, res.cv, {"units": "1", "long_name":
                   f"coefficient of variation sigma/mu of {long} (eq. 19)"}),
            "response_mean": (s, res.mean, {"units": unit, "long_name": f"mean of {long}"}),
            "response_std": (s, res.std, {"units": unit, "long_name":
                             f"standard deviation of {long}"}),
            "bandwidth": (s, res.bandwidth, {"units": unit, "long_name":
                          "Gaussian kernel standard deviation"}),
            "n_points": (s, res.n_points, {"units": "1", "long_name": "finite values used"}),
        },
        coords={
            sample_dim: (s, np.asarray(kept), {"long_name": "sample index"}),
            "value": (("value",), res.grid, {"units": unit, "long_name": f"{long} value"}),
            "n_samples": (("n_samples",), np.arange(1, running.size + 1),
                          {"units": "1", "long_name": "number of samples averaged"}),
        },
        attrs={
            "variable": name, "units": unit, "long_name": long,
            "selection": ", ".join(f"{k}={v}" for k, v in dict(select or {}).items()),
            "estimator": res.estimator, "kde_method": res.method,
            "n_excluded": len(failed) + len(empty),
            "excluded_samples": ", ".join(map(str, failed + empty)),
            "exclusion_note": note, "convergence_rtol": rtol, "convergence_n_samples": conv,
        },
    )
    return out


def _exclusion_note(failed, empty, status_var) -> str:
    parts = []
    if failed:
        parts.append(f"{len(failed)} sample(s) with {status_var} != 0 excluded: "
                     f"{', '.join(map(str, failed))}")
    if empty:
        parts.append(f"{len(empty)} sample(s) without two distinct finite values excluded: "
                     f"{', '.join(map(str, empty))}")
    return "; ".join(parts)


def summarize(result) -> dict:
    """Plain-dict summary of a :func:`response_statistics` result (for JSON / printing)."""
    ent = result["entropy"].values
    ent = ent[np.isfinite(ent)]
    a = result.attrs
    return {
        "variable": a["variable"], "units": a["units"], "selection": a["selection"],
        "n_samples": int(result.sizes[next(iter(result["entropy"].dims))]),
        "n_excluded": int(a["n_excluded"]),
        "excluded_samples": a["excluded_samples"],
        "mean_entropy_nat": float(ent.mean()) if ent.size else math.nan,
        "std_entropy_nat": float(ent.std(ddof=1)) if ent.size > 1 else math.nan,
        "final_running_mean_entropy_nat": float(result["running_mean_entropy"].values[-1]),
        "mean_cv": float(np.nanmean(result["cv"].values)),
        "convergence_n_samples": int(a["convergence_n_samples"]),
        "convergence_rtol": float(a["convergence_rtol"]),
        "estimator": a["estimator"],
    }


def open_store(path, verify: bool = False):
    """Open a Zarr store (a directory or ``*.zarr``) or a netCDF file as an xarray Dataset.

    With `verify`, an ensemble store's samples are first checked against their checksums
    (:func:`vtcd.ensemble.verify_store`) and a damaged store is an error naming its samples.
    """
    import xarray as xr

    p = Path(path)
    if not p.exists():
        raise VtcdError(f"no such store or file: {p}")
    if not (p.is_dir() or p.suffix == ".zarr"):
        return xr.open_dataset(p)
    from vtcd.ensemble.integrity import open_store as open_zarr_store

    ds = open_zarr_store(p)
    if verify and "sample_checksum" in ds:
        from vtcd.ensemble.integrity import verify_store

        damage = verify_store(p)
        if damage:
            ds.close()
            raise VtcdError(f"{p} is damaged: {damage.describe()}; recompute them with "
                            f"vtcd ensemble [CONFIG] --resume --repair -o {p}")
    return ds
