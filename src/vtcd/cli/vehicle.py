"""`vtcd vehicle ...`: suspension modes and linear critical speed of a vehicle set."""

from __future__ import annotations

import click

from vtcd.cli.common import echo_json, json_option, set_option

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
    """The 35-DOF vehicle: suspension modes and hunting stability."""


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


@group.command()
@_config
@set_option
@click.option("--conicity", type=float, default=None,
              help="Equivalent conicity (default 0.15, S1002 on CHN60 1:40).")
@click.option("--f11", type=float, default=None, help="Kalker longitudinal coefficient (N).")
@click.option("--f22", type=float, default=None, help="Kalker lateral coefficient (N).")
@click.option("--v-max", type=float, default=250.0, show_default=True,
              help="Highest speed scanned (m/s).")
@json_option
def stability(config, assignments, conicity, f11, f22, v_max, as_json):
    """Linear critical (hunting) speed on rigid straight track.

    Eigenvalues of the linearised lateral system vs speed, with linear Kalker creep under the
    static wheel load and a constant equivalent conicity.
    """
    from vtcd.vehicle import build_vehicle
    from vtcd.vehicle.stability import critical_speed

    veh = build_vehicle(load_vehicle_params(config, assignments))
    res = critical_speed(veh, conicity, f11, f22,
                         v_max=v_max)
    if as_json:
        echo_json(res.as_dict())
        return
    if res.critical_speed == float("inf"):
        click.echo(f"stable up to {v_max:g} m/s ({v_max * 3.6:.0f} km/h)")
    else:
        click.echo(f"critical speed {res.critical_speed:.1f} m/s "
                   f"({res.critical_speed * 3.6:.0f} km/h), hunting at {res.frequency_hz:.2f} Hz")
    click.echo(f"conicity {res.conicity:g}, f11 {res.f11:.3g} N, f22 {res.f22:.3g} N")
