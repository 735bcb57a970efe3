"""A small TOML writer for run configurations (tables of numbers, text, lists, inline tables).

Only what a run configuration holds is written: top-level tables of keys whose values are
booleans, integers, floats (``inf``/``nan`` included), strings, lists of those, and inline
tables; keys that are not bare words are quoted (``"pad.stiffness_z" = ...``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def dumps(doc: Mapping[str, Mapping[str, Any]]) -> str:
    """TOML text of a mapping {section: {key: value}}; `tomllib.loads` gives it back."""
    lines: list[str] = []
    for section, table in doc.items():
        lines.append(f"[{key_text(section)}]")
        for key, value in table.items():
            lines.append(f"{key_text(key)} = {value_text(value)}")
    return "\n".join(lines) + "\n"


def key_text(key: str) -> str:
    return key if _BARE.match(key) else json.dumps(key)


def value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{key_text(k)} = {value_text(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    if hasattr(value, "item"):  # a NumPy scalar
        return value_text(value.item())
    raise TypeError(f"cannot write {type(value).__name__} as TOML")
