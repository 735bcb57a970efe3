"""`vtcd plot`: time histories (and Welch PSDs) of variables of a result file."""

from __future__ import annotations

from pathlib import Path

import click

from vtcd.errors import VtcdError


def _parse_select(items) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip() or not raw.strip():
            raise VtcdError(f"--select {item!r}: write DIM=VALUE, e.g. --select wheelset=1")
        out[key.strip()] = raw.strip()
    return out


def _default_output(result: Path, psd: bool) -> Path:
    return result.with_name(result.stem + ("_psd" if psd else "") + ".png")


@click.command("plot")
@click.argument("result", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("variables", nargs=-1, required=True)
@click.option("--psd", is_flag=True, help="Add the Welch PSD of each variable (log-log).")
@click.option("--select", "selects", multiple=True, metavar="DIM=VALUE",
              help="Select along a dimension by coordinate value (or index where the "
                   "dimension has no coordinate), e.g. --select side=left (repeatable).")
@click.option("--nperseg", type=click.IntRange(min=8), default=None,
              help="Welch segment length in samples (default: a quarter of the record, at most "
                   "1024).")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="PNG to write (default: next to RESULT, RESULT.png or RESULT_psd.png).")
@click.option("--overwrite", is_flag=True, help="Replace an existing figure.")
def group(result, variables, psd, selects, nperseg, output, overwrite):
    """Plot VARIABLE(s) of the netCDF file RESULT against time, one panel per variable.

    All non-time dimensions are drawn as separate lines labelled from their coordinates;
    axis labels use each variable's long_name and units attributes.
    """
    import xarray as xr

    from vtcd.plotting.results import plot_results

    if not result.is_file():
        raise VtcdError(f"file not found: {result}")
    from vtcd.config import check_output

    select = _parse_select(selects)
    out = check_output(output or _default_output(result, psd), (".png",), overwrite, "figure")
    try:
        ds = xr.open_dataset(result)
    except Exception as exc:  # netCDF4 / h5 errors are not all OSError
        raise VtcdError(f"cannot read {result} as netCDF: {exc}") from None
    with ds:
        plot_results(ds, list(variables), out, psd=psd, select=select, nperseg=nperseg)
    click.echo(f"wrote {out}", err=True)
