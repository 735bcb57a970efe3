"""`vtcd run`: one coupled vehicle-track simulation from a configuration file."""

from __future__ import annotations

from pathlib import Path

import click

from vtcd.cli.common import (
    DATASET_SUFFIXES,
    config_argument,
    dataset_output,
    overwrite_option,
    set_option,
    write_dataset,
)


@click.command("run")
@config_argument
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("vtcd-run.nc"),
              show_default=True, help="Result: netCDF (.nc) or Zarr (.zarr).")
@set_option
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Write the standard figures into this folder.")
@overwrite_option
@click.option("--quiet", is_flag=True, help="No progress bar and no summary table.")
@click.option("--export-measured", "measured_csv", type=click.Path(path_type=Path), default=None,
              help="Also write the under-wheel channels as a measured CSV (vtcd estimate).")
def group(config, output, assignments, plot_dir, overwrite, quiet, measured_csv):
    """Run the coupled simulation (default: the paper's case, 300 km/h over 500 m of slab
    track with TB/T 3352 irregularities and rail-pad stiffness normal with CV 0.2)."""
    from vtcd.config import check_output
    from vtcd.pipeline import build
    from vtcd.plotting.runs import STANDARD_FIGURES

    dataset_output(output, overwrite, DATASET_SUFFIXES)
    if measured_csv is not None:
        check_output(measured_csv, (".csv",), overwrite, "measured CSV")
    if plot_dir is not None:
        for name in STANDARD_FIGURES:
            check_output(plot_dir / name, (".png",), overwrite, "figure")
    built = build(config, list(assignments))
    ds = built.run(progress=not quiet)
    write_dataset(ds, output)
    from vtcd.coupled.results import raise_if_diverged

    raise_if_diverged(ds, str(output))
    if measured_csv is not None:
        from vtcd.estimation.measured import export_measured

        click.echo(f"measured channels: {export_measured(ds, measured_csv)}")
    if not quiet:
        from rich.console import Console

        from vtcd.indices import summary_rich_table, summary_table

        Console().print(summary_rich_table(summary_table(ds), title=f"vtcd run: {output}"))
    s = built.simulation.settings
    click.echo(f"simulated {s.run_in + s.length:g} m at {s.speed * 3.6:.0f} km/h in "
               f"{ds.attrs['wall_time_s']:.1f} s; wrote {output}")
    if plot_dir is not None:
        from vtcd.plotting.runs import standard_figures

        for p in standard_figures(ds, plot_dir):
            click.echo(f"figure {p}")
