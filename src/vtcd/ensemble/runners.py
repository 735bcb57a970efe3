"""Runners: the per-batch simulate functions of an ensemble.

A :class:`Runner` maps ``(sample_indices, fields)`` to an ``xarray.Dataset`` with a leading
``sample`` dimension and a ``run_status(sample)`` (0 ok, > 0 failed; codes in
:mod:`vtcd.ensemble.status`): a failed sample is a recorded value, never an exception.
:class:`DynamicRunner` (kind "dynamic", the default of ``vtcd ensemble``) runs the coupled
vehicle-track simulation of ``vtcd run`` per sample, a batch as one set of columns of the
compiled kernel; :class:`StaticRunner` is a real, cheap one: the static response of the slab
track under wheel loads, per sample with its own random track. Further kinds are added with
:func:`register_runner`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import xarray as xr

from vtcd.ensemble.spec import EnsembleSpec, FieldPoints, _indices, apply_config_assignments
from vtcd.ensemble.status import (
    MESSAGE_CHARS,
    STATUS_NONFINITE,
    STATUS_SAMPLE_ERROR,
    _clip,
    _one_line,
)
from vtcd.errors import VtcdError

__all__ = ["Runner", "batch_dataset", "StaticRunner", "DynamicRunner", "RUNNERS",
           "register_runner", "make_runner"]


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
    * optionally ``input_files()``: the files its configuration names; their SHA-256 is stored
      and a resume refuses changed files.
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

    def __init__(self, config=None, assignments: Sequence[str] = (), *,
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

    def input_files(self) -> list[Path]:
        """The files the configuration and the ``--set`` items name (hashed in the store)."""
        from vtcd.ensemble.integrity import input_files

        return input_files(self.config)

    def __getstate__(self):  # the model is rebuilt in each worker (it holds closures)
        state = dict(self.__dict__)
        state["_model"] = None
        return state

    def _build(self) -> dict:
        if self._model is None:
            from vtcd.track import TrackMesh, n_slabs_for_length
            from vtcd.track.layout import TrackLayout

            params = self.config.track_parameters()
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
    """The coupled time-domain run of every sample, through the run pipeline of ``vtcd run``.

    The run configuration is the one of ``vtcd run``: `config_path` is a TOML file, a
    :class:`vtcd.config.RunConfig` or None for the defaults (the paper's case), `assignments`
    the ``--set`` items. The model is built once per process, when first needed, as a
    :class:`vtcd.pipeline.BuiltRun` (a worker builds its own: the runner pickles as its
    configuration only), and each batch runs through :meth:`~vtcd.pipeline.BuiltRun.run` as one
    set of columns of the compiled kernel, with the batch's fields from the store (and the
    configuration's fixed per-pad values).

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
        from vtcd.config import RunConfig, as_config

        self.assignments = tuple(str(a) for a in assignments)
        if isinstance(config_path, Mapping):
            raise VtcdError("the dynamic runner takes the path of a run configuration, a "
                            "vtcd.config.RunConfig or None for the defaults; got a plain mapping")
        self.config_path = (None if config_path is None or isinstance(config_path, RunConfig)
                            else str(config_path))
        self.config = as_config(config_path, self.assignments)
        self._prep = None
        self._template = None
        self._prepared()  # validate here, in the calling process

    @classmethod
    def from_text(cls, text: str, assignments: Sequence[str] = (),
                  base_dir: str | Path = ".") -> DynamicRunner:
        """The runner of a configuration given as TOML text (e.g. a store's ``config_text``);
        relative file names in it are taken from `base_dir`."""
        from vtcd.config import RunConfig

        return cls(RunConfig.from_text(text, base_dir, list(assignments),
                                       origin="stored configuration"))

    def input_files(self) -> list[Path]:
        """The files the run configuration names (hashed in the store)."""
        from vtcd.ensemble.integrity import input_files

        return input_files(self.config)

    def __getstate__(self):  # the simulation is rebuilt in each worker
        state = dict(self.__dict__)
        state["_prep"] = None
        state["_template"] = None
        return state

    def _prepared(self):
        """This process's :class:`vtcd.pipeline.BuiltRun`."""
        if self._prep is None:
            from vtcd.pipeline import build

            self._prep = build(self.config)
        return self._prep

    @property
    def simulation(self):
        """The built simulation (this process's)."""
        return self._prepared().simulation

    def spec(self, n_samples: int, seed: int | None = None, batch_size: int = 8,
             config_text: str | None = None) -> EnsembleSpec:
        """The ensemble of this configuration's random keys, drawn as
        :meth:`vtcd.pipeline.BuiltRun.random_fields` draws them for ``vtcd run``.

        `seed` defaults to ``run.seed``, which also seeds the irregularity; to change both,
        give ``run.seed=S`` in the runner's assignments (as ``vtcd ensemble --seed S`` does)."""
        cfg = self.config
        return EnsembleSpec.from_config(
            cfg, n_samples, cfg.run.seed if seed is None else seed, batch_size,
            config_text=cfg.to_toml() if config_text is None else config_text)

    def describe(self) -> dict:
        return {"kind": self.kind, "config": self.config.to_toml()}

    def field_points(self, key: str) -> FieldPoints:
        from vtcd.track.operator import STATION_KEYS

        if key not in STATION_KEYS:
            raise VtcdError(f"the dynamic runner cannot make {key} random per sample: use a "
                            f"pad or CAM key ({', '.join(STATION_KEYS)})")
        built = self._prepared()
        sim = built.simulation
        return FieldPoints(sim.n_line_pads, float(sim.params["pad.spacing"]), "pad", "x_pad",
                           built.line_pad_x)

    def template(self) -> xr.Dataset:
        """One sample's outputs: those of a run of one record-interval (NaN), on the ``time``
        coordinate of a whole run (``Simulation.record_times``)."""
        if self._template is None:
            self._template = self._make_template()
        return self._template

    def _make_template(self) -> xr.Dataset:
        built = self._prepared()
        sim = built.simulation
        short = copy.copy(sim)  # the same model, recording from the first step, for one record
        short.n_run_in, short.n_steps = 0, max(1, int(sim.settings.record_every))
        ds = built.finish(short.run(None, n_samples=1).isel(sample=0, drop=True))
        times = np.asarray(sim.record_times(), dtype=float)
        skip = {"run_status"} | {t.key.replace(".", "_") for t in self.config.random}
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
                     config=self.config.to_toml())
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def __call__(self, sample_indices, fields: Mapping[str, np.ndarray]) -> xr.Dataset:
        idx = _indices(sample_indices)
        tmpl = self.template()
        arrays = {name: np.full((idx.size,) + v.shape, np.nan, dtype=v.dtype)
                  for name, v in tmpl.data_vars.items()}
        status = np.zeros(idx.size, dtype=np.int16)
        messages = [""] * idx.size
        given = {key: np.repeat(values[None], idx.size, axis=0)
                 for key, values in self._prepared().fixed_fields.items()}
        given.update({k: np.asarray(v, dtype=float) for k, v in fields.items()})
        self._run_part(np.arange(idx.size), idx, given, tmpl, arrays, status, messages)
        return batch_dataset(tmpl, idx, arrays, status, messages)

    def _run_part(self, pos, idx, fields, tmpl, arrays, status, messages) -> None:
        """Run the samples at positions `pos` of the batch as one set of columns.

        The simulation stops the whole set when one sample diverges: the flagged samples are
        failed, the others run again without them (halving the set when none is flagged)."""
        ds = self._prepared().run(idx[pos], fields={k: v[pos] for k, v in fields.items()})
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

