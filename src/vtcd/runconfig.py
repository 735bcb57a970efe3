"""From a run configuration (DESIGN.md section 6) to a ready Simulation and its fields.

Line coordinates seen by the user: x = 0 where recording starts (after the run-in) and the
vehicle's car-body centre runs from 0 to ``line.length``. Probes and pad positions in results
use these coordinates.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from vtcd.config import (SECTIONS, read_config, split_assignments, track_parameters,
                         vehicle_parameters)
from vtcd.errors import ParameterError
from vtcd.params import schema

DEFAULT_CONFIG: dict[str, Any] = {
    "vehicle": {"set": "seed-paper-vehicle"},
    "track": {"set": "seed-paper-slab-track"},
    "line": {"length": 500.0, "window": "cyclic", "window_slabs": 8, "run_in": 30.0},
    "run": {"speed": 300 / 3.6, "dt": 5.0e-5, "integrator": "zhai", "seed": 1,
            "backend": "numba"},
    "irregularity": {"spectrum": "tbt3352", "wavelength_min": 1.0, "wavelength_max": 120.0},
    "random": {"pad.stiffness_z": {"distribution": "normal", "cv": 0.2,
                                   "correlation_length": 0.0}},
    "record": {"every": 10, "probes": [250.0]},
    "contact": {"wheel": "s1002", "rail": "chn60", "friction": 0.3,
                "shear_modulus": 8.0e10, "poisson_ratio": 0.28},
}
KNOWN = {
    "line": {"length", "window", "window_slabs", "run_in", "rail_elements_per_bay"},
    "run": {"speed", "dt", "integrator", "seed", "backend", "psi", "phi"},
    "record": {"every", "probes"},
    "contact": {"wheel", "rail", "friction", "shear_modulus", "poisson_ratio"},
}


def merged_config(path=None, assignments=()) -> dict[str, Any]:
    """Defaults, then the file, then ``--set`` entries (track keys go to [track])."""
    cfg = copy.deepcopy(DEFAULT_CONFIG)
    user = read_config(path)
    base_dir = user.pop("_dir", None)
    for section, table in user.items():
        if section == "random":
            cfg["random"] = dict(table)  # the file's random keys replace the defaults
        elif section in ("irregularity",) and ("file" in table or "spectrum" in table):
            cfg[section] = dict(table)
        else:
            cfg.setdefault(section, {}).update(table)
    track_over, other = split_assignments([a for a in assignments if not a.startswith("random")],
                                          schema("track"))
    for item in assignments:
        if item.startswith("random"):
            _set_random(cfg, item)
    cfg["_vehicle_assignments"] = []
    for key, value in other.items():
        section, sub = key.split(".", 1)
        if section == "vehicle" and sub != "set":
            cfg["_vehicle_assignments"].append(f"{sub}={_literal(value)}")
            continue
        if section in KNOWN and sub not in KNOWN[section]:
            raise ParameterError(f"[{section}] has no key {sub!r}; valid: "
                                 f"{', '.join(sorted(KNOWN[section]))}")
        if section == "irregularity" and sub in ("file", "spectrum"):
            cfg["irregularity"].pop("file" if sub == "spectrum" else "spectrum", None)
        cfg.setdefault(section, {})[sub] = value
    cfg["_track_assignments"] = [f"{k}={_literal(v)}" for k, v in track_over.items()]
    cfg["_dir"] = base_dir
    return cfg


def _literal(v):
    return f'"{v}"' if isinstance(v, str) else repr(v)


def _set_random(cfg, item: str):
    """``random=none`` clears the random keys; ``random.pad.stiffness_z.cv=0.1`` sets one."""
    from vtcd.params import parse_assignment

    key, value = parse_assignment(item)
    if key == "random":
        if str(value).lower() != "none":
            raise ParameterError("--set random=none is the only whole-section form; set a key "
                                 "as random.pad.stiffness_z.cv=0.2")
        cfg["random"] = {}
        return
    parts = key.split(".")
    if len(parts) != 4:
        raise ParameterError(f"--set {item!r}: use random.GROUP.KEY.FIELD=VALUE, e.g. "
                             "random.pad.stiffness_z.cv=0.2")
    name = ".".join(parts[1:3])
    cfg["random"].setdefault(name, {"distribution": "normal", "cv": 0.2})[parts[3]] = value


@dataclass
class Prepared:
    simulation: Any
    config: dict
    x_offset: float          # internal line coordinate of the user's x = 0
    seed: int


def build(cfg: dict):
    """Simulation, irregularity and settings from a merged configuration."""
    from vtcd.contact.wheelrail import ContactMaterial, build_tables
    from vtcd.irregularity import from_config as irregularity_from_config
    from vtcd.coupled.simulation import RunSettings, Simulation
    from vtcd.coupled.system import Irregularity
    from vtcd.vehicle import build_vehicle

    track = track_parameters({"track": dict(cfg.get("track", {})), "_dir": cfg.get("_dir")},
                             cfg.get("_track_assignments", []))
    vehicle = build_vehicle(vehicle_parameters({"vehicle": dict(cfg.get("vehicle", {})),
                                                "_dir": cfg.get("_dir")},
                                               cfg.get("_vehicle_assignments", [])))
    c = cfg["contact"]
    tables = build_tables(c["wheel"], c["rail"], vehicle.rolling_radius,
                          ContactMaterial(float(c["shear_modulus"]), float(c["poisson_ratio"]),
                                          float(c["friction"])), gauge=track["track.gauge"])
    line, run, rec = cfg["line"], cfg["run"], cfg["record"]
    if run.get("integrator", "zhai") != "zhai":
        raise ParameterError(f"run.integrator = {run['integrator']!r}: the coupled simulation "
                             "integrates with 'zhai' (Newmark serves the linear checks)")
    from vtcd.coupled.integrators import Zhai

    pitch = track["slab.length"] + track["slab.gap"]
    from vtcd.coupled.simulation import start_position

    x_offset = start_position(int(line.get("window_slabs", 8)), pitch) + \
        float(line.get("run_in", 30.0))
    probes = tuple(float(p) + x_offset for p in rec.get("probes", []))
    settings = RunSettings(speed=float(run["speed"]), dt=float(run["dt"]),
                           length=float(line["length"]), run_in=float(line.get("run_in", 30.0)),
                           window=str(line.get("window", "cyclic")),
                           window_slabs=int(line.get("window_slabs", 8)),
                           rail_elements_per_bay=int(line.get("rail_elements_per_bay", 2)),
                           record_every=int(rec.get("every", 10)), probes=probes,
                           backend=str(run.get("backend", "numba")),
                           zhai=Zhai(float(run.get("psi", 0.5)), float(run.get("phi", 0.5))))
    seed = int(run.get("seed", 1))
    n_line_slabs = settings.window_slabs + int(np.ceil((settings.run_in + settings.length)
                                                       / pitch)) + 1
    total = n_line_slabs * pitch
    irr_cfg = dict(cfg.get("irregularity", {}))
    if str(irr_cfg.get("spectrum", "")).lower() == "none":
        irr = None
    else:
        if "file" not in irr_cfg:
            irr_cfg.setdefault("seed", seed)
        raw = irregularity_from_config(irr_cfg, total if "file" not in irr_cfg else
                                       settings.length, seed=seed, base_dir=cfg.get("_dir"))
        z, y = raw.rails()
        x0 = raw.x0 + (x_offset if "file" in irr_cfg else 0.0)
        irr = Irregularity(x0, raw.dx, np.ascontiguousarray(z), np.ascontiguousarray(y))
    sim = Simulation(vehicle, track, tables, irr, settings)
    return Prepared(sim, cfg, x_offset, seed)


def config_text(cfg: dict) -> str:
    """The effective configuration as TOML-like text (stored in result attributes)."""
    lines = []
    for section in SECTIONS + ("contact",):
        table = cfg.get(section)
        if not table:
            continue
        lines.append(f"[{section}]")
        for k, v in table.items():
            lines.append(f"{k} = {v!r}")
    if cfg.get("_track_assignments"):
        lines.append("# --set " + " ".join(cfg["_track_assignments"]))
    return "\n".join(lines)


def finish(ds, prep, text: str, wall: float):
    """User line coordinates, the config text and the wall time in the result."""
    ds = ds.assign_coords(x_pad=ds["x_pad"] - prep.x_offset)
    if "probe" in ds.coords:
        ds = ds.assign_coords(probe=ds["probe"] - prep.x_offset)
    ds["vehicle_position"] = ds["vehicle_position"] - prep.x_offset
    ds["vehicle_position"].attrs.update(units="m", long_name="car-body centre position")
    ds.attrs.update(config=text, seed=prep.seed, wall_time_s=round(wall, 3),
                    line_origin="x = 0 where recording starts")
    return add_ride_indices(ds)


def add_ride_indices(ds):
    """Sperling ride indices of the car-body accelerations at each position (GB 5599)."""
    import numpy as np

    from vtcd.indices import sperling_index

    t = ds["time"].values
    fs = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 1.0
    for comp, direction in (("z", "vertical"), ("y", "lateral")):
        acc = ds[f"carbody_acceleration_{comp}"].transpose(..., "position", "time")
        # one index per position (and sample); NaN for a record under 16 samples
        flat = acc.values.reshape(int(np.prod(acc.shape[:-1])), t.size)
        vals = np.array([sperling_index(a, fs, direction)
                         if t.size >= 16 and np.all(np.isfinite(a)) else np.nan
                         for a in flat]).reshape(acc.shape[:-1])
        ds[f"sperling_index_{comp}"] = (acc.dims[:-1], vals,
                                        {"units": "1", "long_name": f"Sperling ride index, "
                                         f"{direction} (GB 5599, 0.5-40 Hz)"})
    return ds
