"""Ensembles of random-track samples: batches, worker processes or Dask, a Zarr store, resume.

An ensemble runs one model many times, each *sample* with its own random fields of track
parameters (the ``[random."group.key"]`` tables of the run configuration, DESIGN section 6),
and stores every sample's responses beside its inputs in one Zarr store (DESIGN section 7).
The machinery is generic over a :class:`Runner`, the per-batch simulate function:

* :class:`EnsembleSpec` says which track keys are random (marginal by eq. 18 or a scipy name,
  correlation along the line by eq. 13), their mean (from the track parameter set unless the
  table gives one), the number of samples, the seed and the batch size.
* :func:`draw_fields` draws the fields of any set of sample indices. Sample ``i`` draws only
  from its own generator ``sample_rngs(seed, [i])``, the keys one after the other in the
  configuration's order, so sample ``i`` is the same whatever the batching, the worker count,
  the scheduler or an interruption and resume. (Adding a key after the existing ones leaves
  their fields unchanged; reordering the keys changes them.)
* A :class:`Runner` maps ``(sample_indices, fields)`` to an ``xarray.Dataset`` with a leading
  ``sample`` dimension and a ``run_status(sample)`` (0 ok, > 0 failed): a failed sample is a
  recorded value, never an exception. :class:`DynamicRunner` (kind "dynamic", the default of
  ``vtcd ensemble``) runs the coupled vehicle-track simulation of ``vtcd run`` per sample, a
  batch as one set of columns of the compiled kernel; :class:`StaticRunner` is a real, cheap
  one: the static response of the slab track under wheel loads, per sample with its own
  random track. ``vtcd run`` draws its fields as sample 0 of the ensemble of its
  configuration (:func:`vtcd.runconfig.draw_fields`).
* :func:`run_ensemble` creates the store up front with the full ``sample`` dimension (the drawn
  fields, ``run_status`` = -1 "not run", the configuration text, the seed), runs the batches
  in this process (``workers=1``), in local worker processes (spawned, BLAS / OpenMP / numba
  threads set to 1, one per core by DESIGN section 4) or on a Dask distributed cluster
  (``scheduler_address``; thread settings there are the cluster's own, and dask's nanny sets
  OMP / MKL / OPENBLAS threads to 1 by default), and writes each finished batch into its own
  region of the store from the calling process (a single writer), outputs first and its
  ``run_status`` last, so a batch counts as finished only once its outputs are on disk.
  ``resume=True`` computes only the samples still at -1 and never rewrites the finished ones.

Run status codes (``run_status``): -1 not run, 0 ok, 1 non-finite (diverged) response, 2 the
sample raised an exception (message in ``run_message``), 3 the runner raised for the whole
batch. Stores use the Zarr format 2 with consolidated metadata (readable by zarr-python 2 and
3 and by ``xarray.open_zarr`` without warnings). No pickle is written anywhere (objects cross
process boundaries pickled in transit only).

SI units throughout.
"""

from __future__ import annotations

import copy
import datetime as _dt
import json
import math
import os
import shutil
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import xarray as xr

from vtcd import __version__
from vtcd.errors import VtcdError
from vtcd.fields import RandomField, field_from_spec, sample_rngs

__all__ = [
    "STATUS_NOT_RUN", "STATUS_OK", "STATUS_NONFINITE", "STATUS_SAMPLE_ERROR",
    "STATUS_BATCH_ERROR", "STATUS_CODES", "THREAD_ENV", "RandomKey", "EnsembleSpec",
    "FieldPoints", "Runner", "StaticRunner", "DynamicRunner", "EnsembleSummary",
    "EnsembleIncomplete",
    "draw_fields", "batch_dataset", "run_ensemble", "store_info", "make_runner",
    "register_runner", "RUNNERS", "apply_config_assignments",
]

STATUS_NOT_RUN = -1
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_SAMPLE_ERROR = 2
STATUS_BATCH_ERROR = 3
STATUS_CODES = {
    STATUS_NOT_RUN: "not run",
    STATUS_OK: "ok",
    STATUS_NONFINITE: "non-finite (diverged) response",
    STATUS_SAMPLE_ERROR: "the sample raised an exception",
    STATUS_BATCH_ERROR: "the runner raised for the whole batch",
}
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
TABLE_KEYS = ("distribution", "cv", "mean", "params", "correlation_length", "r0", "r1", "n",
              "method")
RESERVED = ("sample", "run_status", "run_message", "run_time")
MESSAGE_CHARS = 200
STORE_FORMAT = 1  # layout version of an ensemble store (attribute vtcd_ensemble_format)


# --------------------------------------------------------------------------------------------
# What is random: the specification
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RandomKey:
    """One random track key: its ``[random."group.key"]`` table and the mean it applies to."""

    key: str
    table: Mapping[str, Any]
    mean: float  # the nominal value in SI (N/m, ...); a scipy marginal given in full ignores it

    @property
    def variable(self) -> str:
        """Name of the field in a store: ``pad.stiffness_z`` -> ``pad_stiffness_z``."""
        return self.key.replace(".", "_")

    def field(self, spacing: float) -> RandomField:
        """The random field on points `spacing` m apart (eq. 13 correlation, eq. 18 marginal)."""
        return field_from_spec(self.table, self.mean, spacing)

    def to_dict(self) -> dict:
        return {"key": self.key, **{k: _plain(v) for k, v in self.table.items()},
                "mean": self.mean}


@dataclass(frozen=True, eq=False)
class EnsembleSpec:
    """The random keys, the number of samples, the seed and the batch size of an ensemble.

    Build it from a run configuration with :meth:`from_config` (or :meth:`from_toml`).
    `config_text` is stored in the result's attributes as given (the TOML text).
    """

    keys: tuple[RandomKey, ...]
    n_samples: int
    seed: int
    batch_size: int = 8
    config_text: str = ""

    def __post_init__(self):
        if not self.keys:
            raise VtcdError('an ensemble needs at least one random key: add a table such as '
                            '[random."pad.stiffness_z"] with distribution = "normal", cv = 0.2')
        names = [k.key for k in self.keys]
        if len(set(names)) != len(names):
            raise VtcdError(f"random keys repeat: {', '.join(names)}; give each key once")
        _check_count("n_samples", self.n_samples, "the number of samples, e.g. 200")
        _check_count("batch_size", self.batch_size, "samples per batch, e.g. 8")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise VtcdError(f"seed={self.seed!r} must be a non-negative integer, e.g. 1")

    @classmethod
    def from_config(cls, config: Mapping | None, n_samples: int, seed: int | None = None,
                    batch_size: int = 8, assignments: Sequence[str] = (),
                    config_text: str | None = None) -> EnsembleSpec:
        """The spec of a run configuration (a dict from :func:`vtcd.config.read_config`).

        Random keys come from its ``[random."group.key"]`` tables (in their order); the mean of
        each is the table's ``mean`` or else the key's value in the track parameter set (with
        ``--set`` overrides `assignments` applied; ``random.pad.stiffness_z.cv=0.3`` sets a
        table entry). `seed` defaults to the configuration's ``run.seed``, else 1.
        """
        from vtcd.config import track_parameters
        from vtcd.params import schema

        config = apply_config_assignments(config, assignments)
        tables = config.get("random", {})
        if not isinstance(tables, Mapping) or not tables:
            raise VtcdError('the configuration has no [random."group.key"] table: an ensemble '
                            'needs at least one random track key, e.g. [random."pad.stiffness_z"]'
                            ' with distribution = "normal" and cv = 0.2 (or --set '
                            'random.pad.stiffness_z.cv=0.2)')
        params = track_parameters(config, list(assignments))
        specs = schema("track")
        keys = []
        for key, table in tables.items():
            keys.append(_random_key(key, table, params, specs))
        if seed is None:
            seed = config.get("run", {}).get("seed", 1)
        text = config_text if config_text is not None else json.dumps(
            {k: _plain(v) for k, v in config.items() if k != "_dir"}, default=str)
        return cls(tuple(keys), n_samples, seed, batch_size, text)

    @classmethod
    def from_toml(cls, path: str | Path | None, n_samples: int, seed: int | None = None,
                  batch_size: int = 8, assignments: Sequence[str] = ()) -> EnsembleSpec:
        """:meth:`from_config` on a TOML run-configuration file (its text is kept)."""
        from vtcd.config import read_config

        text = Path(path).read_text() if path is not None and Path(path).exists() else ""
        return cls.from_config(read_config(path), n_samples, seed, batch_size, assignments,
                               text)

    def key(self, name: str) -> RandomKey:
        for k in self.keys:
            if k.key == name:
                return k
        raise VtcdError(f"{name!r} is not a random key of this ensemble: "
                        f"{', '.join(k.key for k in self.keys)}")

    def keys_json(self) -> str:
        """The random keys with their tables and means, as stored in the attributes."""
        return json.dumps([k.to_dict() for k in self.keys], sort_keys=True)


def _random_key(key, table, params, specs) -> RandomKey:
    if key not in specs:
        from vtcd.params.core import unknown_key_error

        raise unknown_key_error(key, sorted(specs))
    spec = specs[key]
    if spec.choices is not None or not spec.spatial:
        raise VtcdError(f'[random."{key}"]: {key} cannot vary along the line (it is '
                        f"{'a choice' if spec.choices else 'a single number'}); random keys "
                        "must be spatial numbers such as pad.stiffness_z or cam.stiffness_z")
    if not isinstance(table, Mapping):
        raise VtcdError(f'[random."{key}"] must be a table (distribution, cv, '
                        f"correlation_length, ...), got {table!r}")
    unknown = [k for k in table if k not in TABLE_KEYS]
    if unknown:
        raise VtcdError(f'[random."{key}"]: unknown entr{"y" if len(unknown) == 1 else "ies"} '
                        f"{', '.join(unknown)}; valid: {', '.join(TABLE_KEYS)}")
    mean = table.get("mean", params[key])
    if callable(mean) or np.ndim(mean) != 0:
        raise VtcdError(f'[random."{key}"]: the track gives {key} as a field, not one number, '
                        f'so the mean of the random field is unknown; give mean = ... '
                        f'({spec.unit}) in [random."{key}"]')
    mean = float(mean)
    rk = RandomKey(key, dict(table), mean)
    try:
        rk.field(1.0)  # validates the marginal and the correlation (cv, distribution, r0/r1)
    except VtcdError as exc:
        raise VtcdError(f'[random."{key}"]: {exc}') from None
    return rk


def apply_config_assignments(config: Mapping | None, assignments: Sequence[str]) -> dict:
    """A copy of `config` with the non-track ``--set`` items applied (``run.seed=3``,
    ``random.pad.stiffness_z.cv=0.3``); track keys are left to ``track_parameters``."""
    from vtcd.config import split_assignments
    from vtcd.params import schema

    config = copy.deepcopy(dict(config or {}))
    _, other = split_assignments(list(assignments), schema("track"))
    for dotted, value in other.items():
        section, _, rest = dotted.partition(".")
        if section == "track":
            continue
        if section == "random":
            key, _, entry = rest.rpartition(".")
            if not key or not entry:
                raise VtcdError(f"--set {dotted}={value!r}: write random.GROUP.KEY.ENTRY=VALUE, "
                                "e.g. random.pad.stiffness_z.cv=0.3")
            config.setdefault("random", {}).setdefault(key, {})[entry] = value
            continue
        node = config.setdefault(section, {})
        parts = rest.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return config


# --------------------------------------------------------------------------------------------
# Drawing the fields
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FieldPoints:
    """Where a random key's field lives in a model: n_points points `spacing` m apart.

    `dim` names the dimension of the field in a store (e.g. "pad"); `coord` and `x` give the
    points' positions along the line (m) as a coordinate on that dimension.
    """

    n_points: int
    spacing: float
    dim: str
    coord: str | None = None
    x: np.ndarray | None = None


def draw_fields(spec: EnsembleSpec, n_points, spacing, sample_indices) -> dict[str, np.ndarray]:
    """The random fields of the given samples: {key: array (len(sample_indices), n_points)}.

    `n_points` and `spacing` (m) are numbers or mappings {key: value}. Sample i draws from its
    own generator ``sample_rngs(spec.seed, [i])``, key after key in the spec's order, so its
    fields do not depend on which other samples are drawn with it. For a single key this is
    ``field.sample(n_points, rng=seed, n_samples=n)`` of :class:`vtcd.fields.RandomField`.
    """
    idx = _indices(sample_indices)
    npts = _per_key(n_points, spec, "n_points")
    step = _per_key(spacing, spec, "spacing")
    for k in spec.keys:
        _check_count(f"n_points of {k.key}", npts[k.key], "the number of points of its field")
    fields = {k.key: k.field(float(step[k.key])) for k in spec.keys}
    out = {k.key: np.empty((idx.size, int(npts[k.key]))) for k in spec.keys}
    for j, i in enumerate(idx):
        rng = sample_rngs(spec.seed, [int(i)])
        for k in spec.keys:
            out[k.key][j] = fields[k.key].sample(int(npts[k.key]), rng=rng, n_samples=1)[0]
    return out


def _per_key(value, spec: EnsembleSpec, what: str) -> dict:
    if isinstance(value, Mapping):
        missing = [k.key for k in spec.keys if k.key not in value]
        if missing:
            raise VtcdError(f"{what} lacks the random key(s) {', '.join(missing)}: give one "
                            "value per key, or one number for all")
        return {k.key: value[k.key] for k in spec.keys}
    return {k.key: value for k in spec.keys}


def _indices(sample_indices) -> np.ndarray:
    idx = np.asarray(list(sample_indices) if not isinstance(sample_indices, np.ndarray)
                     else sample_indices)
    if idx.ndim != 1 or (idx.size and (not np.issubdtype(idx.dtype, np.integer)
                                       or idx.min() < 0)):
        raise VtcdError("sample_indices must be a 1-D sequence of non-negative integers, "
                        "e.g. range(0, 8)")
    return idx.astype(np.int64)


# --------------------------------------------------------------------------------------------
# The runner protocol and the static runner
# --------------------------------------------------------------------------------------------


@runtime_checkable
class Runner(Protocol):
    """The per-batch simulate function of an ensemble (picklable: it travels to workers).

    * ``kind``: a short name ("static", "dynamic", ...).
    * ``describe()``: a JSON-serialisable dict of its options; stored in the store, and a
      resume checks that it is unchanged.
    * ``field_points(key)``: where the field of a random track key lives (:class:`FieldPoints`).
    * ``template()``: one sample's outputs, as a Dataset without the sample dimension: its
      floating-point data variables (values ignored; dims, shapes, ``units``, ``long_name``
      used), the coordinates of their dimensions and attributes to store.
    * ``__call__(sample_indices, fields)``: fields is {key: array (n, n_points)}; returns
      :func:`batch_dataset` -- every template variable with a leading ``sample`` dimension
      (coordinate = the sample indices) and ``run_status(sample)`` (0 ok, > 0 failed, with
      NaN outputs), optionally ``run_message(sample)``. It should catch a sample's failure and
      record it; an exception escaping the call marks the whole batch with status 3.
    """

    kind: str

    def describe(self) -> dict: ...

    def field_points(self, key: str) -> FieldPoints: ...

    def template(self) -> xr.Dataset: ...

    def __call__(self, sample_indices: np.ndarray,
                 fields: Mapping[str, np.ndarray]) -> xr.Dataset: ...


def batch_dataset(template: xr.Dataset, sample_indices, arrays: Mapping[str, np.ndarray],
                  status, messages: Sequence[str] | None = None) -> xr.Dataset:
    """A runner's result: the template's variables from `arrays` ({name: (n, *shape)}) with a
    leading ``sample`` dimension, ``run_status`` and ``run_message`` per sample."""
    idx = _indices(sample_indices)
    data = {}
    for name, var in template.data_vars.items():
        arr = np.asarray(arrays[name], dtype=var.dtype)
        if arr.shape != (idx.size,) + var.shape:
            raise VtcdError(f"{name}: got shape {arr.shape}, the template needs "
                            f"{(idx.size,) + var.shape} (sample, {', '.join(map(str, var.dims))})")
        data[name] = (("sample",) + var.dims, arr, dict(var.attrs))
    status = np.asarray(status, dtype=np.int16).reshape(idx.size)
    data["run_status"] = (("sample",), status, {"long_name": "run status", "units": "1"})
    msgs = [""] * idx.size if messages is None else [str(m) for m in messages]
    data["run_message"] = (("sample",), np.array([_clip(m) for m in msgs],
                                                 dtype=f"<U{MESSAGE_CHARS}"))
    return xr.Dataset(data, coords={"sample": ("sample", idx)})


class StaticRunner:
    """The static response of the slab track under wheel loads, each sample on its own track.

    Per sample the random fields replace their track keys (one value per pad station, shared
    by both rails, for ``pad.*`` and ``cam.*`` keys; per rail element for ``rail.*``; per slab
    for ``slab.*``), the track is assembled (:class:`vtcd.track.SlabTrack`) and
    :func:`vtcd.track.analyses.static_response` is solved under a vertical wheel load `load`
    (N) on the `rails` ("left", "right" or "both") at `at` (m, default: the pad station nearest
    the middle of the modelled `length`). A real, cheap model for ensembles and their tests;
    :class:`DynamicRunner` is the coupled time-domain run.
    """

    kind = "static"
    RAILS = {"left": (0,), "right": (1,), "both": (0, 1)}
    OUTPUTS = {  # name -> (dims, units, long_name)
        "rail_displacement_z": (("side", "x_rail"), "m",
                                "rail vertical displacement (down positive)"),
        "slab_displacement_z": (("pad", "side"), "m",
                                "slab vertical displacement under each rail seat"),
        "pad_force_z": (("pad", "side"), "N", "rail pad vertical force (compression positive)"),
        "rail_displacement_z_under_load": ((), "m", "loaded rail displacement under load 1"),
        "slab_displacement_z_max": ((), "m", "largest slab displacement"),
        "pad_force_z_max": ((), "N", "largest pad vertical force"),
        "support_reaction_z": ((), "N", "total vertical CAM reaction"),
    }

    def __init__(self, config: Mapping | None = None, assignments: Sequence[str] = (), *,
                 length: float = 32.5, load: float = 70e3, at: float | None = None,
                 rails: str = "both", rail_elements_per_bay: int = 2):
        if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0):
            raise VtcdError(f"length={length!r} m must be a positive number (the modelled "
                            "track, rounded up to whole slabs), e.g. 32.5")
        if not (isinstance(load, (int, float)) and math.isfinite(load) and load > 0):
            raise VtcdError(f"load={load!r} N must be a positive number (vertical wheel load, "
                            "downward), e.g. 70e3")
        if rails not in self.RAILS:
            raise VtcdError(f"rails={rails!r}: use one of {', '.join(self.RAILS)}")
        self.config = apply_config_assignments(config, assignments)
        self.assignments = tuple(assignments)
        self.length, self.load, self.rails = float(length), float(load), rails
        self.rail_elements_per_bay = rail_elements_per_bay
        self._at = at
        self._model = None
        m = self._build()  # validate here, in the calling process
        if not m["layout"].rail_x[0] <= m["x"] <= m["layout"].rail_x[-1]:
            raise VtcdError(f"at={at!r} m lies outside the modelled track [0, "
                            f"{m['layout'].length:g}] m")

    def __getstate__(self):  # the model is rebuilt in each worker (it holds closures)
        state = dict(self.__dict__)
        state["_model"] = None
        return state

    def _build(self) -> dict:
        if self._model is None:
            from vtcd.config import track_parameters
            from vtcd.track import TrackMesh, n_slabs_for_length
            from vtcd.track.layout import TrackLayout

            params = track_parameters(self.config, list(self.assignments))
            mesh = TrackMesh(rail_elements_per_bay=self.rail_elements_per_bay)
            n_slabs = n_slabs_for_length(params, self.length)
            layout = TrackLayout(params, n_slabs, mesh)
            pads = layout.pad_x
            x = (float(pads[np.argmin(abs(pads - layout.length / 2))]) if self._at is None
                 else float(self._at))
            self._model = {"params": params, "mesh": mesh, "n_slabs": n_slabs,
                           "layout": layout, "x": x}
        return self._model

    def describe(self) -> dict:
        m = self._build()
        return {"kind": self.kind, "track_set": m["params"].name, "length": self.length,
                "n_slabs": m["n_slabs"], "load": self.load, "at": m["x"], "rails": self.rails,
                "rail_elements_per_bay": self.rail_elements_per_bay,
                "assignments": list(self.assignments)}

    def field_points(self, key: str) -> FieldPoints:
        lay = self._build()["layout"]
        group = key.split(".", 1)[0]
        if group in ("pad", "cam"):
            return FieldPoints(lay.n_pads, lay.spacing, "pad", "x_pad", lay.pad_x)
        if group == "rail":
            xm = lay.rail_x[:-1] + lay.rail_element_length / 2
            return FieldPoints(lay.n_rail_elements, lay.rail_element_length, "rail_element",
                               "x_rail_element", xm)
        if group == "slab":
            xc = lay.slab_x0 + lay.params["slab.length"] / 2
            return FieldPoints(lay.n_slabs, lay.pitch, "slab", "x_slab", xc)
        raise VtcdError(f"the static runner cannot make {key} random: use a pad.*, cam.*, "
                        "rail.* or slab.* key")

    def template(self) -> xr.Dataset:
        from vtcd.track.layout import SIDES

        m = self._build()
        lay = m["layout"]
        sizes = {"side": 2, "x_rail": lay.n_rail_nodes, "pad": lay.n_pads}
        data = {name: (dims, np.full(tuple(sizes[d] for d in dims), np.nan),
                       {"units": units, "long_name": long})
                for name, (dims, units, long) in self.OUTPUTS.items()}
        sides = self.RAILS[self.rails]
        return xr.Dataset(
            data,
            coords={"side": ("side", list(SIDES)),
                    "x_rail": ("x_rail", lay.rail_x, {"units": "m",
                                                      "long_name": "rail node x"}),
                    "x_pad": ("pad", lay.pad_x, {"units": "m", "long_name": "pad station x"})},
            attrs={"title": "static response of the slab track, per random-track sample",
                   "track_set": m["params"].name, "n_slabs": m["n_slabs"],
                   "load_x": m["x"], "load_z": self.load,
                   "load_rails": ", ".join(SIDES[s] for s in sides),
                   "applied_load_z": self.load * len(sides),
                   "conventions": "x along track, y lateral to the right, z vertical downward; "
                                  "SI units"})

    def __call__(self, sample_indices, fields: Mapping[str, np.ndarray]) -> xr.Dataset:
        from vtcd.track import SlabTrack
        from vtcd.track.analyses import WheelLoad, static_response

        m = self._build()
        idx = _indices(sample_indices)
        tmpl = self.template()
        arrays = {name: np.full((idx.size,) + v.shape, np.nan) for name, v in
                  tmpl.data_vars.items()}
        status = np.zeros(idx.size, dtype=np.int16)
        messages = [""] * idx.size
        loads = [WheelLoad(m["x"], s, self.load) for s in self.RAILS[self.rails]]
        for j, i in enumerate(idx):
            try:
                values = {k: np.asarray(v[j], dtype=float) for k, v in fields.items()}
                params = m["params"].with_values(values, source=f"random field, sample {i}")
                ds = static_response(SlabTrack(params, m["n_slabs"], m["mesh"]), loads)
                out = {name: ds[name].values for name in arrays}
            except Exception as exc:  # a sample's failure is a recorded value
                status[j], messages[j] = STATUS_SAMPLE_ERROR, _one_line(exc)
                continue
            if not all(np.all(np.isfinite(v)) for v in out.values()):
                status[j], messages[j] = STATUS_NONFINITE, "non-finite static response"
                continue
            for name, v in out.items():
                arrays[name][j] = v
        return batch_dataset(tmpl, idx, arrays, status, messages)


class DynamicRunner:
    """The coupled time-domain run (:class:`vtcd.coupled.simulation.Simulation`) of every sample.

    The run configuration is the one of ``vtcd run`` (DESIGN section 6): `config_path` is a TOML
    file or None for the defaults (the paper's case), `assignments` the ``--set`` items, merged
    by :func:`vtcd.runconfig.merged_config`. The simulation is built once per process, when
    first needed (a worker builds its own: the runner pickles as its configuration only), and
    each batch runs through ``Simulation.run`` as one set of columns of the compiled kernel.

    The random keys are pad and CAM keys (``pad.stiffness_z/y``, ``pad.damping_z/y``,
    ``cam.stiffness_z/y``, ``cam.damping_z/y``), one value per pad station of the whole line,
    shared by both rails. Outputs are those of ``vtcd run`` in the user's line coordinates
    (x = 0 where recording starts), on the ``time`` records of the run; of the per-pad track
    values the run used (``pad_stiffness_z``, ``pad_stiffness_y``, ``cam_stiffness_z``) those
    of the configuration's random keys are the stored fields (not repeated as outputs), the
    others are outputs as in ``vtcd run``. Build the ensemble's spec with :meth:`spec`.
    A diverged sample has run_status 1 and NaN outputs; the samples of its batch that the stop
    cut short are run again without it, so they are unaffected.
    """

    kind = "dynamic"

    def __init__(self, config_path=None, assignments: Sequence[str] = ()):
        from vtcd.runconfig import merged_config

        self.assignments = tuple(str(a) for a in assignments)
        if isinstance(config_path, Mapping):
            if "_track_assignments" not in config_path:
                raise VtcdError("the dynamic runner takes the path of a run configuration "
                                "(or None for the defaults), or a configuration merged by "
                                "vtcd.runconfig.merged_config; got a plain mapping")
            if self.assignments:
                raise VtcdError("a merged configuration already holds its --set items: give "
                                "assignments to vtcd.runconfig.merged_config instead")
            self.config = copy.deepcopy(dict(config_path))
            self.config_path = None
        else:
            self.config_path = None if config_path is None else str(config_path)
            self.config = merged_config(config_path, list(self.assignments))
        self._prep = None
        self._template = None
        self._prepared()  # validate here, in the calling process

    @classmethod
    def from_text(cls, text: str, assignments: Sequence[str] = (),
                  base_dir: str | Path = ".") -> DynamicRunner:
        """The runner of a configuration given as TOML text (e.g. a store's ``config_text``);
        relative file names in it are taken from `base_dir`."""
        import tempfile

        from vtcd.runconfig import merged_config

        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "run.toml"
            p.write_text(text)
            cfg = merged_config(p, list(assignments))
        cfg["_dir"] = str(base_dir)
        return cls(cfg)

    def __getstate__(self):  # the simulation is rebuilt in each worker
        state = dict(self.__dict__)
        state["_prep"] = None
        state["_template"] = None
        return state

    def _prepared(self):
        if self._prep is None:
            from vtcd.runconfig import build

            self._prep = build(copy.deepcopy(self.config))
        return self._prep

    @property
    def simulation(self):
        """The built :class:`vtcd.coupled.simulation.Simulation` (this process's)."""
        return self._prepared().simulation

    def spec(self, n_samples: int, seed: int | None = None, batch_size: int = 8,
             config_text: str | None = None) -> EnsembleSpec:
        """The ensemble of this configuration's random keys, drawn as
        :func:`vtcd.runconfig.draw_fields` draws them for ``vtcd run``.

        `seed` defaults to ``run.seed``, which also seeds the irregularity; to change both,
        give ``run.seed=S`` in the runner's assignments (as ``vtcd ensemble --seed S`` does)."""
        from vtcd.runconfig import config_text as effective_text

        cfg = self.config
        return EnsembleSpec.from_config(
            cfg, n_samples, cfg.get("run", {}).get("seed", 1) if seed is None else seed,
            batch_size, cfg.get("_track_assignments", ()),
            config_text=effective_text(cfg) if config_text is None else config_text)

    def describe(self) -> dict:
        from vtcd.runconfig import config_text

        return {"kind": self.kind, "config": config_text(self.config)}

    def field_points(self, key: str) -> FieldPoints:
        from vtcd.track.operator import GROUP_KEYS

        if key not in GROUP_KEYS:
            raise VtcdError(f"the dynamic runner cannot make {key} random per sample: use a "
                            f"pad or CAM key ({', '.join(GROUP_KEYS)})")
        prep = self._prepared()
        sim = prep.simulation
        return FieldPoints(sim.n_line_pads, float(sim.params["pad.spacing"]), "pad", "x_pad",
                           np.asarray(sim.line_pad_x, dtype=float) - prep.x_offset)

    def template(self) -> xr.Dataset:
        """One sample's outputs: those of a run of one record-interval (NaN), on the ``time``
        coordinate of a whole run (``Simulation.record_times``)."""
        if self._template is None:
            self._template = self._make_template()
        return self._template

    def _make_template(self) -> xr.Dataset:
        from vtcd.runconfig import config_text

        prep = self._prepared()
        sim = prep.simulation
        short = copy.copy(sim)  # the same model, recording from the first step, for one record
        short.n_run_in, short.n_steps = 0, max(1, int(sim.settings.record_every))
        ds = self._user(short.run(None, n_samples=1).isel(sample=0, drop=True))
        times = np.asarray(sim.record_times(), dtype=float)
        skip = {"run_status"} | {k.replace(".", "_") for k in self.config.get("random", {})}
        data = {}
        for name, var in ds.data_vars.items():
            if name in skip or "sample" in var.dims:
                continue
            shape = tuple(times.size if d == "time" else var.sizes[d] for d in var.dims)
            data[name] = (var.dims, np.full(shape, np.nan, dtype=var.dtype), dict(var.attrs))
        coords = {name: c.variable for name, c in ds.coords.items()
                  if "time" not in c.dims and name != "sample"}
        coords["time"] = ("time", times, dict(ds["time"].attrs) or {"units": "s",
                                                                   "long_name": "time"})
        attrs = {k: v for k, v in ds.attrs.items() if k not in ("wall_time_s", "seed")}
        attrs.update(title="vehicle-slab-track coupled simulation, per random-track sample",
                     config=config_text(self.config))
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def _user(self, ds: xr.Dataset) -> xr.Dataset:
        """A run's Dataset in the user's line coordinates (as ``vtcd run`` writes it)."""
        from vtcd.runconfig import finish

        return finish(ds, self._prepared(), "", 0.0)

    def __call__(self, sample_indices, fields: Mapping[str, np.ndarray]) -> xr.Dataset:
        idx = _indices(sample_indices)
        tmpl = self.template()
        arrays = {name: np.full((idx.size,) + v.shape, np.nan, dtype=v.dtype)
                  for name, v in tmpl.data_vars.items()}
        status = np.zeros(idx.size, dtype=np.int16)
        messages = [""] * idx.size
        given = {k: np.asarray(v, dtype=float) for k, v in fields.items()}
        self._run_part(np.arange(idx.size), idx, given, tmpl, arrays, status, messages)
        return batch_dataset(tmpl, idx, arrays, status, messages)

    def _run_part(self, pos, idx, fields, tmpl, arrays, status, messages) -> None:
        """Run the samples at positions `pos` of the batch as one set of columns.

        The simulation stops the whole set when one sample diverges: the flagged samples are
        failed, the others run again without them (halving the set when none is flagged)."""
        sim = self._prepared().simulation
        ds = self._user(sim.run({k: v[pos] for k, v in fields.items()} or None,
                                n_samples=pos.size, sample_ids=idx[pos]))
        n_time = tmpl.sizes["time"]
        complete = ds.sizes["time"] == n_time
        if complete and not np.allclose(ds["time"].values, tmpl["time"].values, rtol=0,
                                        atol=1e-9):
            raise VtcdError("the run's record times differ from Simulation.record_times(): "
                            "the dynamic runner's template does not fit this simulation")
        t_end = float(ds["time"].values[-1]) if ds.sizes["time"] else 0.0
        st = np.asarray(ds["run_status"].values)
        diverged = f"the simulation diverged (non-finite response) by t = {t_end:.6g} s"
        for j, p in enumerate(pos):
            if st[j] != 0:
                status[p], messages[p] = STATUS_NONFINITE, diverged
            elif complete:
                if not np.all(np.isfinite(ds["wheel_rail_force_z"].values[j])):
                    status[p] = STATUS_NONFINITE
                    messages[p] = "non-finite wheel-rail force in the record"
                    continue
                for name, arr in arrays.items():
                    arr[p] = ds[name].values[j]
        if complete:
            return
        rest = pos[st == 0]
        if rest.size == pos.size:  # the set stopped early, no sample flagged
            if pos.size == 1:
                status[pos[0]], messages[pos[0]] = STATUS_NONFINITE, diverged
                return
            half = pos.size // 2
            for part in (pos[:half], pos[half:]):
                self._run_part(part, idx, fields, tmpl, arrays, status, messages)
        elif rest.size:
            self._run_part(rest, idx, fields, tmpl, arrays, status, messages)


RUNNERS: dict[str, Callable[..., Runner]] = {"dynamic": DynamicRunner, "static": StaticRunner}


def register_runner(kind: str, factory: Callable[..., Runner]) -> None:
    """Make ``factory(config, assignments, **options) -> Runner`` available as `kind`."""
    RUNNERS[str(kind)] = factory


def make_runner(kind: str, config: Mapping | None = None, assignments: Sequence[str] = (),
                **options) -> Runner:
    """The runner of `kind` ("static", "dynamic", ...) for a run configuration."""
    if kind not in RUNNERS:
        raise VtcdError(f"unknown ensemble kind {kind!r}: use one of {', '.join(sorted(RUNNERS))}")
    return RUNNERS[kind](config, assignments, **options)


# --------------------------------------------------------------------------------------------
# Running: batches, executors, the store
# --------------------------------------------------------------------------------------------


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


class EnsembleIncomplete(VtcdError):
    """Some batches were lost (a worker process died, the cluster went away); the finished
    samples are stored and ``resume=True`` computes the rest. ``summary`` says where it stands."""

    def __init__(self, message: str, summary: EnsembleSummary):
        super().__init__(message)
        self.summary = summary


@dataclass
class _BatchResult:
    indices: np.ndarray
    dataset: xr.Dataset | None
    error: str | None
    elapsed: float


def _run_batch(runner, indices: np.ndarray, fields: Mapping[str, np.ndarray]) -> _BatchResult:
    """Run one batch; an exception from the runner becomes a recorded batch failure."""
    t0 = time.perf_counter()
    try:
        ds = runner(indices, fields)
        err = None
    except Exception as exc:  # noqa: BLE001 - in batch work a failure is a recorded value
        ds, err = None, _one_line(exc)
    return _BatchResult(indices, ds, err, time.perf_counter() - t0)


_WORKER_RUNNER = None


def _init_worker(runner) -> None:  # in a spawned worker: keep the runner for all its batches
    global _WORKER_RUNNER
    _WORKER_RUNNER = runner


def _pool_task(indices, fields) -> _BatchResult:
    return _run_batch(_WORKER_RUNNER, indices, fields)


def run_ensemble(runner: Runner, spec: EnsembleSpec, store_path: str | Path, *,
                 workers: int = 1, scheduler_address: str | None = None, resume: bool = False,
                 overwrite: bool = False, retry_failed: bool = False,
                 progress: bool = True) -> EnsembleSummary:
    """Run the ensemble of `spec` with `runner` into the Zarr store `store_path`.

    The store is created first with the whole ``sample`` dimension: every sample's drawn
    fields, ``run_status`` = -1, the configuration text, the seed and the runner's options in
    the attributes. Batches run in this process (``workers=1``), in `workers` spawned local
    processes (BLAS / OpenMP / numba threads 1 each), or on the Dask cluster at
    `scheduler_address`; each finished batch is written into its region at once, by this
    process only. With ``resume=True`` an existing store is completed: only samples with
    status -1 (and > 0 too with `retry_failed`) are computed, after checking that the seed,
    samples, random keys and runner options are those of the store; without it an existing
    store is an error unless `overwrite`.

    Local workers are spawned: a script that calls this must guard its entry point with
    ``if __name__ == "__main__":`` (as the ``vtcd`` command does).

    A failing sample or batch is recorded in ``run_status`` / ``run_message``. Batches lost to
    the machinery (a worker process died) stay at -1 and :class:`EnsembleIncomplete` is raised
    at the end; an interruption (KeyboardInterrupt) keeps the finished batches. Returns an
    :class:`EnsembleSummary`.
    """
    path = Path(store_path)
    if not isinstance(runner, Runner):
        raise VtcdError(f"{type(runner).__name__} is not an ensemble Runner: it needs kind, "
                        "describe(), field_points(key), template() and __call__(sample_indices, "
                        "fields) (see vtcd.ensemble.StaticRunner)")
    _check_executor(workers, scheduler_address)
    points = {k.key: runner.field_points(k.key) for k in spec.keys}
    template = runner.template()
    _check_template(template, spec, points)
    t0 = time.perf_counter()
    exists = _is_store(path)
    if path.exists() and not exists:
        raise VtcdError(f"{path} exists and is not a Zarr store: choose another output path")
    if exists and not resume and not overwrite:
        raise VtcdError(f"{path} already exists: pass resume=True (--resume) to complete "
                        "it, overwrite=True (--overwrite) to replace it, or another path")
    if exists and resume:
        _check_resume(path, spec, runner, template, points)
    else:
        _create_store(path, spec, runner, template, points)

    store = xr.open_zarr(path)
    chunk = int(store["run_status"].encoding.get("chunks", (spec.batch_size,))[0])
    status = store["run_status"].values
    todo = status == STATUS_NOT_RUN
    if retry_failed:
        todo |= status > 0
    batches = list(_batches(np.flatnonzero(todo), min(spec.batch_size, chunk), chunk))
    names = [k.variable for k in spec.keys]

    def fields_of(idx: np.ndarray) -> dict[str, np.ndarray]:
        sl = slice(int(idx[0]), int(idx[-1]) + 1)
        return {k.key: np.asarray(store[v].isel(sample=sl).values)
                for k, v in zip(spec.keys, names)}

    writer = _Writer(path, template)
    computed: list[int] = []
    lost: list[str] = []
    n_todo = int(todo.sum())
    with _progress(progress, n_todo, path.name) as advance:
        def handle(idx, res: _BatchResult | None, error: str | None = None):
            if res is None:  # lost to the machinery: stays "not run"
                lost.append(f"samples {idx[0]}-{idx[-1]}: {error}")
                advance(len(idx), 0)
                return
            n_bad = writer.write(idx, res)
            computed.extend(int(i) for i in idx)
            advance(len(idx), n_bad)

        if not batches:
            how = "nothing left to compute"
        elif scheduler_address is not None:
            how = _run_dask(runner, batches, fields_of, handle, scheduler_address)
        elif workers > 1 and len(batches) > 1:
            how = _run_pool(runner, batches, fields_of, handle, workers)
        else:
            how = "this process"
            for idx in batches:
                handle(idx, _run_batch(runner, idx, fields_of(idx)))
    store.close()
    summary = _summary(path, spec.n_samples, computed, time.perf_counter() - t0, how)
    if lost:
        raise EnsembleIncomplete(
            f"{len(lost)} batch(es) lost ({lost[0]}); {summary.n_samples - summary.n_not_run} "
            f"samples are stored in {path}: run again with resume=True (--resume) to compute "
            f"the {summary.n_not_run} not run", summary)
    return summary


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


def _check_executor(workers, scheduler_address) -> None:
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise VtcdError(f"workers={workers!r} must be a positive integer (1 = run in this "
                        "process; the machine has "
                        f"{_cpu_count()} cores)")
    if scheduler_address is not None and workers != 1:
        raise VtcdError("give either workers (local processes) or scheduler_address (a Dask "
                        "cluster), not both")


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _batches(todo: np.ndarray, size: int, chunk: int) -> Iterator[np.ndarray]:
    """Contiguous runs of `todo`, cut at store-chunk boundaries and at `size` samples."""
    if todo.size == 0:
        return
    cuts = np.flatnonzero((np.diff(todo) != 1) | (np.diff(todo // chunk) != 0)) + 1
    for run in np.split(todo, cuts):
        for k in range(0, run.size, size):
            yield run[k:k + size]


def _window(submit, wait_any, batches, window, handle, lost_error) -> None:
    """Keep up to `window` batches in flight; hand each to `handle` as it finishes."""
    pending: dict = {}
    queue = iter(batches)
    broken: str | None = None
    while True:
        while broken is None and len(pending) < window:
            idx = next(queue, None)
            if idx is None:
                break
            try:
                pending[submit(idx)] = idx
            except Exception as exc:  # the executor is gone: the rest is not run
                broken = _one_line(exc)
                handle(idx, None, broken)
        if not pending:
            break
        for fut in wait_any(list(pending)):
            idx = pending.pop(fut)
            try:
                res = fut.result()
            except Exception as exc:  # a worker died, the batch was lost in transit, ...
                handle(idx, None, lost_error(exc))
                continue
            handle(idx, res)
    if broken is not None:
        for idx in queue:
            handle(idx, None, broken)


def _run_pool(runner, batches, fields_of, handle, workers) -> str:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with _single_threaded_children():
        pool = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_worker, initargs=(runner,))
        try:
            _window(lambda idx: pool.submit(_pool_task, idx, fields_of(idx)),
                    lambda fs: wait(fs, return_when=FIRST_COMPLETED).done,
                    batches, 2 * workers, handle, _one_line)
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
    return f"{workers} local worker processes"


def _stop_pool(pool) -> None:
    """Cancel what has not started and end the worker processes this pool started."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def _run_dask(runner, batches, fields_of, handle, address) -> str:
    try:
        import distributed
    except ImportError:
        raise VtcdError("scheduler_address needs dask.distributed: install the ensemble extra "
                        "(pip install 'vtcd[ensemble]')") from None
    try:
        client = distributed.Client(address, set_as_default=False, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise VtcdError(f"cannot reach the Dask scheduler at {address!r} ({_one_line(exc)}): "
                        "start one (dask scheduler; dask worker ADDRESS --nthreads 1) or check "
                        "the address") from None
    futures: list = []
    try:
        nthreads = sum(client.nthreads().values()) or 1
        remote_runner = client.scatter(runner, broadcast=True, hash=False)

        def submit(idx):
            fut = client.submit(_run_batch, remote_runner, idx, fields_of(idx), pure=False)
            futures.append(fut)
            return fut

        with client.as_current():  # distributed.wait looks for the current client
            _window(submit,
                    lambda fs: distributed.wait(fs, return_when="FIRST_COMPLETED").done,
                    batches, 2 * nthreads, handle, _one_line)
        how = f"Dask cluster at {address} ({nthreads} worker threads)"
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()
    return how


@contextmanager
def _single_threaded_children():
    """Processes started inside see OMP/OPENBLAS/MKL/NUMBA_NUM_THREADS = 1 (DESIGN section 4)."""
    old = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update({k: "1" for k in THREAD_ENV})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextmanager
def _progress(enabled: bool, total: int, label: str):
    """A rich progress bar with ETA; yields advance(n_samples, n_failed)."""
    if not enabled or total == 0:
        yield lambda n, bad: None
        return
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    failed = [0]
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("samples, {task.fields[failed]} failed"), TimeElapsedColumn(),
                  TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True)) as bar:
        task = bar.add_task(label, total=total, failed=0)

        def advance(n, bad):
            failed[0] += bad
            bar.update(task, advance=n, failed=failed[0])

        yield advance


# --------------------------------------------------------------------------------------------
# The store
# --------------------------------------------------------------------------------------------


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
        "run_status_codes": "; ".join(f"{k} {v}" for k, v in STATUS_CODES.items()),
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
                          {"long_name": "run status", "units": "1",
                           "flag_values": list(STATUS_CODES),
                           "flag_meanings": " ".join(v.replace(" ", "_")
                                                     for v in STATUS_CODES.values())})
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


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------


def _check_count(name: str, value, what: str) -> None:
    if not _is_int(value) or value < 1:
        raise VtcdError(f"{name}={value!r} must be a positive integer ({what})")


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, VtcdError) else f"{type(exc).__name__}: {text}"


def _clip(text: str) -> str:
    return text if len(text) <= MESSAGE_CHARS else text[:MESSAGE_CHARS - 3] + "..."


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if callable(value):
        return getattr(value, "__name__", repr(value))
    return value
