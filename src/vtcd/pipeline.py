"""The run pipeline: configuration -> built model -> drawn fields -> run -> finished result.

>>> import vtcd
>>> ds = vtcd.run(set=["line.length=2", "line.run_in=1", "random=none",
...                    "irregularity.spectrum=none"])
>>> float(ds["vehicle_position"][0]) == 0.0   # user line coordinates
True

:func:`build` makes a :class:`BuiltRun` once (track window, vehicle, contact tables,
irregularity); :meth:`BuiltRun.run` runs any samples on it and returns the finished Dataset,
as ``vtcd run`` writes it: positions in the user's line coordinates (x = 0 where recording
starts, the car-body centre runs from 0 to ``line.length``), the effective configuration as
TOML in ``attrs["config"]``, the seed, the wall time and the Sperling ride indices.
Sample i's random fields are drawn from its own seed stream (:func:`vtcd.fields.draw_by_sample`
with base seed ``run.seed``), so sample 0 of a run is sample 0 of the ensemble of the same
configuration, whatever the batching.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from vtcd.config import RunConfig, as_config
from vtcd.errors import ParameterError

__all__ = ["BuiltRun", "build", "run", "add_ride_indices"]


class BuiltRun:
    """A run configuration built once, ready to run many samples.

    ``simulation`` is the :class:`vtcd.coupled.simulation.Simulation`; ``x_origin`` the internal line
    position of the user's x = 0. It pickles as its configuration only (a worker process
    builds its own model when it unpickles it)."""

    def __init__(self, config: RunConfig):
        self.config = config
        self._build()

    def __reduce__(self):
        return (BuiltRun, (self.config,))

    @property
    def seed(self) -> int:
        return self.config.run.seed

    @property
    def line_pad_x(self) -> np.ndarray:
        """Pad-station positions of the whole line in user coordinates (m)."""
        return np.asarray(self.simulation.line_pad_x, dtype=float) - self.x_origin

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        from vtcd.coupled.integrators import Zhai
        from vtcd.coupled.simulation import RunSettings, Simulation, start_position

        cfg = self.config
        track = cfg.track_parameters()
        vehicle = _vehicle(cfg)
        tables = _contact_tables(cfg, vehicle, track)
        line, opts = cfg.line, cfg.run
        pitch = track["slab.length"] + track["slab.gap"]
        self.x_origin = start_position(line.window_slabs, pitch) + line.run_in
        settings = RunSettings(
            speed=opts.speed, dt=opts.dt, length=line.length, run_in=line.run_in,
            window=line.window, window_slabs=line.window_slabs,
            rail_elements_per_bay=line.rail_elements_per_bay, record_every=cfg.record.every,
            probes=tuple(p + self.x_origin for p in cfg.probes), backend=opts.backend,
            zhai=Zhai(opts.psi, opts.phi))
        window_track, per_pad = _split_per_pad(track)
        n_line_slabs = line.window_slabs + int(np.ceil((line.run_in + line.length) / pitch)) + 1
        irr = self._irregularity(n_line_slabs * pitch, _half_vehicle(vehicle))
        self.simulation = Simulation(vehicle, window_track, tables, irr, settings)
        self.fixed_fields = _check_per_pad(per_pad, self.simulation.n_line_pads, line.window)
        self.random_fields_spec = _random_fields(cfg, track,
                                                 float(track["pad.spacing"]))

    def _irregularity(self, total: float, half_vehicle: float):
        """The rail irregularity in internal line coordinates (None: a smooth track)."""
        from vtcd.irregularity import read_csv, synthesize

        cfg, sec = self.config, self.config.irregularity
        if sec.smooth:
            return None
        if sec.file is None:  # synthesised over the whole line from internal x = 0
            raw = synthesize(sec.spectrum, total, sec.dx, sec.wavelength_min,
                             sec.wavelength_max, cfg.irregularity_seed)
            shift = 0.0
        else:  # a measured file in user coordinates
            raw, shift = read_csv(cfg.path(sec.file), units=sec.units), self.x_origin
            _check_coverage(raw, cfg, half_vehicle)
        return raw.on_rails(shift)

    # ------------------------------------------------------------------ fields and runs
    def random_fields(self, sample_indices: Iterable[int]) -> dict[str, np.ndarray]:
        """The random track fields of the samples: ``{key: (len(indices), n_line_pads)}``
        (``{}`` when nothing is random)."""
        from vtcd.fields import draw_by_sample

        idx = [int(i) for i in sample_indices]
        if not self.random_fields_spec or not idx:
            return {}
        n = self.simulation.n_line_pads
        return draw_by_sample(self.random_fields_spec, {k: n for k in self.random_fields_spec},
                              self.seed, idx)

    def fields(self, sample_indices: Iterable[int]) -> dict[str, np.ndarray]:
        """Every per-sample track field of the samples: the random ones and the values given
        per pad in the configuration (the same for every sample)."""
        idx = [int(i) for i in sample_indices]
        out = self.random_fields(idx)
        for key, values in self.fixed_fields.items():
            if key not in out:
                out[key] = np.repeat(values[None], len(idx), axis=0)
        return out

    def run(self, samples: int | Iterable[int] | None = None, *, progress: bool = False,
            fields: dict | None = None):
        """Run samples and return the finished Dataset.

        `samples` None: sample 0, without a ``sample`` dimension (as ``vtcd run``); an int n:
        samples 0 .. n-1; else the sample indices. `fields` replaces the drawn fields
        (``{key: (n_samples, n_line_pads[, 2])}``)."""
        single = samples is None
        idx = [0] if single else (list(range(int(samples))) if isinstance(samples, int)
                                  else [int(i) for i in samples])
        if not idx:
            raise ParameterError("samples: give at least one sample (a count >= 1 or indices)")
        use = self.fields(idx) if fields is None else fields
        t0 = time.perf_counter()
        ds = self.simulation.run(use or None, n_samples=len(idx), progress=progress,
                                 sample_ids=np.asarray(idx))
        wall = time.perf_counter() - t0
        if single:
            ds = ds.isel(sample=0, drop=True)
        return self.finish(ds, wall)

    def finish(self, ds, wall: float = 0.0):
        """A simulation's Dataset in user line coordinates, with the configuration text, the
        seed, the wall time (s) and the ride indices."""
        off = self.x_origin
        ds = ds.assign_coords(x_pad=ds["x_pad"] - off)
        if "probe" in ds.coords:
            ds = ds.assign_coords(probe=ds["probe"] - off)
        ds["vehicle_position"] = ds["vehicle_position"] - off
        ds["vehicle_position"].attrs.update(units="m", long_name="car-body centre position")
        ds.attrs.update(config=self.config.to_toml(), seed=self.seed,
                        wall_time_s=round(wall, 3), line_origin="x = 0 where recording starts")
        return add_ride_indices(ds)


def build(config: RunConfig | str | Path | None = None, set: Sequence[str] = ()):
    """A :class:`BuiltRun` of a configuration (a RunConfig, a TOML path or None for the
    defaults, the paper's case) with the ``--set`` items `set`."""
    return BuiltRun(as_config(config, set))


def run(config: RunConfig | str | Path | None = None, samples=None, *,
        set: Sequence[str] = (), progress: bool = False):
    """Build and run a configuration: the finished Dataset (see :meth:`BuiltRun.run`)."""
    return build(config, set).run(samples, progress=progress)


# --------------------------------------------------------------------------------------------
# Pieces of the build
# --------------------------------------------------------------------------------------------


def _vehicle(cfg: RunConfig):
    from vtcd.vehicle import build_vehicle

    return build_vehicle(cfg.vehicle_parameters())


def _half_vehicle(vehicle) -> float:
    """Distance (m) from the car-body centre to the outermost wheelset."""
    return float(np.max(np.abs([vehicle.body(w).position[0] for w in vehicle.wheelsets])))


def _contact_tables(cfg: RunConfig, vehicle, track):
    from vtcd.contact.wheelrail import ContactMaterial, build_tables

    c = cfg.contact
    material = ContactMaterial(c.shear_modulus, c.poisson_ratio, c.friction)
    return build_tables(_profile_name(cfg, c.wheel), _profile_name(cfg, c.rail),
                        vehicle.rolling_radius, material, gauge=track["track.gauge"],
                        step=c.table_step)


def _profile_name(cfg: RunConfig, name: str) -> str:
    """A built-in profile name as it is; a profile file relative to the configuration."""
    return str(cfg.path(name)) if Path(name).suffix else name


def _split_per_pad(track):
    """The track with per-pad arrays of pad and CAM keys replaced by their mean (the window is
    built from it), and those arrays ``{key: values}`` (run as per-sample fields)."""
    from vtcd.track.operator import STATION_KEYS

    arrays = {k: np.asarray(track[k], dtype=float) for k in STATION_KEYS
              if isinstance(track[k], np.ndarray) and track[k].ndim > 0}
    if not arrays:
        return track, {}
    means = {k: float(v.mean()) for k, v in arrays.items()}
    return track.with_values(means, source="mean of the per-pad values"), arrays


def _check_per_pad(arrays: dict, n_pads: int, window: str) -> dict[str, np.ndarray]:
    for key, v in arrays.items():
        if v.shape not in ((n_pads,), (n_pads, 2)):
            raise ParameterError(
                f"{key} has {v.shape[0]} values; this line ({window} window, run-in and "
                f"recorded length) has {n_pads} pad stations: give one value per pad station "
                f"({n_pads}), per station and rail ({n_pads} rows of 2), a single number or an "
                "expression in x")
    return arrays


def _random_fields(cfg: RunConfig, track, spacing: float) -> dict:
    """``{key: RandomField}`` of the ``[random]`` tables, on pad stations `spacing` m apart."""
    from vtcd.errors import VtcdError
    from vtcd.track.operator import STATION_KEYS

    out = {}
    for table in cfg.random:
        where = f'[random."{table.key}"]'
        if table.key not in STATION_KEYS:
            raise ParameterError(f"{where}: a run can make only pad and CAM keys random "
                                 f"({', '.join(STATION_KEYS)})")
        mean = table.mean if table.mean is not None else track[table.key]
        if callable(mean) or np.ndim(mean) != 0:
            raise ParameterError(f"{where}: the track gives {table.key} per pad, so the mean "
                                 f"of the random field is unknown; give mean = ... in {where}")
        try:
            out[table.key] = table.field(float(mean), spacing)
        except VtcdError as exc:
            raise ParameterError(f"{where}: {exc}") from None
    return out


def _check_coverage(raw, cfg: RunConfig, half_vehicle: float) -> None:
    """A measured profile must cover the recorded line; where the wheels run past its ends
    (the run-in, the overhang of the wheelsets) its end values are held, with a warning."""
    x0, x1 = raw.x0, float(raw.x[-1])
    length, tol = cfg.line.length, 1e-6
    if x0 > tol or x1 < length - tol:
        raise ParameterError(f"{cfg.irregularity.file}: the profile covers x = {x0:g} to "
                             f"{x1:g} m; the recorded line needs x = 0 to {length:g} m (x = 0 "
                             "where recording starts)")
    need0, need1 = -half_vehicle, length + half_vehicle
    if x0 > need0 + tol or x1 < need1 - tol:
        warnings.warn(f"{cfg.irregularity.file}: the wheelsets reach x = {need0:g} to "
                      f"{need1:g} m while recording; the profile covers {x0:g} to {x1:g} m and "
                      "its end values are held beyond", stacklevel=3)


def add_ride_indices(ds):
    """Sperling ride indices of the car-body accelerations at each position (GB 5599)."""
    from vtcd.indices import sperling_or_nan

    t = ds["time"].values
    fs = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 1.0
    for comp, direction in (("z", "vertical"), ("y", "lateral")):
        acc = ds[f"carbody_acceleration_{comp}"].transpose(..., "position", "time")
        # one index per position (and sample); NaN for a record under 16 samples
        flat = acc.values.reshape(int(np.prod(acc.shape[:-1])), t.size)  # t.size may be 0
        vals = np.array([sperling_or_nan(a, fs, direction) for a in flat])
        vals = vals.reshape(acc.shape[:-1])
        ds[f"sperling_index_{comp}"] = (acc.dims[:-1], vals,
                                        {"units": "1", "long_name": f"Sperling ride index, "
                                         f"{direction} (GB 5599, 0.5-40 Hz)"})
    return ds
