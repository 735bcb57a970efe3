"""`vtcd track`: static response, receptance and natural modes of the slab track."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
from rich.console import Console
from rich.table import Table

from vtcd.cli.common import (
    config_argument,
    dataset_output,
    echo_json,
    json_option,
    overwrite_option,
    plot_option,
    plot_path,
    set_option,
    write_dataset,
)
from vtcd.config import as_config
from vtcd.config.toml_text import dumps
from vtcd.errors import ModelError
from vtcd.track import SIDES, SlabTrack, TrackMesh, n_slabs_for_length
from vtcd.track import analyses as an

RAILS = {"left": (0,), "right": (1,), "both": (0, 1)}

length_option = click.option("--length", type=float, default=65.0, show_default=True,
                             help="Modelled track length (m), rounded up to whole slabs.")
mesh_option = click.option("--rail-elements-per-bay", type=int, default=2, show_default=True,
                           help="Rail beam elements between two pads.")


def build_track(config, assignments, length, epb) -> tuple[SlabTrack, str]:
    """The slab track of a configuration's [track] section, and that section as TOML (stored
    in the result's attributes)."""
    if not 0 < length <= 10_000:
        raise ModelError(f"--length = {length:g} m; give a positive length up to 10000 m")
    cfg = as_config(config, list(assignments))
    _warn_unused(as_config(config), assignments)
    params = cfg.track_parameters()
    track = SlabTrack(params, n_slabs_for_length(params, length),
                     TrackMesh(rail_elements_per_bay=epb))
    return track, dumps({"track": cfg.track.table()})


def _warn_unused(base, assignments) -> None:
    """Warn about ``--set`` items that change the configuration but not its [track] section,
    which is all that the track analyses read."""
    import warnings

    for item in assignments:
        changed = base.with_assignments([item])
        if changed.track == base.track and changed != base:
            warnings.warn(f"--set {item}: the track analyses read only the [track] section, "
                          "so this item has no effect here", stacklevel=2)


def default_position(track: SlabTrack, at: float | None) -> float:
    """The pad station nearest the middle of the model when no position is given."""
    if at is not None:
        return at
    pads = track.layout.pad_x
    return float(pads[np.argmin(abs(pads - track.layout.length / 2))])


@click.group("track")
def group():
    """Slab-track analyses: static response, rail receptance, natural modes."""


@group.command("static")
@config_argument
@click.option("--load", "load", type=float, default=70e3, show_default=True,
              help="Vertical wheel load per loaded rail (N, downward).")
@click.option("--at", "at", type=float, default=None,
              help="Load position x (m) along the model [default: pad nearest the middle].")
@click.option("--rail", type=click.Choice(list(RAILS)), default="left", show_default=True,
              help="Loaded rail; 'both' applies a wheel pair.")
@length_option
@mesh_option
@set_option
@json_option
@click.option("-o", "--output", type=click.Path(path_type=Path),
              default=Path("track-static.nc"), show_default=True, help="netCDF result.")
@plot_option("track-static.png")
@overwrite_option
def static(config, load, at, rail, length, rail_elements_per_bay, assignments, as_json, output,
           plot, overwrite):
    """Static response of the track to a vertical wheel load (or a wheel pair)."""
    dataset_output(output, overwrite)
    png = plot_path(plot, output, overwrite)
    if not np.isfinite(load):
        raise ModelError(f"--load = {load:g} N; give a finite wheel load, e.g. 70e3")
    track, config_text = build_track(config, assignments, length, rail_elements_per_bay)
    x = default_position(track, at)
    ds = an.static_response(track, [an.WheelLoad(x, s, load) for s in RAILS[rail]])
    ds.attrs["config"] = config_text
    write_dataset(ds, output)
    if png:
        from vtcd.plotting.track import plot_static

        plot_static(ds, png)
    summary = {**an.static_summary(ds), "at": x, "rail": rail, "output": str(output)}
    if png:
        summary["plot"] = str(png)
    if as_json:
        echo_json(summary)
        return
    table = Table("quantity", "value", "unit", title=f"static load {load:g} N at x = {x:g} m "
                  f"({rail} rail), {track.params.name}")
    for key in ("rail_displacement_z", "slab_displacement_z", "pad_force_z_max",
                "support_reaction_z", "applied_load_z"):
        table.add_row(key, f"{summary[key]:.6g}", summary["units"][key])
    Console().print(table)
    click.echo(f"wrote {output}" + (f" and {png}" if png else ""))


@group.command("receptance")
@config_argument
@click.option("--at", "at", type=float, default=None,
              help="Position x (m) [default: pad nearest the middle].")
@click.option("--rail", type=click.Choice(["left", "right"]), default="left", show_default=True)
@click.option("--fmin", type=float, default=10.0, show_default=True, help="Hz")
@click.option("--fmax", type=float, default=3000.0, show_default=True, help="Hz")
@click.option("--n", "n_freq", type=int, default=200, show_default=True,
              help="Number of log-spaced frequencies.")
@click.option("--direction", type=click.Choice(["z", "y"]), default="z", show_default=True)
@click.option("--mass", type=click.Choice(["consistent", "lumped"]), default="consistent",
              show_default=True)
@length_option
@mesh_option
@set_option
@json_option
@click.option("-o", "--output", type=click.Path(path_type=Path),
              default=Path("track-receptance.nc"), show_default=True)
@plot_option("track-receptance.png")
@overwrite_option
def receptance(config, at, rail, fmin, fmax, n_freq, direction, mass, length,
               rail_elements_per_bay, assignments, as_json, output, plot, overwrite):
    """Rail point receptance (m/N) over frequency."""
    dataset_output(output, overwrite)
    png = plot_path(plot, output, overwrite)
    track, config_text = build_track(config, assignments, length, rail_elements_per_bay)
    x = default_position(track, at)
    ds = an.receptance(track, x, SIDES.index(rail), an.frequency_grid(fmin, fmax, n_freq),
                       mass=mass, direction=direction)
    ds.attrs["config"] = config_text
    write_dataset(ds, output)
    if png:
        from vtcd.plotting.track import plot_receptance

        plot_receptance(ds, png)
    f, mag = ds["frequency"].values, ds["magnitude"].values
    if as_json:
        echo_json({"frequency_hz": f.tolist(), "magnitude": mag.tolist(),
                   "phase": ds["phase"].values.tolist(), "at": x, "rail": rail,
                   "units": {"frequency_hz": "Hz", "magnitude": "m/N", "phase": "rad"},
                   "output": str(output)})
        return
    i = int(np.argmax(mag))
    click.echo(f"receptance at x = {x:g} m ({rail} rail, {direction}): static-end "
               f"{mag[0]:.3e} m/N at {f[0]:g} Hz, peak {mag[i]:.3e} m/N at {f[i]:.1f} Hz")
    click.echo(f"wrote {output}" + (f" and {png}" if png else ""))


@group.command("modes")
@config_argument
@click.option("--n", "n_modes", type=int, default=20, show_default=True)
@click.option("--fmin", type=float, default=0.0, show_default=True,
              help="Find the modes nearest above this frequency (Hz).")
@click.option("--mass", type=click.Choice(["consistent", "lumped"]), default="consistent",
              show_default=True)
@click.option("--length", type=float, default=13.0, show_default=True,
              help="Length of the track section (m), rounded up to whole slabs.")
@mesh_option
@set_option
@json_option
@click.option("-o", "--output", type=click.Path(path_type=Path),
              default=Path("track-modes.nc"), show_default=True)
@plot_option("track-modes.png")
@overwrite_option
def modes(config, n_modes, fmin, mass, length, rail_elements_per_bay, assignments, as_json,
          output, plot, overwrite):
    """Natural frequencies and rail mode shapes of a track section."""
    dataset_output(output, overwrite)
    png = plot_path(plot, output, overwrite)
    track, config_text = build_track(config, assignments, length, rail_elements_per_bay)
    ds = an.natural_modes(track, n_modes, mass=mass, fmin=fmin)
    ds.attrs["config"] = config_text
    write_dataset(ds, output)
    if png:
        from vtcd.plotting.track import plot_modes

        plot_modes(ds, png)
    freqs = ds["frequency_hz"].values
    if as_json:
        echo_json({"frequency_hz": freqs.tolist(), "n_dof": track.n_dof,
                   "output": str(output)})
        return
    click.echo(f"{len(freqs)} modes of a {track.layout.length:g} m section "
               f"({track.n_dof} DOF): " + ", ".join(f"{v:.1f}" for v in freqs) + " Hz")
    click.echo(f"wrote {output}" + (f" and {png}" if png else ""))
