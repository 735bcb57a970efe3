"""The whole run configuration: defaults, then a TOML file, then ``--set`` items.

:class:`RunConfig` is immutable and validated when made; :meth:`RunConfig.to_toml` writes the
effective configuration back as TOML (stored in every result) and :meth:`RunConfig.from_text`
reads it again to the same configuration.

``--set`` items (:func:`apply_assignments`, the one place they are parsed):

* ``pad.stiffness_z=3e7`` or ``track.pad.stiffness_z=3e7``: a track key; ``track.set=NAME``;
* ``vehicle.primary.stiffness_z=...``: a vehicle key; ``vehicle.set=NAME``;
* ``run.speed=70``, ``line.length=200``, ``contact.friction=0.4``, ...: a section key;
  ``irregularity.file=...`` replaces the spectrum and ``irregularity.spectrum=...`` the file;
* ``random=none`` removes every random key; ``random.pad.stiffness_z.cv=0.1`` sets one entry.

>>> cfg = RunConfig.load(None, ["run.speed=70", "contact.friction=0.4", "pad.stiffness_z=3e7"])
>>> cfg.run.speed, cfg.contact.friction, dict(cfg.track.values)
(70.0, 0.4, {'pad.stiffness_z': 30000000.0})
>>> RunConfig.from_text(cfg.to_toml()) == cfg
True
>>> RunConfig.load(None, ["line.speed=70"])
Traceback (most recent call last):
...
vtcd.errors.ParameterError: [line] has no key 'speed'; 'speed' belongs in [run]
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from vtcd.config.files import parse_toml, read_text
from vtcd.config.sections import (
    DEFAULT_TRACK,
    DEFAULT_VEHICLE,
    RANDOM_TABLE_KEYS,
    SECTION_NAMES,
    TYPED_SECTIONS,
    ContactConfig,
    IrregularityConfig,
    LineConfig,
    ParameterSection,
    RandomTable,
    RecordConfig,
    RunOptions,
    random_items,
    random_tables,
    typed_section,
)
from vtcd.config.toml_text import dumps, key_text
from vtcd.config.values import section_keys, section_table, unknown_key
from vtcd.errors import ParameterError


def _default_random() -> tuple[RandomTable, ...]:
    # the paper's case: rail-pad vertical stiffness normal with CV 0.2, independent pads
    return (RandomTable("pad.stiffness_z", distribution="normal", cv=0.2,
                        correlation_length=0.0),)


@dataclass(frozen=True)
class RunConfig:
    """A validated run configuration (SI units). `base_dir` is the folder that relative file
    names in it are read from (the configuration file's folder; None: the working folder)."""

    vehicle: ParameterSection = ParameterSection(DEFAULT_VEHICLE)
    track: ParameterSection = ParameterSection(DEFAULT_TRACK)
    line: LineConfig = LineConfig()
    run: RunOptions = RunOptions()
    irregularity: IrregularityConfig = IrregularityConfig()
    random: tuple[RandomTable, ...] = field(default_factory=_default_random)
    record: RecordConfig = RecordConfig()
    contact: ContactConfig = ContactConfig()
    base_dir: Path | None = field(default=None, compare=False)

    def __post_init__(self):
        names = [t.key for t in self.random]
        if len(set(names)) != len(names):
            raise ParameterError(f"[random] repeats a key: {', '.join(names)}")
        off = [p for p in self.probes if not 0.0 <= p <= self.line.length]
        if off:
            raise ParameterError(f"[record] probes = {off[0]:g} m lies off the recorded line; "
                                 f"give positions in [0, {self.line.length:g}] m (line.length)")
        self._check_record_length()

    def _check_record_length(self) -> None:
        """At least two recorded samples over the recorded line (length / speed)."""
        steps = self.line.length / (self.run.speed * self.run.dt)
        if self.record.every > steps:
            raise ParameterError(
                f"[record] every = {self.record.every} keeps one step in {self.record.every}, "
                f"but the recorded line (line.length = {self.line.length:g} m at run.speed = "
                f"{self.run.speed:g} m/s, run.dt = {self.run.dt:g} s) has only {int(steps)} "
                f"steps; give every <= {max(1, int(steps) // 2)} or a longer line.length for a "
                "time history")

    # ------------------------------------------------------------------ making one
    @classmethod
    def load(cls, path: str | Path | None = None, assignments: Sequence[str] = ()) -> RunConfig:
        """The defaults, then the TOML file `path` (if any), then the ``--set`` items."""
        if path is None:
            raw, base = {}, None
        else:
            raw, base = _raw_file(Path(path)), Path(path).parent
        return cls.from_mapping(apply_assignments(raw, assignments), base)

    @classmethod
    def from_text(cls, text: str, base_dir: str | Path | None = None,
                  assignments: Sequence[str] = (), origin: str = "configuration text"):
        """A configuration from TOML text (e.g. a result's stored ``config``)."""
        raw = parse_toml(text, origin)
        return cls.from_mapping(apply_assignments(raw, assignments),
                                None if base_dir is None else Path(base_dir))

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any] | None, base_dir: str | Path | None = None):
        """A configuration from a nested mapping as TOML reads it (unknown keys refused)."""
        raw = dict(raw or {})
        siblings = {name: section_keys(c) for name, c in TYPED_SECTIONS.items()}
        for name in raw:
            if name not in SECTION_NAMES:
                raise _unknown_section(name, siblings)
        kw: dict[str, Any] = {"base_dir": None if base_dir is None else Path(base_dir)}
        if "vehicle" in raw:
            kw["vehicle"] = ParameterSection.from_table("vehicle", raw["vehicle"],
                                                        DEFAULT_VEHICLE, "vehicle")
        if "track" in raw:
            kw["track"] = ParameterSection.from_table("track", raw["track"], DEFAULT_TRACK,
                                                      "track")
        for name in TYPED_SECTIONS:
            if name in raw:
                kw[name] = typed_section(name, raw[name], siblings)
        if "random" in raw:
            kw["random"] = random_tables(raw["random"])
        return cls(**kw)

    def with_assignments(self, assignments: Sequence[str]) -> RunConfig:
        """This configuration with ``--set`` items applied."""
        if not assignments:
            return self
        return RunConfig.from_mapping(apply_assignments(self.to_mapping(), assignments),
                                      self.base_dir)

    def replace(self, **sections) -> RunConfig:
        return replace(self, **sections)

    # ------------------------------------------------------------------ writing it out
    def to_mapping(self) -> dict[str, Any]:
        """Every key with its effective value, as nested plain tables (TOML types)."""
        out: dict[str, Any] = {"vehicle": self.vehicle.table(), "track": self.track.table()}
        for name in ("line", "run", "irregularity"):
            out[name] = section_table(getattr(self, name))
        out["random"] = {t.key: t.spec() for t in self.random}
        out["record"] = section_table(self.record)
        out["contact"] = section_table(self.contact)
        return out

    def to_toml(self) -> str:
        """The effective configuration as TOML text; ``from_text`` gives it back."""
        return dumps(self.to_mapping())

    # ------------------------------------------------------------------ what it builds
    def path(self, name: str) -> Path:
        """A file named in the configuration, relative to `base_dir` unless absolute or found
        from the working folder."""
        p = Path(name)
        if not p.is_absolute() and self.base_dir is not None and not p.exists():
            p = self.base_dir / p
        return p

    def track_parameters(self):
        """The track ParameterSet (values resolved: files read, expressions compiled)."""
        from vtcd.config.resolve import parameter_set

        return parameter_set(self, "track")

    def vehicle_parameters(self):
        """The vehicle ParameterSet of ``[vehicle]``."""
        from vtcd.config.resolve import parameter_set

        return parameter_set(self, "vehicle")

    @property
    def probes(self) -> tuple[float, ...]:
        """The probe positions (m, user line coordinates): ``[record] probes``, else the
        middle of the line."""
        given = self.record.probes
        return (self.line.length / 2,) if given is None else given

    @property
    def irregularity_seed(self) -> int:
        return self.run.seed if self.irregularity.seed is None else self.irregularity.seed


def _raw_file(path: Path) -> dict[str, Any]:
    """A TOML file as a mapping of sections; a track or vehicle parameter file stands for
    ``[track] set = FILE`` or ``[vehicle] set = FILE``."""
    doc = parse_toml(read_text(path), str(path))
    if doc.get("kind") in ("vehicle", "track"):
        return {doc["kind"]: {"set": path.name}}
    return doc


def _unknown_section(name: str, siblings: Mapping[str, set]) -> ParameterError:
    home = [s for s, keys in siblings.items() if name in keys]
    if home:
        return ParameterError(f"{name!r} is a key of [{home[0]}]; write it under [{home[0]}]")
    return ParameterError(f"unknown section [{key_text(name)}]; valid: "
                          f"{', '.join(SECTION_NAMES)}")


# --------------------------------------------------------------------------------------------
# --set items
# --------------------------------------------------------------------------------------------


def apply_assignments(raw: Mapping[str, Any], assignments: Sequence[str]) -> dict[str, Any]:
    """A copy of the raw configuration mapping with the ``--set`` items applied (see the
    module docstring); values are TOML literals, a bare word is a string."""
    from vtcd.params import parse_assignment, schema

    out = copy.deepcopy(dict(raw))
    track_keys = schema("track")
    for item in assignments:
        key, value = parse_assignment(str(item))
        section, _, rest = key.partition(".")
        if key in track_keys:
            section, rest = "track", key
        if section == "random":
            _set_random(out, key, rest, value)
        elif section in ("track", "vehicle"):
            _table(out, section)[rest] = value
        elif section in TYPED_SECTIONS and rest:
            table = _table(out, section)
            if section == "irregularity" and rest in ("file", "spectrum"):
                table.pop("spectrum" if rest == "file" else "file", None)
            table[rest] = value
        else:
            raise _unknown_assignment(key, value, track_keys)
    return out


def _unknown_assignment(key: str, value: Any, track_keys) -> ParameterError:
    import difflib

    home = [s for s, c in TYPED_SECTIONS.items() if key in section_keys(c)]
    if home:
        return ParameterError(f"--set {key!r}: {key!r} is a key of [{home[0]}]; write "
                              f"{home[0]}.{key}={value!r}")
    close = difflib.get_close_matches(key, sorted(track_keys), n=2, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    return ParameterError(f"--set {key!r}: not a track key nor SECTION.KEY; {hint}use a track "
                          f"key such as pad.stiffness_z, or SECTION.KEY with SECTION one of "
                          f"{', '.join(SECTION_NAMES)}")


def _table(raw: dict, section: str) -> dict:
    table = raw.get(section)
    if not isinstance(table, dict):
        table = raw[section] = {} if table is None else table
    return table


def _set_random(raw: dict, key: str, rest: str, value: Any) -> None:
    if not rest:
        if str(value).strip().lower() != "none":
            raise ParameterError("--set random=none is the only whole-section form; set one "
                                 "entry as random.pad.stiffness_z.cv=0.2")
        raw["random"] = {}
        return
    name, _, entry = rest.rpartition(".")
    if not name or entry not in RANDOM_TABLE_KEYS:
        raise ParameterError(f"--set {key!r}: write random.GROUP.KEY.ENTRY=VALUE with ENTRY one "
                             f"of {', '.join(RANDOM_TABLE_KEYS)}, e.g. "
                             "random.pad.stiffness_z.cv=0.2")
    if "random" not in raw:  # start from the defaults, as the file would have left them
        raw["random"] = {t.key: t.spec() for t in _default_random()}
    tables = _table(raw, "random")
    if isinstance(tables, Mapping):  # nested [random.pad.stiffness_z] -> "pad.stiffness_z"
        tables = raw["random"] = dict(random_items(tables))
    if name not in tables:
        tables[name] = {"distribution": "normal", "cv": 0.2}
    tables[name][entry] = value


__all__ = ["RunConfig", "apply_assignments", "unknown_key"]
