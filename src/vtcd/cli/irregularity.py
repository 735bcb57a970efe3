"""`vtcd irregularity`: synthesise track irregularities from a spectrum, or check a measured
profile file."""

from __future__ import annotations

from pathlib import Path

import click

from vtcd.cli.common import echo_json, json_option, overwrite_option, plot_option, plot_path


def _summary(irr, spec=None, lmin=None, lmax=None) -> dict:
    from vtcd.irregularity import COMPONENTS

    out = {"n_points": irr.n, "x0": irr.x0, "dx": irr.dx, "length": irr.length,
           "units": "m",
           "rms": irr.rms(),
           "max_abs": {c: float(abs(irr.component(c)).max()) for c in COMPONENTS}}
    if spec is not None:
        out["rms_target"] = {c: spec.rms(c, lmin, lmax) for c in COMPONENTS}
    return out


def _print_table(title: str, summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    from vtcd.irregularity import COMPONENTS

    cols = ["irregularity", "RMS (mm)"]
    if "rms_target" in summary:
        cols.append("target RMS (mm)")
    cols.append("max |value| (mm)")
    table = Table(*cols, title=title)
    for c in COMPONENTS:
        row = [c, f"{1e3 * summary['rms'][c]:.4f}"]
        if "rms_target" in summary:
            row.append(f"{1e3 * summary['rms_target'][c]:.4f}")
        row.append(f"{1e3 * summary['max_abs'][c]:.4f}")
        table.add_row(*row)
    Console().print(table)


@click.group("irregularity")
def group():
    """Track irregularities: synthesis from a spectrum (TB/T 3352-2014, German) and measured
    profile files (SI units; z positive down, y positive to the right)."""


@group.command("synth")
@click.option("--spectrum", type=click.Choice(["tbt3352", "german-low", "german-high"]),
              default="tbt3352", show_default=True, help="Target spectrum.")
@click.option("--length", type=float, default=1000.0, show_default=True, help="Line length (m).")
@click.option("--dx", type=float, default=0.1, show_default=True, help="Grid spacing (m).")
@click.option("--wavelength-min", type=float, default=1.0, show_default=True,
              help="Shortest wavelength (m).")
@click.option("--wavelength-max", type=float, default=120.0, show_default=True,
              help="Longest wavelength (m).")
@click.option("--seed", type=int, default=1, show_default=True,
              help="Random seed (same seed, same profile).")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("irregularity.csv"), show_default=True, help="CSV file (m).")
@plot_option("irregularity.png")
@json_option
@overwrite_option
def synth(spectrum, length, dx, wavelength_min, wavelength_max, seed, output, plot, as_json,
          overwrite):
    """Synthesise vertical, alignment, cross-level and gauge irregularities and write a CSV."""
    from vtcd.config import check_output, write_atomic
    from vtcd.irregularity import get_spectrum, synthesize

    check_output(output, (".csv",), overwrite)
    png = plot_path(plot, output, overwrite)
    spec = get_spectrum(spectrum)
    irr = synthesize(spec, length, dx, wavelength_min, wavelength_max, seed)
    write_atomic(output, irr.to_csv)
    if png:
        from vtcd.plotting.irregularity import plot_irregularity

        plot_irregularity(irr, png, spectrum=spec)
    summary = {"spectrum": spec.name, "seed": seed, "wavelength_min": wavelength_min,
               "wavelength_max": wavelength_max,
               **_summary(irr, spec, wavelength_min, wavelength_max), "output": str(output)}
    if png:
        summary["plot"] = str(png)
    if as_json:
        echo_json(summary)
        return
    _print_table(f"{spec.title}, seed {seed}, {wavelength_min:g}-{wavelength_max:g} m, "
                 f"{irr.length:g} m", summary)
    click.echo(f"wrote {output}" + (f" and {png}" if png else ""))


@group.command("check")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--units", type=click.Choice(["m", "mm"]), default=None,
              help="Units of the irregularity values if the file has no '# units:' line.")
@click.option("--dx", type=float, default=None,
              help="Resample to this spacing (m) [default: the file's (median) spacing].")
@click.option("--spectrum", type=click.Choice(["tbt3352", "german-low", "german-high"]),
              default=None, help="Overlay this spectrum on the PSD plot and report its RMS.")
@click.option("--wavelength-min", type=float, default=1.0, show_default=True,
              help="Band for the target RMS and plot (m).")
@click.option("--wavelength-max", type=float, default=120.0, show_default=True)
@plot_option("<file>.png")
@json_option
@overwrite_option
def check(file, units, dx, spectrum, wavelength_min, wavelength_max, plot, as_json, overwrite):
    """Validate a measured irregularity CSV and summarise it (RMS, spacing)."""
    from vtcd.irregularity import get_spectrum, read_csv

    png = plot_path(plot, file, overwrite)
    irr = read_csv(file, units=units, dx=dx)
    spec = get_spectrum(spectrum) if spectrum else None
    if png:
        from vtcd.plotting.irregularity import plot_irregularity

        plot_irregularity(irr, png, spectrum=spec, wavelength_min=wavelength_min,
                          wavelength_max=wavelength_max)
    summary = {"file": str(file), "units_in_file": irr.attrs["units_in_file"],
               "resampled": irr.attrs["resampled"],
               **_summary(irr, spec, wavelength_min, wavelength_max)}
    if png:
        summary["plot"] = str(png)
    if as_json:
        echo_json(summary)
        return
    _print_table(f"{file} ({irr.n} points, dx {irr.dx:g} m"
                 + (", resampled" if irr.attrs["resampled"] else "") + ")", summary)
    if png:
        click.echo(f"wrote {png}")
