"""Options and helpers shared by the command groups."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import click

from vtcd.config.files import check_output, write_atomic

set_option = click.option(
    "--set", "assignments", multiple=True, metavar="KEY=VALUE",
    help="Override a value, e.g. --set pad.stiffness_z=3e7 (repeatable).")
json_option = click.option("--json", "as_json", is_flag=True, help="Print JSON to stdout.")
overwrite_option = click.option("--overwrite", is_flag=True,
                                help="Replace existing output files.")
config_argument = click.argument("config", required=False,
                                 type=click.Path(dir_okay=False, path_type=Path))

DATASET_SUFFIXES = (".nc", ".zarr")


def plot_option(default_name: str):
    return click.option(
        "--plot", "plot", is_flag=False, flag_value="__auto__", default=None, metavar="[PNG]",
        help=f"Write a figure (PNG); without a path, next to the result ({default_name}).")


def plot_path(plot: str | None, output: Path, overwrite: bool = False) -> Path | None:
    """The figure path of a ``--plot`` option, checked before computing."""
    if plot is None:
        return None
    png = output.with_suffix(".png") if plot == "__auto__" else Path(plot)
    return check_output(png, (".png",), overwrite, "figure")


def echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2))


def dataset_output(path: Path, overwrite: bool, suffixes=(".nc",)) -> Path:
    """Check a result path before computing (suffix, folder, no silent overwrite)."""
    return check_output(path, suffixes, overwrite, "output")


def write_dataset(ds, path: Path) -> Path:
    """Write a result as netCDF (``.nc``) or Zarr (``.zarr``), through a temporary file or
    folder renamed into place, so an interrupted write keeps any previous result."""
    path = Path(path)
    if path.suffix.lower() == ".zarr":
        return _write_zarr(ds, path)
    return write_atomic(path, lambda tmp: ds.to_netcdf(tmp))


def write_netcdf(ds, path: Path) -> Path:
    return write_dataset(ds, path)


def _write_zarr(ds, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.part")
    old = path.with_name(f".{path.name}.old")
    for p in (tmp, old):
        if p.exists():
            shutil.rmtree(p)
    ds.to_zarr(tmp, mode="w", consolidated=True)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    if old.exists():
        shutil.rmtree(old)
    return path
