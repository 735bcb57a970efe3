"""The sections of a run configuration, each a frozen dataclass with its defaults written once.

``[vehicle]`` and ``[track]`` name a parameter set and override its keys; ``[line]``,
``[run]``, ``[irregularity]``, ``[record]`` and ``[contact]`` hold typed keys declared with
:mod:`vtcd.config.values`; ``[random."group.key"]`` tables make track keys random fields
(:class:`RandomTable`). SI units throughout.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from vtcd.config.values import (
    choice,
    convert,
    count,
    number,
    numbers,
    section_from_table,
    text,
    unknown_key,
)
from vtcd.errors import ParameterError
from vtcd.irregularity import DEFAULT_DX, DEFAULT_WAVELENGTH_MAX, DEFAULT_WAVELENGTH_MIN, SPECTRA
from vtcd.params.materials import STEEL_POISSON_RATIO, STEEL_SHEAR_MODULUS
from vtcd.plain import plain as _plain

DEFAULT_TRACK = "seed-paper-slab-track"
DEFAULT_VEHICLE = "seed-paper-vehicle"
SPECTRUM_NAMES = (*SPECTRA, "none")
MAX_LINE_LENGTH = 50_000.0  # m; longer lines are several runs (memory of the records)


@dataclass(frozen=True)
class ParameterSection:
    """``[vehicle]`` or ``[track]``: a parameter set (``set``, a built-in name or a TOML file)
    and overrides of its keys, ``{"group.key": value}`` as written (numbers, lists, file names
    or expressions; resolved by :mod:`vtcd.config.resolve`)."""

    set: str
    values: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_table(cls, name: str, table: Any, default_set: str, kind: str):
        from vtcd.params import schema

        if not isinstance(table, Mapping):
            raise ParameterError(f"[{name}] must be a table of keys, got {table!r}")
        flat = _flatten(table)
        set_name = flat.pop("set", default_set)
        if not isinstance(set_name, str) or not set_name.strip():
            raise ParameterError(f"[{name}] set = {set_name!r}: give a built-in parameter-set "
                                 "name or a .toml file")
        keys = schema(kind)
        for key in flat:
            if key not in keys:
                raise unknown_key(name, key, sorted(keys))
        return cls(set_name, flat)

    def table(self) -> dict[str, Any]:
        return {"set": self.set, **{k: _plain(v) for k, v in self.values.items()}}


@dataclass(frozen=True)
class LineConfig:
    """``[line]``: the simulated line and its track window."""

    length: float = number(500.0, "m", 0.0, MAX_LINE_LENGTH, open_low=True,
                           doc="recorded length after the run-in")
    run_in: float = number(30.0, "m", 0.0, 5000.0, doc="run before recording starts")
    window: str = choice("cyclic", ("cyclic", "full"),
                         doc="cyclic moving window, or the whole line in memory")
    window_slabs: int = count(8, 4, 60, doc="slabs in the cyclic window "
                              "(benchmarks/window_convergence.py)")
    rail_elements_per_bay: int = count(2, 1, 16, doc="rail beam elements per pad spacing "
                                       "(benchmarks/rail_contact_convergence.py)")


@dataclass(frozen=True)
class RunOptions:
    """``[run]``: speed, time step, integrator, seed and backend."""

    speed: float = number(300 / 3.6, "m/s", 1.0, 150.0, doc="vehicle speed")
    dt: float = number(5.0e-5, "s", 1e-7, 1e-3, doc="time step (refused above the explicit "
                       "stability limit)")
    integrator: str = choice("zhai", ("zhai",), doc="Zhai's explicit scheme")
    seed: int = count(1, 0, doc="seed of the irregularity and the random fields")
    backend: str = choice("numba", ("numba", "numpy"), doc="compiled kernel or NumPy reference")
    psi: float = number(0.5, "1", 0.0, 1.0, doc="Zhai's psi")
    phi: float = number(0.5, "1", 0.0, 1.0, doc="Zhai's phi")


@dataclass(frozen=True)
class IrregularityConfig:
    """``[irregularity]``: a spectrum to synthesise from, or a measured file (not both)."""

    spectrum: str | None = choice("tbt3352", SPECTRUM_NAMES, optional=True,
                                  doc="built-in spectrum, or 'none' for a smooth track")
    file: str | None = text(None, optional=True, doc="measured CSV (see vtcd irregularity check)")
    units: str | None = choice(None, ("m", "mm"), optional=True,
                               doc="units of the file's values if it has no '# units:' line")
    wavelength_min: float = number(DEFAULT_WAVELENGTH_MIN, "m", 0.0, 1000.0, open_low=True)
    wavelength_max: float = number(DEFAULT_WAVELENGTH_MAX, "m", 0.0, 10000.0, open_low=True)
    dx: float = number(DEFAULT_DX, "m", 0.0, 1.0, open_low=True, doc="synthesis grid spacing")
    seed: int | None = count(None, 0, optional=True, doc="default: run.seed")

    def __post_init__(self):
        if self.file is not None and self.spectrum is not None:
            raise ParameterError("[irregularity]: give either spectrum or file, not both")
        if self.wavelength_min >= self.wavelength_max:
            raise ParameterError(f"[irregularity] wavelength_min = {self.wavelength_min:g} m "
                                 f"must be below wavelength_max = {self.wavelength_max:g} m")

    @classmethod
    def from_table(cls, table: Any, siblings: Mapping[str, set] = {}) -> IrregularityConfig:
        """The section from its TOML table; a ``file`` without ``spectrum`` replaces the
        default spectrum."""
        if isinstance(table, Mapping) and "file" in table and "spectrum" not in table:
            table = {**table, "spectrum": None}
        return section_from_table(cls, "irregularity", table, siblings)

    @property
    def smooth(self) -> bool:
        return self.file is None and self.spectrum in (None, "none")


@dataclass(frozen=True)
class RecordConfig:
    """``[record]``: what is kept of a run."""

    every: int = count(10, 1, 1_000_000, doc="keep every n-th time step")
    probes: tuple[float, ...] | None = numbers(
        None, "m", optional=True, doc="line positions of the rail and slab response histories "
        "(within [0, line.length]; default: the middle of the line)")


@dataclass(frozen=True)
class ContactConfig:
    """``[contact]``: wheel and rail profiles and the contact material."""

    wheel: str = text("s1002", doc="built-in wheel profile or a profile file")
    rail: str = text("chn60", doc="built-in rail profile or a profile file")
    friction: float = number(0.3, "1", 0.0, 1.0, open_low=True, doc="friction coefficient")
    shear_modulus: float = number(STEEL_SHEAR_MODULUS, "Pa", 1e10, 2e11,
                                  doc="steel shear modulus (vtcd.params.materials)")
    poisson_ratio: float = number(STEEL_POISSON_RATIO, "1", 0.0, 0.5,
                                  doc="steel Poisson's ratio (vtcd.params.materials)")
    table_step: float = number(2.5e-4, "m", 1e-5, 1e-3,
                               doc="contact table's node spacing in the lateral position (refined "
                                   "to 1e-6 m around the flange's jumps; the near-conformal "
                                   "jump stays spread over one step)")


@dataclass(frozen=True)
class RandomTable:
    """``[random."group.key"]``: a random field of one spatial track key.

    `distribution` "uniform", "normal" or "lognormal" (eq. 18, with `mean` and `cv`) or a
    scipy name with `params`; correlation along the line by `correlation_length` (m, 0 =
    independent points) or eq. 13's `r0`/`r1` (with `n`); `method` of the Gaussian sampler.
    `mean` defaults to the key's value in the track parameter set."""

    key: str = field(metadata={})
    distribution: str = text("normal")
    cv: float | None = number(None, "1", 0.0, 10.0, optional=True)
    mean: float | None = number(None, "SI", optional=True)
    params: Mapping[str, Any] | None = field(default=None, metadata={"kind": "table"})
    correlation_length: float | None = number(None, "m", 0.0, 1e6, optional=True)
    r0: float | None = number(None, "1", -1.0, 1.0, optional=True)
    r1: float | None = number(None, "1", -1.0, 1.0, optional=True)
    n: int | None = count(None, 1, 1_000_000, optional=True)
    method: str | None = text(None, optional=True)

    def spec(self) -> dict[str, Any]:
        """The table as :func:`vtcd.fields.field_from_spec` reads it (None entries left out)."""
        out = {}
        for name in RANDOM_TABLE_KEYS:
            v = getattr(self, name)
            if v is not None:
                out[name] = dict(v) if name == "params" else v
        return out

    def field(self, mean: float, spacing: float):
        """The random field on points `spacing` m apart (eq. 13 correlation, eq. 18 marginal)."""
        from vtcd.fields import field_from_spec

        return field_from_spec(self.spec(), mean, spacing)

    @classmethod
    def from_table(cls, key: str, table: Any) -> RandomTable:
        from vtcd.params import schema
        from vtcd.params.core import unknown_key_error

        where = f"[random.{json.dumps(key)}]"
        if key not in schema("track"):
            raise ParameterError(f"{where}: {unknown_key_error(key, sorted(schema('track')))}")
        if not isinstance(table, Mapping):
            raise ParameterError(f"{where} must be a table (distribution, cv, "
                                 f"correlation_length, ...), got {table!r}")
        values = {}
        for name, value in table.items():
            if name not in RANDOM_TABLE_KEYS:
                raise unknown_key(f"random.{json.dumps(key)}", name, RANDOM_TABLE_KEYS)
            if name == "params":
                if not isinstance(value, Mapping):
                    raise ParameterError(f"{where} params must be a table of scipy parameters, "
                                         "e.g. {a = 25.0, scale = 1.6e6}")
                values[name] = dict(value)
            else:
                meta = cls.__dataclass_fields__[name].metadata
                values[name] = convert(f"{where} {name}", meta, value)
        return cls(key, **values)


RANDOM_TABLE_KEYS = ("distribution", "cv", "mean", "params", "correlation_length", "r0", "r1",
                     "n", "method")

#: section name -> its dataclass (the sections with typed keys)
TYPED_SECTIONS = {"line": LineConfig, "run": RunOptions, "irregularity": IrregularityConfig,
                  "record": RecordConfig, "contact": ContactConfig}
SECTION_NAMES = ("vehicle", "track", "line", "run", "irregularity", "random", "record",
                 "contact")


def typed_section(name: str, table: Any, siblings: Mapping[str, set]):
    """The typed section `name` from its TOML table."""
    if name == "irregularity":
        return IrregularityConfig.from_table(table, siblings)
    return section_from_table(TYPED_SECTIONS[name], name, table, siblings)


def random_tables(section: Any) -> tuple[RandomTable, ...]:
    """The ``[random]`` section as tables, in the file's order. Keys may be written quoted
    (``[random."pad.stiffness_z"]``) or nested (``[random.pad.stiffness_z]``)."""
    if not isinstance(section, Mapping):
        raise ParameterError(f"[random] must hold tables such as [random.\"pad.stiffness_z\"], "
                             f"got {section!r}")
    out = []
    for key, table in random_items(section, ""):
        out.append(RandomTable.from_table(key, table))
    return tuple(out)


def random_items(section: Mapping, prefix: str = ""):
    """(key, table) pairs of a [random] mapping, nested keys joined with dots."""
    for name, value in section.items():
        key = f"{prefix}{name}"
        if isinstance(value, Mapping) and value and not any(k in RANDOM_TABLE_KEYS
                                                             for k in value):
            yield from random_items(value, key + ".")
        else:
            yield key, value


def _flatten(table: Mapping, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in table.items():
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
