"""Run configuration (DESIGN.md section 6): one TOML file, overridable with ``--set``.

This module resolves the ``[track]`` section into a validated track ParameterSet. A value given
for a track key may be a number, a list (one value per pad / element), a path to a ``.csv``,
``.txt`` or ``.npy`` file of such values, or an expression in ``x`` and ``y`` (m), e.g.
``where((x > 30) & (x < 35), 2e7, 4e7)``, checked and evaluated by ``vtcd.expression``
(never by ``eval``).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from vtcd.errors import ParameterError
from vtcd.expression import expression
from vtcd.params import ParameterSet, load_set, parse_assignment, schema

DEFAULT_TRACK = "seed-paper-slab-track"
DEFAULT_VEHICLE = "seed-paper-vehicle"
SECTIONS = ("vehicle", "track", "line", "run", "irregularity", "random", "record")



def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a dict, with one-line errors for a missing or malformed file."""
    p = Path(path)
    if not p.exists():
        raise ParameterError(f"configuration file {str(p)!r} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{p}: not valid TOML ({exc})") from None


def read_config(path: str | Path | None) -> dict[str, Any]:
    """Read a run-configuration TOML file (or a track parameter file) into a dict."""
    if path is None:
        return {}
    p = Path(path)
    doc = read_toml(p)
    if doc.get("kind") == "vehicle":  # a vehicle parameter file used as the vehicle
        return {"vehicle": {"set": str(p)}, "_dir": str(p.parent)}
    if doc.get("kind") == "track":  # a parameter file used directly as the track
        return {"track": {"set": str(p)}}
    unknown = [k for k in doc if k not in SECTIONS]
    if unknown:
        raise ParameterError(f"{p}: unknown section(s) {', '.join(unknown)}; "
                             f"valid: {', '.join(SECTIONS)}")
    doc["_dir"] = str(p.parent)
    return doc


def _flatten(d: dict, prefix="") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def split_assignments(assignments: list[str], kind_keys) -> tuple[dict, dict]:
    """Split ``--set`` items into track-parameter overrides and other config entries.

    ``pad.stiffness_z=3e7`` and ``track.pad.stiffness_z=3e7`` both override a track key;
    ``run.speed=70`` sets a config entry.
    """
    track, other = {}, {}
    for item in assignments:
        key, value = parse_assignment(item)
        if key in kind_keys:
            track[key] = value
        elif key.startswith("track.") and key[6:] in kind_keys:
            track[key[6:]] = value
        elif key == "track.set":
            other[key] = value
        elif key.split(".", 1)[0] in SECTIONS and key.split(".", 1)[0] != "track":
            other[key] = value
        else:
            from vtcd.params.core import unknown_key_error
            raise unknown_key_error(key, sorted(kind_keys))
    return track, other


def track_parameters(config: dict | None = None, assignments: list[str] = ()) -> ParameterSet:
    """The track ParameterSet of a configuration, with ``--set`` overrides applied."""
    config = config or {}
    section = dict(config.get("track", {}))
    keys = schema("track")
    set_over, other = split_assignments(list(assignments), keys)
    name = other.get("track.set", section.pop("set", DEFAULT_TRACK))
    base = load_set(_resolve_path(name, config) if str(name).endswith(".toml") else name)
    overrides = _flatten(section)
    overrides.update(set_over)
    resolved = {k: _value(k, v, config) for k, v in overrides.items()}
    return base.with_values(resolved, source="configuration") if resolved else base


def vehicle_parameters(config: dict | None = None, assignments=()) -> ParameterSet:
    """The vehicle ParameterSet of a configuration: ``[vehicle] set`` (a built-in name or a
    TOML path relative to the config) with any other ``[vehicle]`` keys and ``--set`` items
    (``primary.stiffness_z=...`` or ``vehicle.primary.stiffness_z=...``) as overrides."""
    from vtcd.params import apply_assignments

    table = dict((config or {}).get("vehicle", {}))
    name = str(table.pop("set", DEFAULT_VEHICLE))
    if name.endswith(".toml"):
        name = _resolve_path(name, config or {})
    pset = load_set(name)
    overrides = _flatten(table)
    if overrides:
        pset = pset.with_values(overrides, source="configuration")
    return apply_assignments(pset, [a.strip().removeprefix("vehicle.") for a in assignments])


def _resolve_path(name: str, config: dict) -> str:
    p = Path(name)
    if not p.is_absolute() and config.get("_dir") and not p.exists():
        p = Path(config["_dir"]) / p
    return str(p)


def _value(key: str, value: Any, config: dict) -> Any:
    """Turn a configured value into a number, an array or a function of (x, y)."""
    if isinstance(value, list):
        return np.asarray(value, dtype=float)
    if not isinstance(value, str) or schema("track")[key].choices is not None:
        return value
    path = Path(_resolve_path(value, config))
    if path.suffix in (".csv", ".txt", ".npy"):
        return _read_values(key, path)
    return expression(key, value)


def _read_values(key: str, path: Path) -> np.ndarray:
    if not path.exists():
        raise ParameterError(f"{key}: file {str(path)!r} does not exist")
    try:
        if path.suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        else:
            arr = np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None, ndmin=1)
    except ValueError as exc:
        raise ParameterError(f"{key}: cannot read numbers from {path} ({exc}); expected one "
                             "value per line (per pad or element), or two columns per side")
    return np.asarray(arr, dtype=float)
