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

from vtcd.ensemble.executors import (
    _batches,
    _BatchResult,
    _check_executor,
    _progress,
    _run_batch,
    _run_dask,
    _run_pool,
)
from vtcd.ensemble.integrity import (
    StoreDamaged,
    StoreIdentity,
    StoreLock,
    file_hashes,
    open_store,
    repair_metadata,
    verify_store,
)
from vtcd.ensemble.runners import Runner
from vtcd.ensemble.spec import EnsembleSpec
from vtcd.ensemble.status import STATUS_NOT_RUN
from vtcd.ensemble.store import (
    EnsembleSummary,
    _check_resume,
    _check_template,
    _create_store,
    _draw,
    _is_store,
    _summary,
    _Writer,
    note_forced_resume,
    write_fresh,
)
from vtcd.errors import VtcdError


class EnsembleIncomplete(VtcdError):
    """Some batches were lost (a worker process died, the cluster went away); the finished
    samples are stored and ``resume=True`` computes the rest. ``summary`` says where it stands."""

    def __init__(self, message: str, summary: EnsembleSummary):
        super().__init__(message)
        self.summary = summary


def run_ensemble(runner: Runner, spec: EnsembleSpec, store_path: str | Path, *,
                 workers: int = 1, scheduler_address: str | None = None, resume: bool = False,
                 overwrite: bool = False, retry_failed: bool = False, repair: bool = False,
                 force: bool = False, progress: bool = True) -> EnsembleSummary:
    """Run the ensemble of `spec` with `runner` into the Zarr store `store_path`.

    The store is created first with the whole ``sample`` dimension: every sample's drawn
    fields, ``run_status`` = -1, the configuration text, the seed, the runner's options and the
    SHA-256 of every input file in the attributes. Batches run in this process
    (``workers=1``), in `workers` spawned local processes (BLAS / OpenMP / numba threads 1
    each), or on the Dask cluster at `scheduler_address`; each finished batch is written into
    its region at once, by this process only, with a checksum per sample. A lock file
    ``<store>.lock`` keeps a second process off the store, and a store replaced under a
    running ensemble stops it.

    With ``resume=True`` an existing store is completed: only samples with status -1 (and > 0
    too with `retry_failed`) are computed, after checking that the seed, samples, random keys,
    runner options and input files are those of the store (`force` resumes although an input
    file changed, noting it in the store) and that every finished sample still matches its
    checksum: damaged samples are an error (:class:`StoreDamaged`) unless `repair`, which
    recomputes every sample of a damaged chunk. Without `resume` an existing store is an error
    unless `overwrite`.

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
    if (repair or force) and not resume:
        raise VtcdError("repair and force act on an existing store: add resume=True (--resume)")
    points = {k.key: runner.field_points(k.key) for k in spec.keys}
    template = runner.template()
    _check_template(template, spec, points)
    inputs = file_hashes(runner.input_files() if hasattr(runner, "input_files") else [])
    with StoreLock(path):
        t0 = time.perf_counter()
        repaired, identity = _prepare_store(path, spec, runner, template, points, inputs,
                                            resume=resume, overwrite=overwrite, repair=repair,
                                            force=force)
        computed, lost, how = _compute(path, spec, runner, template, points, identity, workers,
                                       scheduler_address, retry_failed, progress)
        summary = _summary(path, spec.n_samples, computed, time.perf_counter() - t0, how,
                           repaired)
    if lost:
        raise EnsembleIncomplete(
            f"{len(lost)} batch(es) lost ({lost[0]}); {summary.n_samples - summary.n_not_run} "
            f"samples are stored in {path}: run again with resume=True (--resume) to compute "
            f"the {summary.n_not_run} not run", summary)
    return summary


def _prepare_store(path, spec, runner, template, points, inputs, *, resume, overwrite, repair,
                   force) -> tuple[tuple[int, ...], StoreIdentity]:
    """Create the store, or check an existing one for a resume (repairing it if asked);
    returns the samples reset for recomputation by the repair and the store's identity."""
    exists = _is_store(path)
    if path.exists() and not exists:
        raise VtcdError(f"{path} exists and is not a Zarr store: choose another output path")
    if exists and not resume and not overwrite:
        raise VtcdError(f"{path} already exists: pass resume=True (--resume) to complete "
                        "it, overwrite=True (--overwrite) to replace it, or another path")
    if not (exists and resume):
        store_id = _create_store(path, spec, runner, template, points, inputs)
        return (), StoreIdentity.of(path, store_id)
    if repair:
        repair_metadata(path)
    changed, store_id = _check_resume(path, spec, runner, template, points, inputs, force)
    identity = StoreIdentity.of(path, store_id)
    if changed:
        note_forced_resume(path, changed, inputs)
    damage = verify_store(path)
    if damage and not repair:
        raise StoreDamaged(f"{path} is damaged: {damage.describe()}; run again with "
                           "repair=True (--repair) to recompute them", damage)
    with open_store(path) as ds:
        chunk = int(ds["run_status"].encoding.get("chunks", (spec.batch_size,))[0])
    starts = sorted({i - i % chunk for i in damage.samples})
    for start in starts:
        write_fresh(path, spec, template, points, start, min(start + chunk, spec.n_samples))
    return tuple(i for s in starts for i in range(s, min(s + chunk, spec.n_samples))), identity


def _compute(path, spec, runner, template, points, identity, workers, scheduler_address,
             retry_failed, progress) -> tuple[list[int], list[str], str]:
    """Run the samples still to do; returns those computed, the batches lost and how."""
    with open_store(path) as store:
        chunk = int(store["run_status"].encoding.get("chunks", (spec.batch_size,))[0])
        status = store["run_status"].values
    todo = status == STATUS_NOT_RUN
    if retry_failed:
        todo |= status > 0
    batches = list(_batches(np.flatnonzero(todo), min(spec.batch_size, chunk), chunk))
    drawn: dict[int, dict] = {}

    def fields_of(idx: np.ndarray) -> dict[str, np.ndarray]:
        drawn[int(idx[0])] = _draw(spec, points, idx)  # the draw is the store's, exactly
        return drawn[int(idx[0])]

    writer = _Writer(path, spec, template, points, identity)
    computed: list[int] = []
    lost: list[str] = []
    with _progress(progress, int(todo.sum()), path.name) as advance:
        def handle(idx, res: _BatchResult | None, error: str | None = None):
            fields = drawn.pop(int(idx[0]), None)
            if res is None:  # lost to the machinery: stays "not run"
                lost.append(f"samples {idx[0]}-{idx[-1]}: {error}")
                advance(len(idx), 0)
                return
            n_bad = writer.write(idx, res, fields if fields is not None else fields_of(idx))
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
    identity.check()  # what the summary reads is still this run's store
    return computed, lost, how
