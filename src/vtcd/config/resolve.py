"""From the ``[track]`` and ``[vehicle]`` sections to validated parameter sets.

A configured track value may be a number, a list (one value per pad or element), the name of
a ``.csv``/``.txt``/``.npy`` file of such values (relative to the configuration's folder), or
an expression in ``x`` and ``y`` (m), e.g. ``where((x > 30) & (x < 35), 2e7, 4e7)``, checked
and evaluated by :mod:`vtcd.config.expression` (never by ``eval``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vtcd.config.expression import expression
from vtcd.config.files import VALUE_FILE_SUFFIXES, read_values
from vtcd.errors import ParameterError


def parameter_set(config, kind: str):
    """The `kind` ("track" or "vehicle") ParameterSet of a :class:`RunConfig`."""
    from vtcd.params import load_set

    section = getattr(config, kind)
    name = section.set
    base = load_set(str(config.path(name)) if name.endswith(".toml") else name)
    if base.kind != kind:
        raise ParameterError(f"[{kind}] set = {name!r} is a {base.kind} parameter set; give a "
                             f"{kind} set")
    if not section.values:
        return base
    resolved = {k: resolve_value(config, kind, k, v) for k, v in section.values.items()}
    return base.with_values(resolved, source="configuration")


def resolve_value(config, kind: str, key: str, value: Any) -> Any:
    """A configured value as a number, an array or a function of (x, y)."""
    from vtcd.params import schema

    spec = schema(kind)[key]
    if isinstance(value, list):
        try:
            return np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"[{kind}] {key}: a list must hold numbers only (one per pad "
                                 f"or element, {spec.unit})") from None
    if isinstance(value, dict):
        raise ParameterError(f"[{kind}] {key} is a table; give a number ({spec.unit}), a list, "
                             "a file name or an expression in x and y")
    if not isinstance(value, str) or spec.choices is not None:
        return value
    path = config.path(value)
    if Path(value).suffix.lower() in VALUE_FILE_SUFFIXES:
        return read_values(key, path)
    if kind != "track" or not spec.spatial:
        raise ParameterError(f"[{kind}] {key} = {value!r}: {key} is one number ({spec.unit}), "
                             "not an expression or a file")
    return expression(key, value)
