"""Ensembles of random-track samples: batches, worker processes or Dask, a Zarr store, resume.

An ensemble runs one model many times, each *sample* with its own random fields of track
parameters (the ``[random."group.key"]`` tables of the run configuration), and stores every
sample's responses beside its inputs in one Zarr store. The package is cut by job:

* :mod:`vtcd.ensemble.spec` -- what is random (:class:`EnsembleSpec`, :class:`RandomKey`) and
  the draw of the fields (:func:`draw_fields`);
* :mod:`vtcd.ensemble.runners` -- the per-batch simulate functions (:class:`DynamicRunner`, the
  coupled run of ``vtcd run``; :class:`StaticRunner`; :func:`register_runner`);
* :mod:`vtcd.ensemble.executors` -- this process, spawned local workers, a Dask cluster;
* :mod:`vtcd.ensemble.store` -- the Zarr store, its resume check and its single writer;
* :mod:`vtcd.ensemble.integrity` -- input-file hashes, per-sample checksums, the store lock;
* :mod:`vtcd.ensemble.run` -- :func:`run_ensemble`, which puts these together;
* :mod:`vtcd.ensemble.status` -- the run-status codes shared with single runs.

Run status codes (``run_status``): -1 not run, 0 ok, 1 non-finite (diverged) response, 2 the
sample raised an exception (message in ``run_message``), 3 the runner raised for the whole
batch. SI units throughout.

The names below are imported on first use, so ``vtcd.ensemble.spec`` and
``vtcd.ensemble.status`` can be imported without the rest of the machinery.
"""

from __future__ import annotations

from vtcd.lazy import lazy_exports

_WHERE = {
    "vtcd.ensemble.status": ("STATUS_NOT_RUN", "STATUS_OK", "STATUS_NONFINITE",
                             "STATUS_SAMPLE_ERROR", "STATUS_BATCH_ERROR", "STATUS_CODES",
                             "status_attrs"),
    "vtcd.ensemble.spec": ("RandomKey", "EnsembleSpec", "FieldPoints", "draw_fields",
                           "apply_config_assignments", "TABLE_KEYS"),
    "vtcd.ensemble.runners": ("Runner", "StaticRunner", "DynamicRunner", "batch_dataset",
                              "make_runner", "register_runner", "RUNNERS"),
    "vtcd.ensemble.executors": ("THREAD_ENV",),
    "vtcd.ensemble.store": ("EnsembleSummary", "store_info"),
    "vtcd.ensemble.integrity": ("StoreDamaged", "StoreLocked", "verify_store"),
    "vtcd.ensemble.run": ("EnsembleIncomplete", "run_ensemble"),
}
_MODULE_OF = {name: module for module, names in _WHERE.items() for name in names}
__all__ = [name for names in _WHERE.values() for name in names]  # noqa: PLE0605


__getattr__, __dir__ = lazy_exports("vtcd.ensemble", _MODULE_OF, globals())
