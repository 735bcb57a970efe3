"""`vtcd vehicle ...`: suspension modes and linear critical speed of a vehicle set."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from vtcd.cli.common import echo_json, json_option, set_option
from vtcd.config.files import check_output

DEFAULT_SET = "seed-paper-vehicle"


def load_vehicle_params(config: str | None, assignments: tuple[str, ...] = ()):
    """A vehicle ParameterSet from a set name, a vehicle TOML, or a run config's [vehicle]."""
    from vtcd.config import RunConfig, vehicle_parameters

    if config is None or not str(config).endswith(".toml"):
        cfg = RunConfig.from_mapping({"vehicle": {"set": config or DEFAULT_SET}})
    else:
        cfg = RunConfig.load(config)
    return vehicle_parameters(cfg, [a if a.strip().startswith("vehicle.") else f"vehicle.{a}"
                                    for a in assignments])


_config = click.argument("config", required=False)


@click.group(name="vehicle")
def group():
    """The 35-DOF vehicle: suspension modes, linear hunting stability, hunting scan."""


@group.command()
@_config
@set_option
@json_option
def modes(config, assignments, as_json):
    """Natural frequencies and damping ratios of the car-body and bogie modes.

    CONFIG is a vehicle set name or TOML file, or a run config (default seed-paper-vehicle).
    Assumes rigid track with the wheelsets held fixed.
    """
    from vtcd.vehicle import build_vehicle
    from vtcd.vehicle.modes import modes as vehicle_modes

    ms = vehicle_modes(build_vehicle(load_vehicle_params(config, assignments)))
    if as_json:
        echo_json([m.as_dict() for m in ms])
        return
    click.echo("Modes on rigid track, wheelsets fixed")
    click.echo(f"{'mode':34s} {'f (Hz)':>8s} {'damping':>8s}")
    for m in ms:
        click.echo(f"{m.name:34s} {m.frequency_hz:8.3f} {m.damping_ratio:8.3f}")


def load_tables(config: str | None, vehicle):
    """The contact tables a run of CONFIG uses (its [contact] profiles and material, its
    track gauge; the defaults S1002 on CHN60 1:40 without a run config)."""
    from vtcd.config import RunConfig
    from vtcd.pipeline import _contact_tables

    cfg = RunConfig.load(config) if config and str(config).endswith(".toml") else RunConfig()
    return _contact_tables(cfg, vehicle, cfg.track_parameters())


def _numbers(text: str, what: str, per_unit: int = 1):
    """Positive numbers separated by commas, each divided by ``per_unit`` (1000 for mm to m:
    a division, so that 9 mm is 0.009 m exactly as written)."""
    try:
        vals = [float(v) / per_unit for v in text.split(",") if v.strip()]
    except ValueError:
        vals = []
    if not vals or min(vals) <= 0:
        unit = " in mm" if per_unit == 1000 else ""
        raise click.BadParameter(f"{text!r}; give positive numbers{unit} separated by commas",
                                 param_hint=what)
    return vals


@group.command()
@_config
@set_option
@click.option("--amplitude", type=float, default=3.0, show_default=True,
              help="Wheelset lateral amplitude (mm) at which the contact is linearised.")
@click.option("--conicity", type=float, default=None,
              help="Use a conical tread of this equivalent conicity without spin or "
                   "gravitational stiffness (textbook model) instead of the contact tables; "
                   "default: the tables' equivalent conicity at --amplitude (0.1635 at 3 mm "
                   "for S1002 on CHN60 1:40).")
@click.option("--f11", type=float, default=None,
              help="With --conicity: Kalker longitudinal coefficient per wheel (N); default "
                   "from the tables.")
@click.option("--f22", type=float, default=None,
              help="With --conicity: Kalker lateral coefficient per wheel (N); default from "
                   "the tables.")
@click.option("--dashpot", is_flag=True,
              help="Yaw dampers as pure dashpots (no series stiffness).")
@click.option("--by-amplitude", "by_amplitude", default=None, metavar="MM,MM,...",
              help="Critical speed at each of these amplitudes (mm), e.g. 0.5,1,2,3,4,5,6.")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="With --by-amplitude: write the critical speed against amplitude (PNG).")
@click.option("--v-max", type=float, default=250.0, show_default=True,
              help="Highest speed scanned (m/s).")
@json_option
def stability(config, assignments, amplitude, conicity, f11, f22, dashpot, by_amplitude, plot,
              v_max, as_json):
    """Linear critical (hunting) speed on rigid straight track.

    Eigenvalues of the linearised lateral system against speed. The contact (patch, Kalker's
    f11, f22, f23, f33, gravitational and spin stiffness, rolling-radius difference) is the
    coupled run's, from the same contact tables, linearised at the lateral amplitude; yaw
    dampers are Maxwell elements (dashpot in series with its stiffness).
    """
    from vtcd.vehicle import build_vehicle
    from vtcd.vehicle.stability import (conical_contact, critical_speed,
                                        critical_speed_by_amplitude, vehicle_contacts)

    if not 0 < amplitude <= 12.0:
        raise click.BadParameter(f"{amplitude:g} mm; give a lateral amplitude in (0, 12] mm "
                                 "(the contact tables' range)", param_hint="--amplitude")
    if plot is not None and by_amplitude is None:
        raise click.UsageError("--plot needs --by-amplitude")
    if plot is not None:
        check_output(plot, (".png",), True, "figure")
    veh = build_vehicle(load_vehicle_params(config, assignments))
    tables = load_tables(config, veh)
    if by_amplitude is not None:
        amplitudes = _numbers(by_amplitude, "--by-amplitude", 1000)
        rows = critical_speed_by_amplitude(veh, amplitudes, tables, maxwell=not dashpot,
                                           v_max=v_max)
        _print_rows(rows, as_json)
        if plot is not None:
            from vtcd.plotting.stability import critical_speed_figure

            critical_speed_figure(rows, plot)
        return
    contacts = vehicle_contacts(veh, tables, amplitude / 1000)
    if conicity is not None:
        c = contacts[0]
        contacts = conical_contact(conicity, f11 or c.f11, f22 or c.f22, c.rolling_radius,
                                   c.semi_span)
    elif f11 is not None or f22 is not None:
        raise click.UsageError("--f11/--f22 go with --conicity (the textbook conical model)")
    res = critical_speed(veh, contacts=contacts, maxwell=not dashpot, v_max=v_max)
    if as_json:
        echo_json(res.as_dict())
        return
    if res.critical_speed == float("inf"):
        click.echo(f"stable up to {v_max:g} m/s ({v_max * 3.6:.0f} km/h)")
    else:
        click.echo(f"critical speed {res.critical_speed:.1f} m/s "
                   f"({res.critical_speed * 3.6:.0f} km/h), hunting at {res.frequency_hz:.2f} Hz")
    c = res.contact
    click.echo(f"conicity {c.conicity:.4g}, gravitational + spin stiffness "
               f"{c.lateral_stiffness / 1e6:.3g} MN/m, f11 {c.f11:.4g} N, f22 {c.f22:.4g} N, "
               f"f23 {c.f23:.4g} N m, f33 {c.f33:.4g} N m^2; yaw dampers: {res.yaw_dampers}")


def _print_rows(rows, as_json):
    if as_json:
        echo_json([{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                    for k, v in r.items()} for r in rows])
        return
    click.echo(f"{'A (mm)':>7s} {'conicity':>9s} {'k_y (MN/m)':>11s} {'V_c (m/s)':>10s} "
               f"{'(km/h)':>7s} {'f (Hz)':>7s}")
    for r in rows:
        click.echo(f"{r['amplitude'] * 1e3:7.2f} {r['conicity']:9.4f} "
                   f"{r['lateral_stiffness'] / 1e6:11.3f} {r['critical_speed']:10.1f} "
                   f"{r['critical_speed'] * 3.6:7.0f} {r['frequency_hz']:7.2f}")


@group.command()
@_config
@set_option
@click.option("--speeds", default="60,80,100,120,140,160,180,200,220,240", show_default=True,
              metavar="M/S,M/S,...", help="Speeds of the scan (m/s, up to 300).")
@click.option("--offsets", default="0.5,6", show_default=True, metavar="SMALL,LARGE",
              help="Initial lateral offsets of the whole vehicle (mm): small and large.")
@click.option("--length", type=float, default=300.0, show_default=True,
              help="Distance run at each speed (m).")
@click.option("--output", "-o", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("hunting.nc"), show_default=True, help="Scan result (netCDF).")
@click.option("--plot", "plot", is_flag=False, flag_value="__auto__", default=None,
              metavar="[PNG]", help="Write the bifurcation figure (PNG; default next to "
                                    "the result).")
@click.option("--overwrite", is_flag=True, help="Replace existing output files.")
@json_option
def hunting(config, assignments, speeds, offsets, length, output, plot, overwrite, as_json):
    """Time-domain hunting scan with the coupled model on smooth straight track.

    At each speed the whole vehicle starts laterally offset (a small and a large offset as two
    samples); the limit-cycle amplitude and frequency of the wheelsets are recorded against
    speed. The small offset's onset is the loss of stability of centred running, the large
    offset's the lower end of the hunting branch (subcritical loop). A third sample continues
    the hunting motion downward in speed from the highest one (each speed starts from the
    vehicle's final lateral state at the speed above): its lowest hunting speed estimates the
    nonlinear critical speed. All are printed beside the linear critical speed of
    `vtcd vehicle stability`.
    """
    from vtcd.cli.common import plot_path
    from vtcd.config import RunConfig
    from vtcd.vehicle import build_vehicle
    from vtcd.vehicle.hunting import ScanSettings, hunting_figure, hunting_scan
    from vtcd.vehicle.stability import critical_speed, critical_speed_by_amplitude

    small_large = _numbers(offsets, "--offsets", 1000)
    if len(small_large) != 2:
        raise click.BadParameter(f"{offsets!r}; give two offsets in mm, e.g. 0.5,6",
                                 param_hint="--offsets")
    settings = ScanSettings(tuple(_numbers(speeds, "--speeds")), tuple(small_large), length)
    check_output(output, (".nc",), overwrite, "output")
    png = plot_path(plot, output, overwrite)
    cfg = RunConfig.load(config) if config and str(config).endswith(".toml") else RunConfig()
    veh = build_vehicle(load_vehicle_params(config, assignments))
    tables = load_tables(config, veh)
    linear = critical_speed(veh, tables, v_max=300.0).critical_speed
    by_amp = critical_speed_by_amplitude(veh, LINEAR_AMPLITUDES, tables, v_max=300.0)
    lowest = min(by_amp, key=lambda r: r["critical_speed"])

    def report(v, rows):
        if not as_json:
            click.echo(f"{v:7.1f} m/s  " + "  ".join(
                f"{name} {a * 1e3:6.2f} mm {'hunting' if h else 'decays ':7s}"
                for name, (a, _, h) in zip(("small", "large", "continued"), rows)))

    ds = hunting_scan(veh, cfg.track_parameters(), tables, settings, report)
    ds.attrs["linear_critical_speed_m_s"] = linear
    ds.attrs["linear_critical_speed_lowest_m_s"] = lowest["critical_speed"]
    ds.attrs["linear_critical_speed_lowest_amplitude_m"] = lowest["amplitude"]
    from vtcd.cli.common import write_netcdf

    write_netcdf(ds, output)
    if png is not None:
        hunting_figure(ds, png, linear, lowest["critical_speed"])
    summary = {"linear_critical_speed": _finite(linear),
               "linear_critical_speed_lowest": _finite(lowest["critical_speed"]),
               "linear_critical_speed_lowest_amplitude": lowest["amplitude"],
               "onset_small_offset": _finite(ds.attrs["onset_small_offset_m_s"]),
               "onset_large_offset": _finite(ds.attrs["onset_large_offset_m_s"]),
               "nonlinear_critical_speed": _finite(ds.attrs["nonlinear_critical_speed_m_s"]),
               "output": str(output), "plot": str(png) if png else None}
    if as_json:
        echo_json(summary)
        return
    click.echo(f"hunting onset: {_text(summary['onset_small_offset'])} (small offset), "
               f"{_text(summary['onset_large_offset'])} (large offset), continued branch "
               f"down to {_text(summary['nonlinear_critical_speed'])}; linear critical "
               f"speed {_text(summary['linear_critical_speed'])} at 3 mm, lowest "
               f"{_text(summary['linear_critical_speed_lowest'])} at "
               f"{lowest['amplitude'] * 1e3:g} mm")
    click.echo(f"wrote {output}" + (f" and {png}" if png else ""))


LINEAR_AMPLITUDES = (1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3)  # m, for the lowest linear V_c


def _finite(v):
    return float(v) if np.isfinite(v) else None


def _text(v):
    return "none in the scan" if v is None else f"{v:.1f} m/s ({v * 3.6:.0f} km/h)"
