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
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from vtcd import __version__
from vtcd.ensemble.integrity import (
    CHECKSUM_VAR,
    changed_inputs,
    open_store,
    sample_checksums,
    zarr_kwargs,
)
from vtcd.ensemble.spec import EnsembleSpec, FieldPoints, draw_fields
from vtcd.ensemble.status import (
    MESSAGE_CHARS,
    RESERVED,
    STATUS_BATCH_ERROR,
    STATUS_NOT_RUN,
    STATUS_OK,
    _clip,
    status_attrs,
    status_line,
)
from vtcd.errors import VtcdError
from vtcd.plain import plain

if TYPE_CHECKING:
    from vtcd.ensemble.executors import _BatchResult
    from vtcd.ensemble.integrity import StoreIdentity
    from vtcd.ensemble.runners import Runner

STORE_FORMAT = 2  # layout version of an ensemble store (attribute vtcd_ensemble_format)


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
    repaired: tuple[int, ...] = ()  # the samples a repair reset and recomputed

    def to_dict(self) -> dict:
        return {"store": str(self.store), "n_samples": self.n_samples,
                "n_computed": len(self.computed), "n_ok": self.n_ok,
                "n_failed": self.n_failed, "n_not_run": self.n_not_run,
                "wall_time_s": self.wall_time, "executor": self.executor,
                "n_repaired": len(self.repaired)}


def _zarr_kwargs() -> dict:
    return zarr_kwargs()


def _write_kwargs() -> dict:
    """Every chunk is written, even one equal to the fill value (an all-ok run_status chunk
    is all zeros), so that a missing chunk file always means damage."""
    return {**_zarr_kwargs(), "write_empty_chunks": True}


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


def checksum_covers(spec: EnsembleSpec, template: xr.Dataset) -> list[str]:
    """The variables a sample's checksum covers: its fields, then the runner's outputs."""
    return [k.variable for k in spec.keys] + [str(n) for n in template.data_vars]


def _store_attrs(spec: EnsembleSpec, runner: Runner, template: xr.Dataset,
                 inputs: Mapping[str, str]) -> dict:
    attrs = {k: v for k, v in template.attrs.items()}
    attrs.update({
        "title": template.attrs.get("title", f"vtcd {runner.kind} ensemble"),
        "vtcd_version": __version__,
        "vtcd_ensemble_format": STORE_FORMAT,
        "ensemble_kind": runner.kind,
        "runner": json.dumps(runner.describe(), sort_keys=True, default=plain),
        "n_samples": int(spec.n_samples),
        "seed": int(spec.seed),
        "batch_size": int(spec.batch_size),
        "random_keys": spec.keys_json(),
        "field_variables": ", ".join(k.variable for k in spec.keys),
        "config_text": spec.config_text,
        "sample_generator": "sample i draws from numpy.random.default_rng(SeedSequence(seed, "
                            "spawn_key=(i,))), its random keys in the order of random_keys",
        "run_status_codes": status_line(),
        "input_files": json.dumps(dict(inputs), sort_keys=True),
        "checksum_covers": json.dumps(checksum_covers(spec, template)),
        "sample_checksum": "first 8 bytes (big-endian uint64) of the SHA-256 of run_status "
                           "(int16) and each variable of checksum_covers in turn (its dtype "
                           "name, then the sample's C-order bytes)",
        "store_id": uuid.uuid4().hex,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    })
    return attrs


def _create_store(path: Path, spec: EnsembleSpec, runner: Runner, template: xr.Dataset,
                  points: Mapping[str, FieldPoints], inputs: Mapping[str, str]) -> str:
    """Write the full store into a temporary directory, then move it into place (replacing
    an existing store only once the new one is complete); returns its ``store_id``."""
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
    data[CHECKSUM_VAR] = (("sample",), np.zeros(n, dtype=np.uint64),
                          {"long_name": "checksum of the sample's fields and outputs",
                           "units": "1"})
    for name in ("run_status", "run_message", "run_time", CHECKSUM_VAR):
        encoding[name] = {"chunks": (b,)}
    ds = xr.Dataset(data, coords=coords, attrs=_store_attrs(spec, runner, template, inputs))
    kw = _write_kwargs()
    ds.to_zarr(tmp, mode="w", compute=False, consolidated=True, encoding=encoding, **kw)
    for start in range(0, n, b):
        write_fresh(tmp, spec, template, points, start, min(start + b, n), outputs=False)
    ds[["run_status", "run_message", "run_time"]].drop_vars("sample").to_zarr(
        tmp, region={"sample": slice(0, n)}, consolidated=False, **kw)
    if path.exists():
        shutil.rmtree(path)
    os.replace(tmp, path)
    return ds.attrs["store_id"]


def write_fresh(path: Path, spec: EnsembleSpec, template: xr.Dataset,
                points: Mapping[str, FieldPoints], start: int, stop: int, *,
                outputs: bool = True) -> None:
    """Write samples start..stop-1 as "not run": freshly drawn fields and their checksums,
    and with `outputs` also NaN outputs and the status, message and time of a sample not run
    (a whole-chunk region, so a corrupt chunk is replaced without being read)."""
    idx = np.arange(start, stop)
    fields = _draw(spec, points, idx)
    blank = {name: np.full((idx.size,) + v.shape, np.nan, dtype=v.dtype)
             for name, v in template.data_vars.items()}
    data = {k.variable: (("sample", points[k.key].dim), fields[k.key]) for k in spec.keys}
    if outputs:
        data.update({name: (("sample",) + v.dims, blank[name])
                     for name, v in template.data_vars.items()})
    region = {"sample": slice(start, stop)}
    kw = _write_kwargs()
    xr.Dataset(data).to_zarr(path, region=region, consolidated=False, **kw)
    check = sample_checksums([np.full(idx.size, STATUS_NOT_RUN, np.int16)]
                             + [fields[k.key] for k in spec.keys] + list(blank.values()))
    xr.Dataset({CHECKSUM_VAR: (("sample",), check)}).to_zarr(path, region=region,
                                                               consolidated=False, **kw)
    if outputs:
        xr.Dataset({"run_status": (("sample",), np.full(idx.size, STATUS_NOT_RUN, np.int16)),
                    "run_message": (("sample",), np.full(idx.size, "",
                                                         dtype=f"<U{MESSAGE_CHARS}")),
                    "run_time": (("sample",), np.full(idx.size, np.nan))}).to_zarr(
            path, region=region, consolidated=False, **kw)


def _draw(spec: EnsembleSpec, points: Mapping[str, FieldPoints], idx) -> dict[str, np.ndarray]:
    return draw_fields(spec, {k.key: points[k.key].n_points for k in spec.keys},
                       {k.key: points[k.key].spacing for k in spec.keys}, idx)


def _check_resume(path: Path, spec: EnsembleSpec, runner: Runner, template: xr.Dataset,
                  points: Mapping[str, FieldPoints], inputs: Mapping[str, str],
                  force: bool = False) -> tuple[list[str], str]:
    """Refuse to resume a store made from other inputs; returns the input files that changed
    (only with `force`, which resumes anyway) and the store's ``store_id``."""
    with open_store(path) as ds:
        a = ds.attrs
        if a.get("vtcd_ensemble_format") != STORE_FORMAT:
            raise VtcdError(f"cannot resume {path}: it is not a vtcd ensemble store of format "
                            f"{STORE_FORMAT}; choose a new output path")
        want = {"seed": int(spec.seed), "n_samples": int(spec.n_samples),
                "random_keys": spec.keys_json(), "ensemble_kind": runner.kind,
                "config_text": spec.config_text,
                "runner": json.dumps(runner.describe(), sort_keys=True, default=plain)}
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
        changed = changed_inputs(json.loads(a.get("input_files", "{}")), inputs)
        store_id = str(a.get("store_id"))
    if changed and not force:
        more = f" (and {len(changed) - 1} more)" if len(changed) > 1 else ""
        raise VtcdError(f"cannot resume {path}: an input file differs from the one the store "
                        f"was made from: {changed[0]}{more}; restore it, write a new store, or "
                        "pass force=True (--force) to mix the two inputs in one store")
    return changed, store_id


class _Writer:
    """Writes one batch into its region: its fields and outputs, then their checksums, then
    run_status (the commit), after checking that the store is still the one it started on."""

    def __init__(self, path: Path, spec: EnsembleSpec, template: xr.Dataset,
                 points: Mapping[str, FieldPoints], identity: StoreIdentity):
        self.path = path
        self.spec = spec
        self.template = template
        self.points = points
        self.identity = identity
        self.kw = _write_kwargs()

    def write(self, idx: np.ndarray, res: _BatchResult, fields: Mapping[str, np.ndarray]) -> int:
        n = idx.size
        region = {"sample": slice(int(idx[0]), int(idx[-1]) + 1)}
        per_sample = np.full(n, res.elapsed / max(n, 1))
        if res.dataset is None:
            status = np.full(n, STATUS_BATCH_ERROR, dtype=np.int16)
            message = np.full(n, _clip(f"batch failed: {res.error}"), dtype=f"<U{MESSAGE_CHARS}")
            out = {name: np.full((n,) + v.shape, np.nan, dtype=v.dtype)
                   for name, v in self.template.data_vars.items()}
        else:
            out, status, message = self._conform(idx, res.dataset)
        data = {k.variable: (("sample", self.points[k.key].dim),
                             np.asarray(fields[k.key], dtype=float)) for k in self.spec.keys}
        data.update({name: (("sample",) + v.dims, out[name])
                     for name, v in self.template.data_vars.items()})
        check = sample_checksums([status] + [data[name][1] for name in
                                             checksum_covers(self.spec, self.template)])
        self.identity.check()
        xr.Dataset(data).to_zarr(self.path, region=region, consolidated=False, **self.kw)
        xr.Dataset({CHECKSUM_VAR: (("sample",), check)}).to_zarr(
            self.path, region=region, consolidated=False, **self.kw)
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
            data[name] = np.asarray(ds[name].values, dtype=var.dtype)
        status = np.asarray(ds["run_status"].values, dtype=np.int16)
        if np.any(status < 0):
            raise VtcdError("the runner set run_status < 0 (reserved for 'not run'): use 0 "
                            "for ok and > 0 for a failure")
        msgs = ds["run_message"].values if "run_message" in ds else [""] * idx.size
        message = np.array([_clip(str(m)) for m in msgs], dtype=f"<U{MESSAGE_CHARS}")
        return data, status, message


def note_forced_resume(path: Path, changed: list[str], inputs: Mapping[str, str]) -> None:
    """Record in the store that it was resumed with changed input files (and their new hashes)."""
    import zarr

    group = zarr.open_group(str(path), mode="r+", **_zarr_kwargs())
    notes = json.loads(group.attrs.get("forced_resumes", "[]"))
    notes.append({"when": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                  "changed_inputs": changed})
    group.attrs.update({"forced_resumes": json.dumps(notes),
                        "input_files": json.dumps(dict(inputs), sort_keys=True)})
    zarr.consolidate_metadata(str(path))


def _summary(path, n_samples, computed, wall, how, repaired=()) -> EnsembleSummary:
    with open_store(path) as ds:
        status = ds["run_status"].values
    return EnsembleSummary(path, int(n_samples), tuple(computed), int((status == 0).sum()),
                           int((status > 0).sum()), int((status == STATUS_NOT_RUN).sum()),
                           float(wall), how, tuple(repaired))



def store_info(path: str | Path) -> dict:
    """The ensemble attributes of a store: n_samples, seed, batch_size, runner, keys, ..."""
    p = Path(path)
    if not _is_store(p):
        raise VtcdError(f"{p} is not an ensemble Zarr store (no such directory or no Zarr "
                        "metadata)")
    with open_store(p) as ds:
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

