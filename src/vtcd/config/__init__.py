"""The run configuration: one TOML file (every key optional), overridable with ``--set``.

* :class:`RunConfig` (:mod:`vtcd.config.model`): the whole configuration, made by
  :meth:`RunConfig.load` (defaults, then a file, then ``--set`` items) and written back by
  :meth:`RunConfig.to_toml`;
* its sections (:mod:`vtcd.config.sections`): ``[vehicle]``, ``[track]``, ``[line]``,
  ``[run]``, ``[irregularity]``, ``[random."group.key"]``, ``[record]``, ``[contact]``, each
  a frozen dataclass with its defaults, units and ranges;
* :mod:`vtcd.config.resolve`: track values from numbers, lists, files or expressions
  (:mod:`vtcd.config.expression`, an allow-list evaluator);
* :mod:`vtcd.config.files`: reading configuration and value files, writing results safely.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from vtcd.config.files import check_output, read_toml, write_atomic
from vtcd.config.model import RunConfig, apply_assignments
from vtcd.config.sections import (
    SECTION_NAMES,
    ContactConfig,
    IrregularityConfig,
    LineConfig,
    ParameterSection,
    RandomTable,
    RecordConfig,
    RunOptions,
)


def load_config(path: str | Path | None = None, assignments: Sequence[str] = ()) -> RunConfig:
    """:meth:`RunConfig.load`: the defaults, then the file `path`, then the ``--set`` items."""
    return RunConfig.load(path, assignments)


def read_config(path: str | Path | None) -> RunConfig:
    """The configuration of a TOML file (None: the defaults), without ``--set`` items."""
    return RunConfig.load(path)


def as_config(config: RunConfig | Mapping | str | Path | None = None,
              assignments: Sequence[str] = ()) -> RunConfig:
    """A RunConfig from a RunConfig, a mapping as TOML reads it, a TOML path or None (the
    defaults), with the ``--set`` items `assignments` applied."""
    if isinstance(config, RunConfig):
        return config.with_assignments(assignments)
    if isinstance(config, Mapping):
        return RunConfig.from_mapping(apply_assignments(config, assignments))
    return RunConfig.load(config, assignments)


def track_parameters(config: RunConfig | str | Path | None = None, assignments=()):
    """The track ParameterSet of a configuration (a RunConfig, a path or None)."""
    return as_config(config, assignments).track_parameters()


def vehicle_parameters(config: RunConfig | str | Path | None = None, assignments=()):
    """The vehicle ParameterSet of a configuration (a RunConfig, a path or None)."""
    return as_config(config, assignments).vehicle_parameters()


__all__ = [
    "RunConfig", "load_config", "read_config", "as_config", "apply_assignments", "track_parameters",
    "vehicle_parameters", "read_toml", "check_output", "write_atomic", "SECTION_NAMES",
    "ParameterSection", "LineConfig", "RunOptions", "IrregularityConfig", "RandomTable",
    "RecordConfig", "ContactConfig",
]
