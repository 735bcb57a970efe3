"""`vtcd ensemble`: many random-track samples into one Zarr store (workers, Dask, resume)."""

from __future__ import annotations

from pathlib import Path

import click

from vtcd.cli.common import config_argument, echo_json, set_option
from vtcd.ensemble import RUNNERS
from vtcd.errors import VtcdError


def _workers(value: str) -> int:
    from vtcd.ensemble.executors import _cpu_count

    if value == "auto":
        return _cpu_count()
    try:
        n = int(value)
    except ValueError:
        n = 0
    if n < 1:
        raise click.BadParameter(f"{value!r}: give a positive number of processes or 'auto' "
                                 "(one per core)", param_hint="--workers")
    return n


def _stored_config(text: str) -> dict:
    """The run configuration kept in a store (TOML text, or JSON for a dict-made store)."""
    import json
    import tomllib

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        try:
            return json.loads(text)
        except ValueError:
            raise VtcdError("the store's config_text is neither TOML nor JSON: pass the "
                            "CONFIG file it was made from") from None


def _stored_toml(text: str) -> None:
    import tomllib

    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        raise VtcdError("the store's config_text is not a TOML run configuration: pass the "
                        "CONFIG file it was made from") from None


@click.command("ensemble")
@config_argument
@click.option("-n", "--samples", "n_samples", type=int, default=None,
              help="Number of samples (required for a new store; a resume reads the store's).")
@click.option("--seed", type=int, default=None,
              help="Base seed [default: run.seed of the configuration, else 1].")
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path),
              default=Path("ensemble.zarr"), show_default=True, help="Zarr store to write.")
@click.option("--kind", type=click.Choice(sorted(RUNNERS)), default="dynamic",
              show_default=True,
              help="What each sample computes: 'dynamic' = the coupled vehicle-track run of "
                   "`vtcd run` over the configured line; 'static' = the slab track's static "
                   "response under wheel loads.")
@click.option("--workers", "workers", default="1", show_default=True, metavar="N|auto",
              help="Local worker processes (1 = in this process; auto = one per core).")
@click.option("--scheduler", "scheduler", default=None, metavar="ADDRESS",
              help="Run on a Dask distributed cluster, e.g. tcp://10.0.0.5:8786.")
@click.option("--batch", "batch_size", type=click.IntRange(min=1), default=None,
              help="Samples per batch (and per Zarr chunk) [default: 8, or the store's].")
@click.option("--resume", is_flag=True,
              help="Complete an existing store: compute only the samples not yet run.")
@click.option("--retry-failed", is_flag=True,
              help="With --resume, also recompute samples whose run_status is > 0.")
@click.option("--repair", is_flag=True,
              help="With --resume, recompute the samples that fail their checksum or whose "
                   "chunks are missing or unreadable (the whole chunk holding each).")
@click.option("--force", is_flag=True,
              help="With --resume, go on although an input file named by the configuration "
                   "changed since the store was made (noted in the store).")
@click.option("--overwrite", is_flag=True, help="Replace an existing store.")
@click.option("--length", type=float, default=None,
              help="static: modelled track length (m), rounded up to whole slabs [default: "
                   "32.5].")
@click.option("--load", type=float, default=None,
              help="static: vertical wheel load per rail (N), at the pad nearest the middle "
                   "[default: 70e3].")
@set_option
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def group(config, n_samples, seed, output, kind, workers, scheduler, batch_size, resume,
          retry_failed, repair, force, overwrite, length, load, assignments, no_progress,
          as_json):
    """Run N samples of random track properties and store every response in OUT.zarr.

    The configuration is that of `vtcd run` (default: the paper's case); the random keys are
    its [random."group.key"] tables, or --set random.pad.stiffness_z.cv=0.2
    (distribution normal unless set). Sample 0 with --seed S is `vtcd run --set run.seed=S`
    of the same configuration. Sample i is the same whatever --workers, --scheduler, --batch
    or --resume. Each finished batch is written at once; an interrupted run is completed with
    --resume, which first checks every stored sample against its checksum (--repair
    recomputes damaged ones) and the input files against their stored SHA-256 (--force goes
    on anyway). A lock file OUT.lock keeps a second process off the store.
    """
    from vtcd.config import read_config
    from vtcd.ensemble import DynamicRunner, EnsembleSpec, make_runner, run_ensemble, store_info

    if output.suffix.lower() != ".zarr":
        raise click.BadParameter(f"{str(output)!r}: an ensemble is a Zarr store; give a name "
                                 "ending in .zarr", param_hint="-o/--output")
    n_workers = _workers(str(workers))
    if scheduler is not None and n_workers != 1:
        raise click.BadParameter("give --workers or --scheduler, not both",
                                 param_hint="--scheduler")
    for flag, name in ((retry_failed, "--retry-failed"), (repair, "--repair"),
                       (force, "--force")):
        if flag and not resume:
            raise click.BadParameter(f"{name} acts on an existing store: add --resume",
                                     param_hint=name)
    if resume and overwrite:
        raise click.BadParameter("--resume keeps the store, --overwrite replaces it: choose one",
                                 param_hint="--overwrite")
    stored = None
    if resume and output.exists():
        if repair:
            from vtcd.ensemble.integrity import repair_metadata

            repair_metadata(output)
        stored = store_info(output)
        n_samples = stored["n_samples"] if n_samples is None else n_samples
        seed = stored["seed"] if seed is None else seed
        batch_size = stored["batch_size"] if batch_size is None else batch_size
        if click.get_current_context().get_parameter_source("kind").name == "DEFAULT":
            kind = stored["runner"].get("kind", kind)  # resume the store's kind
    if n_samples is None:
        raise click.BadParameter("give the number of samples, e.g. -n 200",
                                 param_hint="-n/--samples")
    from_store = config is None and stored is not None and bool(stored["config_text"])
    text = (stored["config_text"] if from_store
            else config.read_text() if config is not None else "")
    if kind == "dynamic":
        if length is not None or load is not None:
            raise click.BadParameter("--length and --load are options of --kind static; the "
                                     "dynamic kind runs the configured line (--set "
                                     "line.length=...)", param_hint="--length/--load")
        # the base seed seeds the whole run, as run.seed does for `vtcd run`
        items = list(assignments) + ([f"run.seed={seed}"] if seed is not None else [])
        if from_store:
            _stored_toml(text)
            runner = DynamicRunner.from_text(text, items)
        else:
            runner = DynamicRunner(config, items)
        spec = runner.spec(n_samples, seed, batch_size or 8, config_text=text)
    else:
        cfg = _stored_config(text) if from_store else read_config(config)
        spec = EnsembleSpec.from_config(cfg, n_samples, seed, batch_size or 8,
                                        list(assignments), config_text=text)
        options = {"length": 32.5 if length is None else length,
                   "load": 70e3 if load is None else load} if kind == "static" else {}
        runner = make_runner(kind, cfg, list(assignments), **options)
    summary = run_ensemble(runner, spec, output, workers=n_workers,
                           scheduler_address=scheduler, resume=resume, overwrite=overwrite,
                           retry_failed=retry_failed, repair=repair, force=force,
                           progress=not no_progress and not as_json)
    d = summary.to_dict()
    if as_json:
        echo_json(d)
        return
    click.echo(f"{d['store']}: {d['n_samples']} samples, {d['n_ok']} ok, {d['n_failed']} "
               f"failed, {d['n_not_run']} not run; computed {d['n_computed']} in "
               f"{d['wall_time_s']:.1f} s ({d['executor']})"
               + (f"; repaired {d['n_repaired']}" if d["n_repaired"] else ""))
    if d["n_failed"]:
        click.echo("failed samples have run_status > 0 and a run_message; statistics skip them",
                   err=True)
