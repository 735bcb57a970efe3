"""Typed configuration entries: what a key holds, its unit and range, and its one-line errors.

A section of the run configuration is a frozen dataclass whose fields are declared with
:func:`number`, :func:`count`, :func:`choice`, :func:`text` or :func:`numbers`; the metadata
they attach is all the validation there is, so a new key is one line in one dataclass.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, field, fields
from typing import Any

import numpy as np

from vtcd.errors import ParameterError


def number(default: float | None, unit: str, low: float | None = None,
           high: float | None = None, *, open_low: bool = False, doc: str = "",
           optional: bool = False):
    """A finite real number in [low, high] (or (low, high] with `open_low`)."""
    return field(default=default, metadata=dict(kind="number", unit=unit, low=low, high=high,
                                                open_low=open_low, doc=doc, optional=optional))


def count(default: int | None, low: int = 0, high: int | None = None, *, doc: str = "",
          optional: bool = False):
    """A whole number in [low, high] (an integral float such as 1e3 is accepted)."""
    return field(default=default, metadata=dict(kind="count", low=low, high=high, doc=doc,
                                                optional=optional))


def choice(default: str | None, choices: Sequence[str], *, doc: str = "",
           optional: bool = False):
    """One of a few words (compared in lower case)."""
    return field(default=default, metadata=dict(kind="choice", choices=tuple(choices), doc=doc,
                                                optional=optional))


def text(default: str | None, *, doc: str = "", optional: bool = False):
    """Free text: a name or a file path."""
    return field(default=default, metadata=dict(kind="text", doc=doc, optional=optional))


def numbers(default: tuple[float, ...] | None, unit: str, *, doc: str = "",
            optional: bool = False):
    """A list of finite real numbers."""
    return field(default=default, metadata=dict(kind="numbers", unit=unit, doc=doc,
                                                optional=optional))


def describe(meta: Mapping) -> str:
    """What a key wants, e.g. 'a number in (0, 1] 1'."""
    kind = meta["kind"]
    if kind == "number":
        lo = "-inf" if meta["low"] is None else f"{meta['low']:g}"
        hi = "inf" if meta["high"] is None else f"{meta['high']:g}"
        unit = "" if meta["unit"] in ("1", "SI") else f" {meta['unit']}"
        return f"a number in {'(' if meta['open_low'] else '['}{lo}, {hi}]{unit}"
    if kind == "count":
        if meta["high"] is None:
            return f"a whole number >= {meta['low']}"
        return f"a whole number from {meta['low']} to {meta['high']}"
    if kind == "choice":
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    if kind == "numbers":
        return f"a list of numbers ({meta['unit']})"
    return "a text (a name or a file path)"


def convert(where: str, meta: Mapping, value: Any) -> Any:
    """`value` converted to the key's type, or a one-line error naming `where` (e.g.
    '[run] speed') and what would be right."""
    if value is None and meta.get("optional"):
        return None
    kind = meta["kind"]
    if kind == "number":
        return _number(where, meta, value)
    if kind == "count":
        return _count(where, meta, value)
    if kind == "choice":
        if not isinstance(value, str) or value.strip().lower() not in meta["choices"]:
            raise _wrong(where, value, meta)
        return value.strip().lower()
    if kind == "numbers":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise _wrong(where, value, meta)
        return tuple(_number(f"{where}[{i}]", {**meta, "low": None, "high": None,
                                               "open_low": False}, v)
                     for i, v in enumerate(value))
    if not isinstance(value, str) or not value.strip():
        raise _wrong(where, value, meta)
    return value


def _number(where: str, meta: Mapping, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _wrong(where, value, meta)
    v = float(value)
    lo, hi = meta.get("low"), meta.get("high")
    bad = not math.isfinite(v) or (hi is not None and v > hi)
    if lo is not None:
        bad |= v <= lo if meta.get("open_low") else v < lo
    if bad:
        raise _wrong(where, value, meta)
    return v


def _count(where: str, meta: Mapping, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _wrong(where, value, meta)
    if not math.isfinite(float(value)) or float(value) != int(value):
        raise _wrong(where, value, meta)
    v = int(value)
    if v < meta["low"] or (meta["high"] is not None and v > meta["high"]):
        raise _wrong(where, value, meta)
    return v


def _wrong(where: str, value: Any, meta: Mapping) -> ParameterError:
    return ParameterError(f"{where} = {_show(value)} is not valid; give {describe(meta)}")


def _show(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a table"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def section_from_table(cls, name: str, table: Any, siblings: Mapping[str, set] = {}):
    """An instance of the section dataclass `cls` from the TOML table of ``[name]``.

    Unknown keys are refused with the closest valid key, or the section that has the key
    (`siblings`: section name -> its keys)."""
    if not isinstance(table, Mapping):
        raise ParameterError(f"[{name}] must be a table of keys, got {_show(table)}")
    known = {f.name: f for f in fields(cls) if f.metadata}
    for key in table:
        if key not in known:
            raise unknown_key(name, key, sorted(known), siblings)
    values = {k: convert(f"[{name}] {k}", known[k].metadata, v) for k, v in table.items()}
    return cls(**values)


def unknown_key(section: str, key: str, valid: Sequence[str],
                siblings: Mapping[str, set] = {}) -> ParameterError:
    """The error for a key that a section does not have."""
    home = [s for s, keys in siblings.items() if key in keys and s != section]
    if home:
        hint = f"; {key!r} belongs in [{home[0]}]"
    else:
        close = difflib.get_close_matches(key, list(valid), n=2, cutoff=0.6)
        hint = (f"; did you mean {' or '.join(close)}?" if close
                else f"; valid: {', '.join(valid)}")
    return ParameterError(f"[{section}] has no key {key!r}{hint}")


def section_table(obj) -> dict[str, Any]:
    """The keys of a section dataclass as a plain table (for TOML), None values left out."""
    out = {}
    for f in fields(obj):
        if not f.metadata:
            continue
        v = getattr(obj, f.name)
        if v is not None:
            out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def section_keys(cls) -> set[str]:
    return {f.name for f in fields(cls) if f.metadata}


def default_of(cls, name: str):
    f = next(f for f in fields(cls) if f.name == name)
    return f.default if f.default is not MISSING else f.default_factory()
