"""Parameter sets: named, validated, immutable, SI, with the source of every value."""

from vtcd.params import (
    track_schema,  # noqa: F401  (registers the "track" kind)
    vehicle_schema,  # noqa: F401
)
from vtcd.params.core import (
    ParameterSet,
    Spec,
    builtin_names,
    load_builtin,
    load_set,
    parse_assignment,
    register_schema,
    schema,
)

__all__ = [
    "ParameterSet", "Spec", "builtin_names", "load_builtin", "load_set",
    "parse_assignment", "register_schema", "schema",
]
