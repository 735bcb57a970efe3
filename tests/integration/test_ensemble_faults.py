"""Faults of whole processes on an ensemble store: SIGKILL at random moments then resume, and a
second process on a store that one is writing (refused, the first unharmed)."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vtcd import ensemble as E
from vtcd.ensemble.integrity import lock_path, verify_store

pytestmark = pytest.mark.integration

N, BATCH, SEED, LENGTH = 24, 4, 3, 13.0
CFG = {"random": {"pad.stiffness_z": {"distribution": "lognormal", "cv": 0.2}}}
DRIVER = f"""
import os, signal, sys, threading, time
from vtcd import ensemble as E

class Slow(E.StaticRunner):
    pause = float(sys.argv[3])
    def __call__(self, sample_indices, fields):
        time.sleep(self.pause)
        return super().__call__(sample_indices, fields)

cfg = {CFG!r}
runner = Slow(cfg, length={LENGTH!r})
spec = E.EnsembleSpec.from_config(cfg, {N}, {SEED}, {BATCH})
delay = float(sys.argv[2])
if delay > 0:
    threading.Timer(delay, lambda: os.kill(os.getpid(), signal.SIGKILL)).start()
print("started", flush=True)
E.run_ensemble(runner, spec, sys.argv[1], resume=os.path.exists(sys.argv[1]), progress=False,
               workers=int(sys.argv[4]) if len(sys.argv) > 4 else 1)
"""


def spec():
    return E.EnsembleSpec.from_config(CFG, N, SEED, BATCH)


def runner():
    return E.StaticRunner(CFG, length=LENGTH)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("faults") / "reference.zarr"
    t0 = time.perf_counter()
    E.run_ensemble(runner(), spec(), path, progress=False)
    return path, time.perf_counter() - t0


@pytest.fixture()
def driver(tmp_path):
    path = tmp_path / "driver.py"
    path.write_text(DRIVER)
    return path


def is_store(path):
    return (path / ".zmetadata").is_file()


def test_sigkill_at_random_moments_then_resume_reproduces_the_uninterrupted_run(
        reference, driver, tmp_path, same_values):
    ref, seconds = reference
    pause = 0.05  # s per batch, so that the run spans a few seconds after start-up
    delays = np.random.default_rng(20261215).uniform(0.0, seconds + N / BATCH * pause, 5)
    killed = 0
    for k, delay in enumerate(delays):
        store = tmp_path / f"killed{k}.zarr"
        start = subprocess.Popen([sys.executable, str(driver), str(store), "0", str(pause)],
                                 stdout=subprocess.PIPE, text=True)
        assert start.stdout.readline().strip() == "started"  # imports done: time the kill
        time.sleep(delay)
        start.kill()
        start.wait()
        killed += start.returncode == -9
        if is_store(store):
            assert not verify_store(store)  # a kill leaves no damaged sample behind
        summary = E.run_ensemble(runner(), spec(), store, resume=store.exists(),
                                 progress=False)
        assert summary.n_ok == N and not lock_path(store).exists()
        same_values(ref, store)
    assert killed >= 3  # most moments fell inside the run


def test_a_second_process_on_a_busy_store_is_refused_and_the_first_is_unharmed(
        reference, driver, tmp_path, same_values):
    ref, _ = reference
    store = tmp_path / "busy.zarr"
    first = subprocess.Popen([sys.executable, str(driver), str(store), "0", "2.0"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert first.stdout.readline().strip() == "started"
    for _ in range(200):
        if is_store(store):
            break
        time.sleep(0.05)
    owner = f"in use by process {first.pid}"
    with pytest.raises(E.StoreLocked, match=owner):
        E.run_ensemble(runner(), spec(), store, resume=True, progress=False)
    with pytest.raises(E.StoreLocked, match=owner):  # and overwriting it is refused too
        E.run_ensemble(runner(), spec(), store, overwrite=True, progress=False)
    config = tmp_path / "c.toml"
    config.write_text('[random."pad.stiffness_z"]\ndistribution = "lognormal"\ncv = 0.2\n')
    res = subprocess.run([sys.executable, "-m", "vtcd", "ensemble", str(config), "--kind",
                          "static", "--length", "13", "-n", str(N), "--seed", str(SEED),
                          "--batch", str(BATCH), "--resume", "-o", str(store), "--no-progress"],
                         capture_output=True, text=True)
    assert res.returncode != 0 and owner in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert first.wait(timeout=120) == 0, first.stderr.read()
    assert not lock_path(store).exists() and not verify_store(store)
    same_values(ref, store)


def children(pid: int) -> list[int]:
    """The processes whose parent is `pid` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def finished(store) -> int:
    try:
        with xr.open_zarr(store) as ds:
            return int((ds["run_status"].values == 0).sum())
    except Exception:  # noqa: BLE001 - not there yet, or being written
        return 0


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow  # two spawned workers start up: about a minute on a busy machine
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_worker_processes_end_when_the_writer_is_killed(reference, driver, tmp_path, same_values):
    ref, _ = reference
    store = tmp_path / "pool.zarr"
    first = subprocess.Popen([sys.executable, str(driver), str(store), "0", "0.5", "2"],
                             stdout=subprocess.PIPE, text=True)
    assert first.stdout.readline().strip() == "started"
    workers = []
    for _ in range(300):  # until the pool's two workers are up
        workers = [p for p in children(first.pid) if "spawn_main" in
                   Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")]
        if len(workers) == 2:
            break
        time.sleep(0.05)
    assert len(workers) == 2
    for _ in range(600):  # until a batch is stored: the workers are past their start-up
        if finished(store):
            break
        time.sleep(0.05)
    first.kill()
    first.wait()
    deadline = time.time() + 30
    while any(alive(p) for p in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in workers), "a worker outlived the killed writer"
    summary = E.run_ensemble(runner(), spec(), store, resume=True, progress=False)
    assert summary.n_ok == N
    same_values(ref, store)
