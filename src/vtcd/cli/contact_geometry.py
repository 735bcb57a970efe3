"""``vtcd contact geometry``: wheel–rail contact geometry table and equivalent conicity."""

from __future__ import annotations

import json

import click
import numpy as np

from vtcd.errors import VtcdError

CONICITY_AMPLITUDE = 0.003  # m


def parse_shift_range(text: str) -> np.ndarray:
    """``MIN:MAX:STEP`` (m) -> evenly spaced shifts from MIN to MAX inclusive."""
    parts = text.split(":")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise VtcdError(f"--shift {text!r} must be MIN:MAX:STEP in m, e.g. -0.01:0.01:0.0005")
    if not (step > 0 and hi > lo):
        raise VtcdError(f"--shift {text!r}: need STEP > 0 and MAX > MIN (in m)")
    count = (hi - lo) / step
    if abs(count - round(count)) > 1e-6 * max(1.0, count):
        raise VtcdError(f"--shift {text!r}: (MAX - MIN) must be a whole number of STEPs")
    if round(count) + 1 > 20001:
        raise VtcdError(f"--shift {text!r} gives {round(count) + 1} shifts; use at most 20001")
    return np.linspace(lo, hi, int(round(count)) + 1)


@click.command("geometry")
@click.option("--wheel", "wheel_spec", default="s1002", show_default=True,
              help="Wheel profile: a .prw / two-column text file (mm) or a built-in name.")
@click.option("--rail", "rail_spec", default="60e1", show_default=True,
              help="Rail profile: a .prr / two-column text file (mm) or 60e1, uic60, chn60.")
@click.option("--gauge", type=float, default=1.435, show_default=True, help="Track gauge (m).")
@click.option("--flange-back", type=float, default=1.360, show_default=True,
              help="Flange-back distance (m).")
@click.option("--radius", type=float, default=0.43, show_default=True,
              help="Nominal rolling radius at the wheel-profile origin (m).")
@click.option("--inclination", type=float, default=1 / 40, show_default=True,
              help="Inclination of a built-in rail (files are used as given).")
@click.option("--shift", "shift_text", default="-0.01:0.01:0.0005", show_default=True,
              help="Lateral shifts MIN:MAX:STEP (m), positive to the left.")
@click.option("--no-roll", is_flag=True, help="Keep the wheelset roll at zero (EN 15302 Delta r).")
@click.option("--json", "as_json", is_flag=True, help="Print the table as JSON (SI units).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write a PNG: profiles with contact points, Delta r and contact angles.")
@click.option("--overwrite", is_flag=True, help="Replace an existing figure.")
def geometry(wheel_spec, rail_spec, gauge, flange_back, radius, inclination, shift_text,
             no_roll, as_json, plot_path, overwrite):
    """Contact geometry of a wheelset on two rails against the lateral shift."""
    if plot_path:
        from vtcd.config import check_output

        check_output(plot_path, (".png",), overwrite, "figure")
    from vtcd.contact.geometry import WheelsetGeometry, contact_table
    from vtcd.contact.profiles import load_profile

    shifts = parse_shift_range(shift_text)
    wheel = load_profile(wheel_spec, "wheel")
    rail = load_profile(rail_spec, "rail", inclination=inclination)
    geo = WheelsetGeometry(gauge=gauge, flange_back=flange_back, nominal_radius=radius)
    table = contact_table(wheel, rail, shifts, geo, include_roll=not no_roll)
    result = table.to_dict(CONICITY_AMPLITUDE)
    result["equivalent_conicity_en15302"] = _en15302_conicity(table, wheel, rail, geo, shifts)
    if plot_path:
        from vtcd.plotting.geometry import plot_contact_geometry

        plot_contact_geometry(table, path=plot_path)
    if as_json:
        click.echo(json.dumps(result, indent=1))
    else:
        _print_table(table, result, plot_path)


def _en15302_conicity(table, wheel, rail, geo, shifts):
    """Conicity at 3 mm from Delta r without roll (the EN 15302 reference results' way)."""
    from vtcd.contact.geometry import contact_table

    if not table.include_roll:
        return table.to_dict(CONICITY_AMPLITUDE)["equivalent_conicity"]
    flat = contact_table(wheel, rail, shifts, geo, include_roll=False)
    return flat.to_dict(CONICITY_AMPLITUDE)["equivalent_conicity"]


def _print_table(table, result, plot_path) -> None:
    from rich.console import Console
    from rich.table import Table

    out = Table(title=f"{result['wheel']} on {result['rail']}: gauge {result['gauge'] * 1e3:g} "
                      f"mm, flange back {result['flange_back'] * 1e3:g} mm, r0 "
                      f"{result['nominal_radius'] * 1e3:g} mm", padding=(0, 1))
    for head in ("y mm", "Δr mm", "roll mrad", "δL deg", "δR deg", "rail yL mm", "rail yR mm",
                 "2-pt"):
        out.add_column(head, justify="right")
    dr = table.rolling_radius_difference
    for k, y in enumerate(table.lateral_shift):
        two = "".join(s for s, flag in zip("LR", table.has_secondary[:, k]) if flag) or "-"
        out.add_row(
            f"{y * 1e3:.2f}", f"{dr[k] * 1e3:.3f}", f"{table.roll[k] * 1e3:.3f}",
            f"{np.degrees(table.contact_angle[0, k]):.2f}",
            f"{np.degrees(table.contact_angle[1, k]):.2f}",
            f"{table.rail_contact_y[0, k] * 1e3:.2f}", f"{table.rail_contact_y[1, k] * 1e3:.2f}",
            two,
        )
    console = Console()
    console.print(out)
    for key, label in (("equivalent_conicity", "this table"),
                       ("equivalent_conicity_en15302", "Delta r without roll, EN 15302")):
        value = result[key]
        text = "n/a (table does not reach +-3 mm)" if value is None else f"{value:.4f}"
        console.print(f"equivalent conicity at 3 mm ({label}): {text}")
    if plot_path:
        console.print(f"plot written to {plot_path}")


group = geometry
