"""`vtcd demo`: the main job on the built-in defaults, writing results and figures."""

from __future__ import annotations

from pathlib import Path

import click

from vtcd.cli.common import overwrite_option, write_dataset
from vtcd.params import load_set
from vtcd.track import SlabTrack, n_slabs_for_length
from vtcd.track import analyses as an


@click.command("demo")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results/demo"), show_default=True, help="Output folder.")
@click.option("--length", type=float, default=500.0, show_default=True,
              help="Line length of the coupled run (m).")
@overwrite_option
def group(out: Path, length: float, overwrite: bool):
    """The paper's case on the built-in defaults (coupled run, 300 km/h, 500 m), then the
    static, receptance and modal analyses of the default slab track, with figures."""
    from vtcd.config import as_config, check_output

    as_config(None, [f"line.length={length}"])  # a bad length is refused before any output
    for name in output_names():
        check_output(out / name, (Path(name).suffix,), overwrite, "demo output")
    out.mkdir(parents=True, exist_ok=True)
    coupled_run(out, length)
    track_analyses(out)
    click.echo(f"results and figures in {out}/")


def output_names() -> list[str]:
    """The files the demo writes into its folder."""
    from vtcd.plotting.runs import STANDARD_FIGURES

    track = [f"track-{n}.{ext}" for n in ("static", "receptance-on-pad", "receptance-mid-span",
                                         "modes") for ext in ("nc", "png")]
    return ["run.nc", *STANDARD_FIGURES, *track]


def coupled_run(out: Path, length: float):
    from rich.console import Console

    from vtcd.indices import summary_rich_table, summary_table
    from vtcd.pipeline import build
    from vtcd.plotting.runs import standard_figures

    ds = build(None, [f"line.length={length}"]).run(progress=True)
    write_dataset(ds, out / "run.nc")
    Console().print(summary_rich_table(summary_table(ds), title="coupled run (paper's case)"))
    click.echo(f"coupled run: {length:g} m at 300 km/h in {ds.attrs['wall_time_s']:.1f} s -> "
               f"{out / 'run.nc'}")
    standard_figures(ds, out)


def track_analyses(out: Path):
    from vtcd.plotting.track import plot_modes, plot_receptance, plot_static

    params = load_set("seed-paper-slab-track")
    track = SlabTrack(params, n_slabs_for_length(params, 65.0))
    x = float(track.layout.pad_x[track.layout.n_pads // 2])
    wheel = 70e3  # about the static wheel load of the paper's vehicle (Table 1)
    static = an.static_response(track, [an.WheelLoad(x, 0, wheel), an.WheelLoad(x, 1, wheel)])
    write_dataset(static, out / "track-static.nc")
    plot_static(static, out / "track-static.png")
    s = an.static_summary(static)
    click.echo(f"static: {wheel / 1e3:.0f} kN per wheel at x = {x:.2f} m -> rail "
               f"{s['rail_displacement_z'] * 1e3:.3f} mm, slab {s['slab_displacement_z'] * 1e3:.3f}"
               f" mm, max pad force {s['pad_force_z_max'] / 1e3:.1f} kN, CAM reaction "
               f"{s['support_reaction_z'] / 1e3:.1f} kN")
    for name, xr_ in (("on-pad", x), ("mid-span", x + track.layout.spacing / 2)):
        rec = an.receptance(track, xr_, 0, an.frequency_grid(10.0, 3000.0, 150))
        write_dataset(rec, out / f"track-receptance-{name}.nc")
        plot_receptance(rec, out / f"track-receptance-{name}.png")
        f, mag = rec["frequency"].values, rec["magnitude"].values
        low, high = f < 500, f >= 500
        i, j = int(mag[low].argmax()), int(mag[high].argmax()) + int(low.sum())
        pp = (f"; pinned-pinned peak {mag[j]:.3e} m/N at {f[j]:.0f} Hz"
              if name == "mid-span" else "")
        click.echo(f"receptance {name}: {mag[0]:.3e} m/N at 10 Hz; track-on-CAM peak "
                   f"{mag[i]:.3e} m/N at {f[i]:.0f} Hz{pp}")
    section = SlabTrack(params, 2)
    modes = an.natural_modes(section, 12)
    write_dataset(modes, out / "track-modes.nc")
    plot_modes(modes, out / "track-modes.png")
    click.echo("modes of a 13 m section: " + ", ".join(
        f"{v:.1f}" for v in modes["frequency_hz"].values) + " Hz")
