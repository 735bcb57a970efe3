"""`compare-fastsim`: Kalker + Shen-Hedrick-Elkins creep forces against FASTSIM (paper Sec. 2.3)."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from vtcd.cli.common import echo_json, json_option, overwrite_option, plot_option, plot_path


@click.command("compare-fastsim")
@click.option("--normal-force", type=float, default=70e3, show_default=True,
              help="Wheel load on the contact (N).")
@click.option("--friction", type=float, default=0.3, show_default=True,
              help="Coefficient of friction (-).")
@click.option("--seed", type=int, default=1, show_default=True,
              help="Seed of the random part of the creepage history.")
@json_option
@plot_option("compare-fastsim.png")
@overwrite_option
def compare_fastsim(normal_force, friction, seed, as_json, plot, overwrite):
    """Compare the saturated Kalker (SHE) creep forces with FASTSIM on sweeps and a history."""
    from vtcd.studies.section23 import fastsim_comparison

    png = plot_path(plot, Path("compare-fastsim.png"), overwrite)
    result = fastsim_comparison(normal_force=normal_force, friction=friction, seed=seed)
    if png is not None:
        from vtcd.plotting.contact import plot_fastsim_comparison

        png = plot_fastsim_comparison(result, png)
    summary = {"inputs": result["inputs"], "patch": result["patch"], "rms": result["rms"]}
    if png:
        summary["plot"] = str(png)
    if as_json:
        echo_json(summary)
        return
    table = Table(title="RMS difference, Kalker + SHE minus FASTSIM")
    for col in ("case", "RMS (N)", "RMS / (mu N)"):
        table.add_column(col, justify="left" if col == "case" else "right")
    for case, v in result["rms"].items():
        table.add_row(case, f"{v['newton']:.1f}", f"{v['relative_to_muN']:.4f}")
    console = Console()
    console.print(f"contact ellipse a = {1e3 * result['patch']['a']:.2f} mm, "
                  f"b = {1e3 * result['patch']['b']:.2f} mm, "
                  f"p0 = {result['patch']['peak_pressure'] / 1e6:.0f} MPa")
    console.print(table)
    if png:
        console.print(f"plot: {png}")
