"""What is random in an ensemble, and the draw of its fields.

* :class:`EnsembleSpec` says which track keys are random (marginal by eq. 18 or a scipy name,
  correlation along the line by eq. 13), their mean (from the track parameter set unless the
  table gives one), the number of samples, the seed and the batch size.
* :func:`draw_fields` draws the fields of any set of sample indices. Sample ``i`` draws only
  from its own generator ``sample_rngs(seed, [i])``, the keys one after the other in the
  configuration's order, so sample ``i`` is the same whatever the batching, the worker count,
  the scheduler or an interruption and resume. (Adding a key after the existing ones leaves
  their fields unchanged; reordering the keys changes them.)
* A single run (:meth:`vtcd.pipeline.BuiltRun.random_fields`) draws with the same
  :func:`vtcd.fields.draw_by_sample`: ``vtcd run`` is sample 0 of the ensemble of its
  configuration.

This module imports nothing of the ensemble machinery (runners, executors, store).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vtcd.config.sections import RANDOM_TABLE_KEYS
from vtcd.ensemble.status import _check_count
from vtcd.errors import VtcdError
from vtcd.fields import RandomField, draw_by_sample, field_from_spec
from vtcd.plain import plain

__all__ = ["TABLE_KEYS", "RandomKey", "EnsembleSpec", "FieldPoints", "draw_fields",
           "apply_config_assignments"]

TABLE_KEYS = RANDOM_TABLE_KEYS  # the entries of a [random."group.key"] table


@dataclass(frozen=True, eq=False)
class RandomKey:
    """One random track key: its ``[random."group.key"]`` table and the mean it applies to."""

    key: str
    table: Mapping[str, Any]
    mean: float  # the nominal value in SI (N/m, ...); a scipy marginal given in full ignores it

    @property
    def variable(self) -> str:
        """Name of the field in a store: ``pad.stiffness_z`` -> ``pad_stiffness_z``."""
        return self.key.replace(".", "_")

    def field(self, spacing: float) -> RandomField:
        """The random field on points `spacing` m apart (eq. 13 correlation, eq. 18 marginal)."""
        return field_from_spec(self.table, self.mean, spacing)

    def to_dict(self) -> dict:
        return {"key": self.key, **{k: plain(v) for k, v in self.table.items()},
                "mean": self.mean}


@dataclass(frozen=True, eq=False)
class EnsembleSpec:
    """The random keys, the number of samples, the seed and the batch size of an ensemble.

    Build it from a run configuration with :meth:`from_config` (or :meth:`from_toml`).
    `config_text` is stored in the result's attributes as given (the TOML text).
    """

    keys: tuple[RandomKey, ...]
    n_samples: int
    seed: int
    batch_size: int = 8
    config_text: str = ""

    def __post_init__(self):
        if not self.keys:
            raise VtcdError('an ensemble needs at least one random key: add a table such as '
                            '[random."pad.stiffness_z"] with distribution = "normal", cv = 0.2')
        names = [k.key for k in self.keys]
        if len(set(names)) != len(names):
            raise VtcdError(f"random keys repeat: {', '.join(names)}; give each key once")
        _check_count("n_samples", self.n_samples, "the number of samples, e.g. 200")
        _check_count("batch_size", self.batch_size, "samples per batch, e.g. 8")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise VtcdError(f"seed={self.seed!r} must be a non-negative integer, e.g. 1")

    @classmethod
    def from_config(cls, config: Mapping | None, n_samples: int, seed: int | None = None,
                    batch_size: int = 8, assignments: Sequence[str] = (),
                    config_text: str | None = None) -> EnsembleSpec:
        """The spec of a run configuration (a dict from :func:`vtcd.config.read_config`).

        Random keys come from its ``[random."group.key"]`` tables (in their order); the mean of
        each is the table's ``mean`` or else the key's value in the track parameter set (with
        ``--set`` overrides `assignments` applied; ``random.pad.stiffness_z.cv=0.3`` sets a
        table entry). `seed` defaults to the configuration's ``run.seed``, else 1.
        """
        from vtcd.params import schema

        config = apply_config_assignments(config, assignments)
        tables = {t.key: t.spec() for t in config.random}
        if not tables:
            raise VtcdError('the configuration has no [random."group.key"] table: an ensemble '
                            'needs at least one random track key, e.g. [random."pad.stiffness_z"]'
                            ' with distribution = "normal" and cv = 0.2 (or --set '
                            'random.pad.stiffness_z.cv=0.2)')
        params = config.track_parameters()
        specs = schema("track")
        keys = []
        for key, table in tables.items():
            keys.append(_random_key(key, table, params, specs))
        if seed is None:
            seed = config.run.seed
        text = config_text if config_text is not None else config.to_toml()
        return cls(tuple(keys), n_samples, seed, batch_size, text)

    @classmethod
    def from_toml(cls, path: str | Path | None, n_samples: int, seed: int | None = None,
                  batch_size: int = 8, assignments: Sequence[str] = ()) -> EnsembleSpec:
        """:meth:`from_config` on a TOML run-configuration file (its text is kept)."""
        from vtcd.config import RunConfig

        text = Path(path).read_text() if path is not None and Path(path).exists() else ""
        return cls.from_config(RunConfig.load(path), n_samples, seed, batch_size, assignments,
                               text)

    def key(self, name: str) -> RandomKey:
        for k in self.keys:
            if k.key == name:
                return k
        raise VtcdError(f"{name!r} is not a random key of this ensemble: "
                        f"{', '.join(k.key for k in self.keys)}")

    def keys_json(self) -> str:
        """The random keys with their tables and means, as stored in the attributes."""
        return json.dumps([k.to_dict() for k in self.keys], sort_keys=True)


def _random_key(key, table, params, specs) -> RandomKey:
    if key not in specs:
        from vtcd.params.core import unknown_key_error

        raise unknown_key_error(key, sorted(specs))
    spec = specs[key]
    if spec.choices is not None or not spec.spatial:
        raise VtcdError(f'[random."{key}"]: {key} cannot vary along the line (it is '
                        f"{'a choice' if spec.choices else 'a single number'}); random keys "
                        "must be spatial numbers such as pad.stiffness_z or cam.stiffness_z")
    if not isinstance(table, Mapping):
        raise VtcdError(f'[random."{key}"] must be a table (distribution, cv, '
                        f"correlation_length, ...), got {table!r}")
    unknown = [k for k in table if k not in TABLE_KEYS]
    if unknown:
        raise VtcdError(f'[random."{key}"]: unknown entr{"y" if len(unknown) == 1 else "ies"} '
                        f"{', '.join(unknown)}; valid: {', '.join(TABLE_KEYS)}")
    mean = table.get("mean", params[key])
    if callable(mean) or np.ndim(mean) != 0:
        raise VtcdError(f'[random."{key}"]: the track gives {key} as a field, not one number, '
                        f'so the mean of the random field is unknown; give mean = ... '
                        f'({spec.unit}) in [random."{key}"]')
    mean = float(mean)
    rk = RandomKey(key, dict(table), mean)
    try:
        rk.field(1.0)  # validates the marginal and the correlation (cv, distribution, r0/r1)
    except VtcdError as exc:
        raise VtcdError(f'[random."{key}"]: {exc}') from None
    return rk


def apply_config_assignments(config, assignments: Sequence[str]):
    """The :class:`vtcd.config.RunConfig` of `config` (a RunConfig, a mapping as TOML reads
    it, a path or None) with the ``--set`` items applied."""
    from vtcd.config import as_config

    return as_config(config, assignments)


# --------------------------------------------------------------------------------------------
# Drawing the fields
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FieldPoints:
    """Where a random key's field lives in a model: n_points points `spacing` m apart.

    `dim` names the dimension of the field in a store (e.g. "pad"); `coord` and `x` give the
    points' positions along the line (m) as a coordinate on that dimension.
    """

    n_points: int
    spacing: float
    dim: str
    coord: str | None = None
    x: np.ndarray | None = None


def draw_fields(spec: EnsembleSpec, n_points, spacing, sample_indices) -> dict[str, np.ndarray]:
    """The random fields of the given samples: {key: array (len(sample_indices), n_points)}.

    `n_points` and `spacing` (m) are numbers or mappings {key: value}. Sample i draws from its
    own generator ``sample_rngs(spec.seed, [i])``, key after key in the spec's order, so its
    fields do not depend on which other samples are drawn with it. For a single key this is
    ``field.sample(n_points, rng=seed, n_samples=n)`` of :class:`vtcd.fields.RandomField`.
    """
    idx = _indices(sample_indices)
    npts = _per_key(n_points, spec, "n_points")
    step = _per_key(spacing, spec, "spacing")
    for k in spec.keys:
        _check_count(f"n_points of {k.key}", npts[k.key], "the number of points of its field")
    fields = {k.key: k.field(float(step[k.key])) for k in spec.keys}
    return draw_by_sample(fields, {k.key: int(npts[k.key]) for k in spec.keys}, spec.seed, idx)


def _per_key(value, spec: EnsembleSpec, what: str) -> dict:
    if isinstance(value, Mapping):
        missing = [k.key for k in spec.keys if k.key not in value]
        if missing:
            raise VtcdError(f"{what} lacks the random key(s) {', '.join(missing)}: give one "
                            "value per key, or one number for all")
        return {k.key: value[k.key] for k in spec.keys}
    return {k.key: value for k in spec.keys}


def _indices(sample_indices) -> np.ndarray:
    idx = np.asarray(list(sample_indices) if not isinstance(sample_indices, np.ndarray)
                     else sample_indices)
    if idx.ndim != 1 or (idx.size and (not np.issubdtype(idx.dtype, np.integer)
                                       or idx.min() < 0)):
        raise VtcdError("sample_indices must be a 1-D sequence of non-negative integers, "
                        "e.g. range(0, 8)")
    return idx.astype(np.int64)
