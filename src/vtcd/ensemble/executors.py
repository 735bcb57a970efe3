"""Executors of an ensemble's batches: this process, local worker processes, a Dask cluster.

Local workers are spawned (not forked) with BLAS / OpenMP / numba threads set to 1, one per
core; each keeps the runner it was started with for all its batches. On a Dask distributed
cluster the runner is scattered once to every worker; thread settings there are the cluster's
own (dask's nanny sets OMP / MKL / OPENBLAS threads to 1 by default). Either way at most twice
as many batches as workers are in flight, and every finished batch is handed back to the
calling process (the single writer of the store) as it arrives.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import xarray as xr

from vtcd.ensemble.status import _one_line
from vtcd.errors import VtcdError

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


@dataclass
class _BatchResult:
    indices: np.ndarray
    dataset: xr.Dataset | None
    error: str | None
    elapsed: float


def _run_batch(runner, indices: np.ndarray, fields: Mapping[str, np.ndarray]) -> _BatchResult:
    """Run one batch; an exception from the runner becomes a recorded batch failure."""
    t0 = time.perf_counter()
    try:
        ds = runner(indices, fields)
        err = None
    except Exception as exc:
        ds, err = None, _one_line(exc)
    return _BatchResult(indices, ds, err, time.perf_counter() - t0)


_WORKER_RUNNER = None


def _init_worker(runner, parent: int | None = None) -> None:
    """In a spawned worker: keep the runner for all its batches, and end with the process
    that started the pool (a worker must not outlive a writer killed with SIGKILL)."""
    global _WORKER_RUNNER
    _WORKER_RUNNER = runner
    if parent is not None:
        import threading

        threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()


def _exit_with_parent(parent: int, every: float = 0.5) -> None:
    while os.getppid() == parent:
        time.sleep(every)
    os._exit(1)  # the pool's process is gone: nothing would read this worker's results


def _pool_task(indices, fields) -> _BatchResult:
    return _run_batch(_WORKER_RUNNER, indices, fields)



def _check_executor(workers, scheduler_address) -> None:
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise VtcdError(f"workers={workers!r} must be a positive integer (1 = run in this "
                        "process; the machine has "
                        f"{_cpu_count()} cores)")
    if scheduler_address is not None and workers != 1:
        raise VtcdError("give either workers (local processes) or scheduler_address (a Dask "
                        "cluster), not both")


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _batches(todo: np.ndarray, size: int, chunk: int) -> Iterator[np.ndarray]:
    """Contiguous runs of `todo`, cut at store-chunk boundaries and at `size` samples."""
    if todo.size == 0:
        return
    cuts = np.flatnonzero((np.diff(todo) != 1) | (np.diff(todo // chunk) != 0)) + 1
    for run in np.split(todo, cuts):
        for k in range(0, run.size, size):
            yield run[k:k + size]


def _window(submit, wait_any, batches, window, handle, lost_error) -> None:
    """Keep up to `window` batches in flight; hand each to `handle` as it finishes."""
    pending: dict = {}
    queue = iter(batches)
    broken: str | None = None
    while True:
        while broken is None and len(pending) < window:
            idx = next(queue, None)
            if idx is None:
                break
            try:
                pending[submit(idx)] = idx
            except Exception as exc:  # the executor is gone: the rest is not run
                broken = _one_line(exc)
                handle(idx, None, broken)
        if not pending:
            break
        for fut in wait_any(list(pending)):
            idx = pending.pop(fut)
            try:
                res = fut.result()
            except Exception as exc:  # a worker died, the batch was lost in transit, ...
                handle(idx, None, lost_error(exc))
                continue
            handle(idx, res)
    if broken is not None:
        for idx in queue:
            handle(idx, None, broken)


def _run_pool(runner, batches, fields_of, handle, workers) -> str:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with _single_threaded_children():
        pool = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_worker, initargs=(runner, os.getpid()))
        try:
            _window(lambda idx: pool.submit(_pool_task, idx, fields_of(idx)),
                    lambda fs: wait(fs, return_when=FIRST_COMPLETED).done,
                    batches, 2 * workers, handle, _one_line)
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
    return f"{workers} local worker processes"


def _stop_pool(pool) -> None:
    """Cancel what has not started and end the worker processes this pool started."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def _run_dask(runner, batches, fields_of, handle, address) -> str:
    try:
        import distributed
    except ImportError:
        raise VtcdError("scheduler_address needs dask.distributed: install the ensemble extra "
                        "(pip install 'vtcd[ensemble]')") from None
    try:
        client = distributed.Client(address, set_as_default=False, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise VtcdError(f"cannot reach the Dask scheduler at {address!r} ({_one_line(exc)}): "
                        "start one (dask scheduler; dask worker ADDRESS --nthreads 1) or check "
                        "the address") from None
    futures: list = []
    try:
        nthreads = sum(client.nthreads().values()) or 1
        remote_runner = client.scatter(runner, broadcast=True, hash=False)

        def submit(idx):
            fut = client.submit(_run_batch, remote_runner, idx, fields_of(idx), pure=False)
            futures.append(fut)
            return fut

        with client.as_current():  # distributed.wait looks for the current client
            _window(submit,
                    lambda fs: distributed.wait(fs, return_when="FIRST_COMPLETED").done,
                    batches, 2 * nthreads, handle, _one_line)
        how = f"Dask cluster at {address} ({nthreads} worker threads)"
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()
    return how


@contextmanager
def _single_threaded_children():
    """Processes started inside see OMP/OPENBLAS/MKL/NUMBA_NUM_THREADS = 1: one thread per core."""
    old = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update({k: "1" for k in THREAD_ENV})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextmanager
def _progress(enabled: bool, total: int, label: str):
    """A rich progress bar with ETA; yields advance(n_samples, n_failed)."""
    if not enabled or total == 0:
        yield lambda n, bad: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    failed = [0]
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("samples, {task.fields[failed]} failed"), TimeElapsedColumn(),
                  TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True)) as bar:
        task = bar.add_task(label, total=total, failed=0)

        def advance(n, bad):
            failed[0] += bad
            bar.update(task, advance=n, failed=failed[0])

        yield advance

