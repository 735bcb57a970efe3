"""The Zarr store of an ensemble: creation, the resume check, the single writer, summaries.

The store is created up front with the full ``sample`` dimension (the drawn fields,
``run_status`` = -1 "not run", the configuration text, the seed) in a temporary directory and
moved into place once complete. Each finished batch is written into its own region from the
calling process, outputs first and its ``run_status`` last, so a batch counts as finished only
once its outputs are on disk. Stores use the Zarr format 2 with consolidated metadata (readable
by zarr-python 2 and 3 and by ``xarray.open_zarr`` without warnings). No pickle is written.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from vtcd import __version__
from vtcd.ensemble.spec import EnsembleSpec, FieldPoints, draw_fields
from vtcd.ensemble.status import (MESSAGE_CHARS, RESERVED, STATUS_BATCH_ERROR, STATUS_NOT_RUN,
                                  STATUS_OK, _clip, _plain, status_attrs, status_line)
from vtcd.errors import VtcdError

if TYPE_CHECKING:
    from vtcd.ensemble.executors import _BatchResult
    from vtcd.ensemble.runners import Runner

STORE_FORMAT = 1  # layout version of an ensemble store (attribute vtcd_ensemble_format)


@dataclass(frozen=True)
class EnsembleSummary:
    """What :func:`run_ensemble` did, and where the whole store stands now."""

    store: Path
    n_samples: int
    computed: tuple[int, ...]  # the samples computed by this call
    n_ok: int
    n_failed: int
    n_not_run: int
    wall_time: float  # s, this call
    executor: str

    def to_dict(self) -> dict:
        return {"store": str(self.store), "n_samples": self.n_samples,
                "n_computed": len(self.computed), "n_ok": self.n_ok,
                "n_failed": self.n_failed, "n_not_run": self.n_not_run,
                "wall_time_s": self.wall_time, "executor": self.executor}


def _zarr_kwargs() -> dict:
    import zarr

    return {"zarr_format": 2} if int(zarr.__version__.split(".")[0]) >= 3 else {}


def _is_store(path: Path) -> bool:
    return path.is_dir() and any((path / n).exists() for n in (".zgroup", "zarr.json"))


def _check_template(template: xr.Dataset, spec: EnsembleSpec, points: Mapping) -> None:
    if not isinstance(template, xr.Dataset):
        raise VtcdError(f"runner.template() must return an xarray Dataset, got "
                        f"{type(template).__name__}")
    if "sample" in template.dims:
        raise VtcdError("runner.template() describes one sample: it must not have a 'sample' "
                        "dimension")
    for name, var in template.data_vars.items():
        if name in RESERVED or name in [k.variable for k in spec.keys]:
            raise VtcdError(f"runner output {name!r} clashes with an ensemble variable "
                            f"({', '.join(RESERVED)} and the field names are reserved)")
        if not np.issubdtype(var.dtype, np.floating):
            raise VtcdError(f"runner output {name!r} has dtype {var.dtype}: outputs must be "
                            "floating point (NaN marks a sample not run or failed)")
    for key, fp in points.items():
        if not isinstance(fp, FieldPoints) or fp.n_points < 1:
            raise VtcdError(f"runner.field_points({key!r}) must give FieldPoints with >= 1 point")
        if fp.dim in template.sizes and template.sizes[fp.dim] != fp.n_points:
            raise VtcdError(f"the field of {key} has {fp.n_points} points along {fp.dim!r} but "
                            f"the runner's outputs have {template.sizes[fp.dim]}")


def _store_attrs(spec: EnsembleSpec, runner: Runner, template: xr.Dataset) -> dict:
    attrs = {k: v for k, v in template.attrs.items()}
    attrs.update({
        "title": template.attrs.get("title", f"vtcd {runner.kind} ensemble"),
        "vtcd_version": __version__,
        "vtcd_ensemble_format": STORE_FORMAT,
        "ensemble_kind": runner.kind,
        "runner": json.dumps(runner.describe(), sort_keys=True, default=_plain),
        "n_samples": int(spec.n_samples),
        "seed": int(spec.seed),
        "batch_size": int(spec.batch_size),
        "random_keys": spec.keys_json(),
        "field_variables": ", ".join(k.variable for k in spec.keys),
        "config_text": spec.config_text,
        "sample_generator": "sample i draws from numpy.random.default_rng(SeedSequence(seed, "
                            "spawn_key=(i,))), its random keys in the order of random_keys",
        "run_status_codes": status_line(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    })
    return attrs


def _create_store(path: Path, spec: EnsembleSpec, runner: Runner, template: xr.Dataset,
                  points: Mapping[str, FieldPoints]) -> None:
    """Write the full store into a temporary directory, then move it into place (replacing
    an existing store only once the new one is complete)."""
    import dask.array as da

    n, b = spec.n_samples, spec.batch_size
    tmp = path.with_name(path.name + ".creating")
    if tmp.exists():
        shutil.rmtree(tmp)
    path.parent.mkdir(parents=True, exist_ok=True)
    data, encoding = {}, {}
    for name, var in template.data_vars.items():
        shape, chunks = (n,) + var.shape, (b,) + var.shape
        data[name] = (("sample",) + var.dims, da.full(shape, np.nan, dtype=var.dtype,
                                                      chunks=chunks), dict(var.attrs))
        encoding[name] = {"chunks": chunks}
    coords = {"sample": ("sample", np.arange(n), {"long_name": "sample index", "units": "1"})}
    for cname, c in template.coords.items():
        coords[cname] = c.variable
    from vtcd.params import schema

    specs = schema("track")
    for k in spec.keys:
        fp = points[k.key]
        if fp.coord is not None and fp.x is not None:
            x = np.asarray(fp.x, dtype=float)
            if fp.coord in template.coords:
                if not np.allclose(template.coords[fp.coord].values, x):
                    raise VtcdError(f"the positions {fp.coord!r} of the field of {k.key} differ "
                                    "from the runner's coordinate of that name")
            else:
                coords[fp.coord] = (fp.dim, x, {"units": "m",
                                                "long_name": f"{fp.dim} position x"})
        data[k.variable] = (("sample", fp.dim), da.full((n, fp.n_points), np.nan,
                                                       chunks=(b, fp.n_points)),
                            {"units": specs[k.key].unit, "long_name": f"random field of {k.key}"
                             " (input)", "random_key": k.key,
                             "spacing": float(fp.spacing),
                             "description": k.field(fp.spacing).marginal.description})
        encoding[k.variable] = {"chunks": (b, fp.n_points)}
    data["run_status"] = (("sample",), np.full(n, STATUS_NOT_RUN, dtype=np.int16),
                          status_attrs())
    data["run_message"] = (("sample",), np.full(n, "", dtype=f"<U{MESSAGE_CHARS}"),
                           {"long_name": "failure message"})
    data["run_time"] = (("sample",), np.full(n, np.nan),
                        {"units": "s", "long_name": "wall time of the sample's batch divided by "
                         "its number of samples"})
    for name in ("run_status", "run_message", "run_time"):
        encoding[name] = {"chunks": (b,)}
    ds = xr.Dataset(data, coords=coords, attrs=_store_attrs(spec, runner, template))
    kw = _zarr_kwargs()
    ds.to_zarr(tmp, mode="w", compute=False, consolidated=True, encoding=encoding, **kw)
    step = {k.key: points[k.key] for k in spec.keys}
    for start in range(0, n, b):
        idx = np.arange(start, min(start + b, n))
        f = draw_fields(spec, {k: p.n_points for k, p in step.items()},
                        {k: p.spacing for k, p in step.items()}, idx)
        part = xr.Dataset({k.variable: (("sample", points[k.key].dim), f[k.key])
                           for k in spec.keys})
        part.to_zarr(tmp, region={"sample": slice(start, start + idx.size)}, consolidated=False,
                     **kw)
    ds[["run_status", "run_message", "run_time"]].drop_vars("sample").to_zarr(
        tmp, region={"sample": slice(0, n)}, consolidated=False, **kw)
    if path.exists():
        shutil.rmtree(path)
    os.replace(tmp, path)


def _check_resume(path: Path, spec: EnsembleSpec, runner: Runner, template: xr.Dataset,
                  points: Mapping[str, FieldPoints]) -> None:
    with xr.open_zarr(path) as ds:
        a = ds.attrs
        if a.get("vtcd_ensemble_format") != STORE_FORMAT:
            raise VtcdError(f"cannot resume {path}: it is not a vtcd ensemble store of format "
                            f"{STORE_FORMAT}; choose a new output path")
        want = {"seed": int(spec.seed), "n_samples": int(spec.n_samples),
                "random_keys": spec.keys_json(), "ensemble_kind": runner.kind,
                "config_text": spec.config_text,
                "runner": json.dumps(runner.describe(), sort_keys=True, default=_plain)}
        for key, value in want.items():
            if a.get(key) != value:
                have = a.get(key)
                what = (f"its {key} is {have!r} but this run has {value!r}"
                        if len(repr(have)) + len(repr(value)) < 120 else
                        f"this run's {key} differs from the store's")
                raise VtcdError(f"cannot resume {path}: {what}; run with the store's inputs "
                                "(same CONFIG, --set, --seed, -n, --kind and options), or write "
                                "a new store (another path or --overwrite)")
        for name, var in template.data_vars.items():
            if name not in ds or ds[name].shape[1:] != var.shape:
                raise VtcdError(f"cannot resume {path}: its outputs differ from the runner's "
                                f"({name}); write a new store")
        for k in spec.keys:
            if ds[k.variable].shape[1] != points[k.key].n_points:
                raise VtcdError(f"cannot resume {path}: its field of {k.key} has "
                                f"{ds[k.variable].shape[1]} points, the runner needs "
                                f"{points[k.key].n_points}; write a new store")


class _Writer:
    """Writes one batch into its region: the outputs first, then run_status (the commit)."""

    def __init__(self, path: Path, template: xr.Dataset):
        self.path = path
        self.template = template
        self.kw = _zarr_kwargs()

    def write(self, idx: np.ndarray, res: _BatchResult) -> int:
        n = idx.size
        region = {"sample": slice(int(idx[0]), int(idx[-1]) + 1)}
        per_sample = np.full(n, res.elapsed / max(n, 1))
        if res.dataset is None:
            status = np.full(n, STATUS_BATCH_ERROR, dtype=np.int16)
            message = np.full(n, _clip(f"batch failed: {res.error}"), dtype=f"<U{MESSAGE_CHARS}")
        else:
            out, status, message = self._conform(idx, res.dataset)
            out.to_zarr(self.path, region=region, consolidated=False, **self.kw)
        xr.Dataset({"run_status": (("sample",), status),
                    "run_message": (("sample",), message),
                    "run_time": (("sample",), per_sample)}).to_zarr(
            self.path, region=region, consolidated=False, **self.kw)
        return int((status != STATUS_OK).sum())

    def _conform(self, idx, ds):
        """Check a runner's batch against its contract (a violation is a bug: raised)."""
        if not isinstance(ds, xr.Dataset) or "sample" not in ds.dims:
            raise VtcdError(f"the runner returned {type(ds).__name__} without a 'sample' "
                            f"dimension for samples {idx[0]}-{idx[-1]}: return batch_dataset(...)")
        if "sample" in ds.coords and not np.array_equal(ds["sample"].values, idx):
            raise VtcdError(f"the runner returned samples {ds['sample'].values.tolist()} for "
                            f"{idx.tolist()}: keep the order and labels of sample_indices")
        if ds.sizes["sample"] != idx.size or "run_status" not in ds:
            raise VtcdError("the runner's batch must hold every sample it was given and a "
                            "run_status(sample) variable")
        extra = [v for v in ds.data_vars if v not in self.template.data_vars
                 and v not in ("run_status", "run_message")]
        if extra:
            raise VtcdError(f"the runner returned variables not in its template: "
                            f"{', '.join(map(str, extra))}")
        data = {}
        for name, var in self.template.data_vars.items():
            want = ("sample",) + var.dims
            if name not in ds or ds[name].dims != want or ds[name].shape[1:] != var.shape:
                raise VtcdError(f"the runner's {name!r} must have dims {want} and shape "
                                f"{(idx.size,) + var.shape}")
            data[name] = (want, np.asarray(ds[name].values, dtype=var.dtype))
        status = np.asarray(ds["run_status"].values, dtype=np.int16)
        if np.any(status < 0):
            raise VtcdError("the runner set run_status < 0 (reserved for 'not run'): use 0 "
                            "for ok and > 0 for a failure")
        msgs = ds["run_message"].values if "run_message" in ds else [""] * idx.size
        message = np.array([_clip(str(m)) for m in msgs], dtype=f"<U{MESSAGE_CHARS}")
        return xr.Dataset(data), status, message


def _summary(path, n_samples, computed, wall, how) -> EnsembleSummary:
    with xr.open_zarr(path) as ds:
        status = ds["run_status"].values
    return EnsembleSummary(path, int(n_samples), tuple(computed), int((status == 0).sum()),
                           int((status > 0).sum()), int((status == STATUS_NOT_RUN).sum()),
                           float(wall), how)



def store_info(path: str | Path) -> dict:
    """The ensemble attributes of a store: n_samples, seed, batch_size, runner, keys, ..."""
    p = Path(path)
    if not _is_store(p):
        raise VtcdError(f"{p} is not an ensemble Zarr store (no such directory or no Zarr "
                        "metadata)")
    with xr.open_zarr(p) as ds:
        a = dict(ds.attrs)
        status = ds["run_status"].values if "run_status" in ds else np.array([])
    if "vtcd_ensemble_format" not in a:
        raise VtcdError(f"{p} is a Zarr store but not a vtcd ensemble (no vtcd_ensemble_format "
                        "attribute)")
    return {"n_samples": int(a["n_samples"]), "seed": int(a["seed"]),
            "batch_size": int(a["batch_size"]), "runner": json.loads(a["runner"]),
            "random_keys": json.loads(a["random_keys"]), "config_text": a["config_text"],
            "n_ok": int((status == 0).sum()), "n_failed": int((status > 0).sum()),
            "n_not_run": int((status == STATUS_NOT_RUN).sum())}

