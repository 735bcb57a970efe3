"""vtcd: railway vehicle-slab-track coupled dynamics with spatially random track properties.

Everything inside the package is in SI units (N, m, s, kg, Pa, rad). The public API is
imported on first use (PEP 562), so ``import vtcd`` stays fast:

* :func:`vtcd.run` and :func:`vtcd.build` (:mod:`vtcd.pipeline`): a run configuration to a
  finished result, or to a :class:`BuiltRun` that runs many samples;
* :class:`vtcd.RunConfig`, :func:`vtcd.load_config` (:mod:`vtcd.config`);
* :func:`vtcd.load_set` (:mod:`vtcd.params`), :class:`vtcd.SlabTrack` (:mod:`vtcd.track`);
* :class:`vtcd.Irregularity` (:mod:`vtcd.irregularity`), :class:`vtcd.RandomField`
  (:mod:`vtcd.fields`); the errors :class:`vtcd.VtcdError` and its subclasses.
"""

from __future__ import annotations

from vtcd.lazy import lazy_exports

__version__ = "0.1.0"

_API = {
    "run": "vtcd.pipeline", "build": "vtcd.pipeline", "BuiltRun": "vtcd.pipeline",
    "RunConfig": "vtcd.config", "load_config": "vtcd.config",
    "load_set": "vtcd.params", "ParameterSet": "vtcd.params",
    "SlabTrack": "vtcd.track",
    "Irregularity": "vtcd.irregularity", "RandomField": "vtcd.fields",
    "VtcdError": "vtcd.errors", "ParameterError": "vtcd.errors", "ModelError": "vtcd.errors",
}

__all__ = ["__version__", *_API]


__getattr__, __dir__ = lazy_exports("vtcd", _API, globals())
