"""Named, validated, immutable parameter sets with units and sources.

A parameter set is a TOML file with ``name``, ``kind`` and ``description`` at the top and one
table per group; each entry is either a bare value or ``{value = ..., source = "..."}``.
Keys are addressed as ``group.key`` (for example ``pad.stiffness_z``). All values are SI.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from vtcd.errors import ParameterError
from vtcd.plain import plain as _plain


@dataclass(frozen=True)
class Spec:
    """What one parameter is: unit, plausible range, meaning, and whether it may vary in space."""

    key: str
    unit: str
    low: float | None = None
    high: float | None = None
    doc: str = ""
    choices: tuple[str, ...] | None = None
    spatial: bool = True
    allow_zero: bool = False  # e.g. a damping: 0 is valid, small non-zero values are a unit slip

    def check(self, value: Any) -> Any:
        """Validate one value (scalar, array or callable); return it in canonical form."""
        if self.choices is not None:
            if value not in self.choices:
                raise ParameterError(
                    f"{self.key} = {value!r} is not valid; choose one of {', '.join(self.choices)}"
                )
            return value
        if callable(value):
            if not self.spatial:
                raise ParameterError(f"{self.key} cannot vary in space; give a single number")
            return value  # checked when evaluated at positions (see check_array)
        if isinstance(value, bool) or isinstance(value, str):
            raise ParameterError(f"{self.key} = {value!r} must be a number in {self.unit}")
        arr = np.asarray(value, dtype=float)
        if arr.ndim > 0 and not self.spatial:
            raise ParameterError(f"{self.key} cannot vary in space; give a single number")
        self.check_array(arr)
        return float(arr) if arr.ndim == 0 else arr

    def check_array(self, arr: np.ndarray) -> None:
        """Range check for numbers already evaluated (raises with key, value, unit, range)."""
        arr = np.asarray(arr, dtype=float)
        bad = ~np.isfinite(arr)
        if self.low is not None:
            bad |= (arr < self.low) & ~(self.allow_zero & (arr == 0.0))
        if self.high is not None:
            bad |= arr > self.high
        if np.any(bad):
            v = arr.flat[int(np.argmax(bad.ravel()))]
            where = "" if arr.ndim == 0 else f" (at index {int(np.argmax(bad.ravel()))})"
            raise ParameterError(
                f"{self.key} = {v:g} {self.unit}{where} is outside the plausible range "
                f"{self.range_text()}{self._unit_hint(v)}"
            )

    def _unit_hint(self, v: float) -> str:
        """Suggest the likely slip when v times 1e3 or 1e6 (or 1e-3) would be plausible."""
        if self.low is None or self.high is None or not np.isfinite(v) or v == 0:
            return ""
        prefix = {"N/m": ("kN/m", "MN/m"), "N s/m": ("kN s/m", "MN s/m"), "Pa": ("kPa", "MPa"),
                  "m": ("mm",)}.get(self.unit)
        if prefix is None:
            return ""
        if self.unit == "m":
            return (f" (was it given in mm? {v:g} mm = {v * 1e-3:g} m)"
                    if self.low <= v * 1e-3 <= self.high else "")
        for name, factor in zip(prefix, (1e3, 1e6)):
            if self.low <= v * factor <= self.high:
                return f" (was it given in {name}? {v:g} {name} = {v * factor:g} {self.unit})"
        return ""

    def range_text(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        zero = " (or exactly 0)" if self.allow_zero else ""
        return f"[{lo}, {hi}] {self.unit}{zero}"


_SCHEMAS: dict[str, dict[str, Spec]] = {}


def register_schema(kind: str, specs: list[Spec]) -> None:
    """Make a kind of parameter set ("track", "vehicle", ...) known with its keys."""
    _SCHEMAS[kind] = {s.key: s for s in specs}


def schema(kind: str) -> Mapping[str, Spec]:
    if kind not in _SCHEMAS:
        raise ParameterError(f"unknown parameter-set kind {kind!r}; known: {', '.join(_SCHEMAS)}")
    return MappingProxyType(_SCHEMAS[kind])


def unknown_key_error(key: str, valid: list[str]) -> ParameterError:
    close = difflib.get_close_matches(key, valid, n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(close)}?" if close else f"; valid keys: {', '.join(valid)}"
    return ParameterError(f"unknown parameter {key!r}{hint}")


@dataclass(frozen=True)
class ParameterSet:
    """An immutable, validated set of parameters of one kind (values in SI)."""

    name: str
    kind: str
    values: Mapping[str, Any]
    sources: Mapping[str, str] = field(default_factory=dict)
    description: str = ""

    def __post_init__(self):
        specs = schema(self.kind)
        missing = [k for k in specs if k not in self.values]
        if missing:
            raise ParameterError(f"parameter set {self.name!r} lacks {', '.join(missing)}")
        checked = {}
        for key, value in self.values.items():
            if key not in specs:
                raise unknown_key_error(key, list(specs))
            checked[key] = specs[key].check(value)
        object.__setattr__(self, "values", MappingProxyType(checked))
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))

    def __getitem__(self, key: str) -> Any:
        if key not in self.values:
            raise unknown_key_error(key, list(self.values))
        return self.values[key]

    def spec(self, key: str) -> Spec:
        return schema(self.kind)[key]

    def group(self, name: str) -> dict[str, Any]:
        """The values of one group, keyed without the group prefix."""
        pre = name + "."
        return {k[len(pre):]: v for k, v in self.values.items() if k.startswith(pre)}

    def with_values(self, overrides: Mapping[str, Any], source: str = "user override"):
        """A new set with some values replaced (validated; unknown keys rejected)."""
        specs = schema(self.kind)
        for key in overrides:
            if key not in specs:
                raise unknown_key_error(key, list(specs))
        values = {**self.values, **overrides}
        sources = {**self.sources, **{k: source for k in overrides}}
        return ParameterSet(self.name, self.kind, values, sources, self.description)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict {group: {key: value}} (arrays as lists, functions by name)."""
        out: dict[str, Any] = {}
        for key, value in self.values.items():
            grp, sub = key.split(".", 1)
            out.setdefault(grp, {})[sub] = _plain(value)
        return out

    def to_json(self, indent: int = 2) -> str:
        doc = {"name": self.name, "kind": self.kind, "description": self.description}
        doc.update(self.to_dict())
        doc["units"] = {k: s.unit for k, s in schema(self.kind).items()}
        doc["sources"] = dict(self.sources)
        return json.dumps(doc, indent=indent)


# ---------------------------------------------------------------- reading files


def _flatten(table: Mapping[str, Any], prefix: str = "") -> tuple[dict, dict]:
    """Flatten {group: {key: value | {value, source}}} into key -> value and key -> source."""
    values, sources = {}, {}
    for name, item in table.items():
        key = f"{prefix}{name}"
        if isinstance(item, Mapping) and "value" in item:
            values[key] = item["value"]
            if "source" in item:
                sources[key] = str(item["source"])
        elif isinstance(item, Mapping):
            v, s = _flatten(item, key + ".")
            values.update(v)
            sources.update(s)
        else:
            values[key] = item
    return values, sources


def parse_parameter_toml(text: str, origin: str) -> tuple:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{origin}: not valid TOML ({exc})") from None
    name = doc.pop("name", Path(origin).stem)
    kind = doc.pop("kind", None)
    description = doc.pop("description", "")
    doc.pop("base", None)
    if kind is None:
        raise ParameterError(f"{origin}: missing 'kind = \"track\"' (or \"vehicle\") at the top")
    values, sources = _flatten(doc)
    return name, kind, description, values, sources


def builtin_names() -> list[str]:
    data = resources.files("vtcd.params") / "data"
    return sorted(p.name[:-5] for p in data.iterdir() if p.name.endswith(".toml"))


def load_builtin(name: str) -> ParameterSet:
    names = builtin_names()
    if name not in names:
        close = difflib.get_close_matches(name, names, n=2, cutoff=0.4)
        hint = f"did you mean {' or '.join(close)}?" if close else f"built-in: {', '.join(names)}"
        raise ParameterError(f"no built-in parameter set {name!r}; {hint}")
    text = (resources.files("vtcd.params") / "data" / f"{name}.toml").read_text()
    name_, kind, desc, values, sources = parse_parameter_toml(text, f"{name}.toml")
    return ParameterSet(name_, kind, values, sources, desc)


def load_set(name_or_path: str | Path) -> ParameterSet:
    """A built-in set by name, or a TOML file. A file may name a ``base`` set and override it."""
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        return load_builtin(str(name_or_path))
    if not path.exists():
        raise ParameterError(f"parameter file {str(path)!r} does not exist")
    text = path.read_text()
    base = tomllib.loads(text).get("base") if "base" in text else None
    name, kind, desc, values, sources = parse_parameter_toml(text, str(path))
    if base:
        return load_set(base).with_values(values, source=str(path))
    return ParameterSet(name, kind, values, sources, desc)


# ---------------------------------------------------------------- --set key=value


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse ``group.key=value`` (value: a TOML literal, e.g. 4e7, "euler", [1, 2])."""
    if "=" not in text:
        raise ParameterError(f"--set {text!r}: expected group.key=value, e.g. pad.stiffness_z=4e7")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word such as euler
    return key, value


def evaluate(spec: Spec, value: Any, count: int, positions: Callable[[], tuple] | None,
             what: str) -> np.ndarray:
    """Resolve a scalar, array or function of position into ``count`` validated numbers.

    ``positions`` returns the (x, y) coordinates at which a function value is wanted; ``what``
    names the natural location ("pad", "rail element", ...) for the error message.
    """
    if callable(value):
        if positions is None:
            raise ParameterError(f"{spec.key} cannot be a function of position here")
        x, y = positions()
        arr = np.broadcast_to(np.asarray(value(x, y), dtype=float), np.shape(x)).copy()
    else:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(count, float(arr))
        elif arr.shape[0] != count:
            raise ParameterError(
                f"{spec.key} has {arr.shape[0]} values; this model needs one per {what} "
                f"({count}), a single number, or a function of position f(x, y)"
            )
    spec.check_array(arr)
    return arr

