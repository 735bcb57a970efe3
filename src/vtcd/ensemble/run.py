"""Running an ensemble into its store: :func:`run_ensemble`.

It creates the store (or checks an existing one for ``resume``), runs the batches still to do
with an executor of :mod:`vtcd.ensemble.executors` and writes each finished one through the
store's single writer. Batches lost to the machinery stay "not run" and
:class:`EnsembleIncomplete` says so at the end.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import xarray as xr

from vtcd.ensemble.executors import (_BatchResult, _batches, _check_executor, _progress,
                                     _run_batch, _run_dask, _run_pool)
from vtcd.ensemble.runners import Runner
from vtcd.ensemble.spec import EnsembleSpec
from vtcd.ensemble.status import STATUS_NOT_RUN
from vtcd.ensemble.store import (EnsembleSummary, _check_resume, _check_template,
                                 _create_store, _is_store, _summary, _Writer)
from vtcd.errors import VtcdError



class EnsembleIncomplete(VtcdError):
    """Some batches were lost (a worker process died, the cluster went away); the finished
    samples are stored and ``resume=True`` computes the rest. ``summary`` says where it stands."""

    def __init__(self, message: str, summary: EnsembleSummary):
        super().__init__(message)
        self.summary = summary



def run_ensemble(runner: Runner, spec: EnsembleSpec, store_path: str | Path, *,
                 workers: int = 1, scheduler_address: str | None = None, resume: bool = False,
                 overwrite: bool = False, retry_failed: bool = False,
                 progress: bool = True) -> EnsembleSummary:
    """Run the ensemble of `spec` with `runner` into the Zarr store `store_path`.

    The store is created first with the whole ``sample`` dimension: every sample's drawn
    fields, ``run_status`` = -1, the configuration text, the seed and the runner's options in
    the attributes. Batches run in this process (``workers=1``), in `workers` spawned local
    processes (BLAS / OpenMP / numba threads 1 each), or on the Dask cluster at
    `scheduler_address`; each finished batch is written into its region at once, by this
    process only. With ``resume=True`` an existing store is completed: only samples with
    status -1 (and > 0 too with `retry_failed`) are computed, after checking that the seed,
    samples, random keys and runner options are those of the store; without it an existing
    store is an error unless `overwrite`.

    Local workers are spawned: a script that calls this must guard its entry point with
    ``if __name__ == "__main__":`` (as the ``vtcd`` command does).

    A failing sample or batch is recorded in ``run_status`` / ``run_message``. Batches lost to
    the machinery (a worker process died) stay at -1 and :class:`EnsembleIncomplete` is raised
    at the end; an interruption (KeyboardInterrupt) keeps the finished batches. Returns an
    :class:`EnsembleSummary`.
    """
    path = Path(store_path)
    if not isinstance(runner, Runner):
        raise VtcdError(f"{type(runner).__name__} is not an ensemble Runner: it needs kind, "
                        "describe(), field_points(key), template() and __call__(sample_indices, "
                        "fields) (see vtcd.ensemble.StaticRunner)")
    _check_executor(workers, scheduler_address)
    points = {k.key: runner.field_points(k.key) for k in spec.keys}
    template = runner.template()
    _check_template(template, spec, points)
    t0 = time.perf_counter()
    exists = _is_store(path)
    if path.exists() and not exists:
        raise VtcdError(f"{path} exists and is not a Zarr store: choose another output path")
    if exists and not resume and not overwrite:
        raise VtcdError(f"{path} already exists: pass resume=True (--resume) to complete "
                        "it, overwrite=True (--overwrite) to replace it, or another path")
    if exists and resume:
        _check_resume(path, spec, runner, template, points)
    else:
        _create_store(path, spec, runner, template, points)

    store = xr.open_zarr(path)
    chunk = int(store["run_status"].encoding.get("chunks", (spec.batch_size,))[0])
    status = store["run_status"].values
    todo = status == STATUS_NOT_RUN
    if retry_failed:
        todo |= status > 0
    batches = list(_batches(np.flatnonzero(todo), min(spec.batch_size, chunk), chunk))
    names = [k.variable for k in spec.keys]

    def fields_of(idx: np.ndarray) -> dict[str, np.ndarray]:
        sl = slice(int(idx[0]), int(idx[-1]) + 1)
        return {k.key: np.asarray(store[v].isel(sample=sl).values)
                for k, v in zip(spec.keys, names)}

    writer = _Writer(path, template)
    computed: list[int] = []
    lost: list[str] = []
    n_todo = int(todo.sum())
    with _progress(progress, n_todo, path.name) as advance:
        def handle(idx, res: _BatchResult | None, error: str | None = None):
            if res is None:  # lost to the machinery: stays "not run"
                lost.append(f"samples {idx[0]}-{idx[-1]}: {error}")
                advance(len(idx), 0)
                return
            n_bad = writer.write(idx, res)
            computed.extend(int(i) for i in idx)
            advance(len(idx), n_bad)

        if not batches:
            how = "nothing left to compute"
        elif scheduler_address is not None:
            how = _run_dask(runner, batches, fields_of, handle, scheduler_address)
        elif workers > 1 and len(batches) > 1:
            how = _run_pool(runner, batches, fields_of, handle, workers)
        else:
            how = "this process"
            for idx in batches:
                handle(idx, _run_batch(runner, idx, fields_of(idx)))
    store.close()
    summary = _summary(path, spec.n_samples, computed, time.perf_counter() - t0, how)
    if lost:
        raise EnsembleIncomplete(
            f"{len(lost)} batch(es) lost ({lost[0]}); {summary.n_samples - summary.n_not_run} "
            f"samples are stored in {path}: run again with resume=True (--resume) to compute "
            f"the {summary.n_not_run} not run", summary)
    return summary


