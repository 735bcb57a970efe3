"""`vtcd run`: one coupled vehicle-track simulation from a configuration file."""

from __future__ import annotations

import time
from pathlib import Path

import click

from vtcd.cli.common import config_argument, set_option, write_netcdf


@click.command("run")
@config_argument
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("vtcd-run.nc"),
              show_default=True, help="netCDF result.")
@set_option
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Write the standard figures into this folder.")
@click.option("--quiet", is_flag=True, help="No progress bar and no summary table.")
@click.option("--export-measured", "measured_csv", type=click.Path(path_type=Path), default=None,
              help="Also write the under-wheel channels as a measured CSV (vtcd estimate).")
def group(config, output, assignments, plot_dir, quiet, measured_csv):
    """Run the coupled simulation (default: the paper's case, 300 km/h over 500 m of slab
    track with TB/T 3352 irregularities and rail-pad stiffness normal with CV 0.2)."""
    from vtcd.ensemble.spec import draw_run_fields as draw_fields
    from vtcd.runconfig import build, config_text, finish, merged_config

    cfg = merged_config(config, list(assignments))
    prep = build(cfg)
    sim = prep.simulation
    fields = draw_fields(prep, [0])
    t0 = time.perf_counter()
    ds = sim.run(fields or None, n_samples=1, progress=not quiet)
    wall = time.perf_counter() - t0
    ds = finish(ds.isel(sample=0, drop=True), prep, config_text(cfg), wall)
    write_netcdf(ds, output)
    from vtcd.coupled.results import raise_if_diverged

    raise_if_diverged(ds, str(output))
    if measured_csv is not None:
        from vtcd.estimation.measured import export_measured

        click.echo(f"measured channels: {export_measured(ds, measured_csv)}")
    if not quiet:
        from rich.console import Console

        from vtcd.indices import summary_rich_table, summary_table

        Console().print(summary_rich_table(summary_table(ds), title=f"vtcd run: {output}"))
    click.echo(f"simulated {sim.settings.run_in + sim.settings.length:g} m at "
               f"{sim.settings.speed * 3.6:.0f} km/h in {wall:.1f} s; wrote {output}")
    if plot_dir is not None:
        from vtcd.plotting.runs import standard_figures

        for p in standard_figures(ds, plot_dir):
            click.echo(f"figure {p}")
