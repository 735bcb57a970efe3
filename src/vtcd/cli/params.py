"""`vtcd params`: list and show built-in parameter sets."""

from __future__ import annotations

import click
from rich.console import Console
from rich.table import Table

from vtcd.cli.common import echo_json, json_option, set_option
from vtcd.params import builtin_names, load_builtin, load_set


@click.group("params")
def group():
    """Built-in and user parameter sets (SI units, with sources)."""


@group.command("list")
@json_option
def list_(as_json):
    """List the built-in parameter sets."""
    rows = [(n, load_builtin(n).kind, load_builtin(n).description) for n in builtin_names()]
    if as_json:
        echo_json([{"name": n, "kind": k, "description": d} for n, k, d in rows])
        return
    table = Table("name", "kind", "description")
    for r in rows:
        table.add_row(*r)
    Console().print(table)


@group.command("show")
@click.argument("name")
@set_option
@json_option
def show(name, assignments, as_json):
    """Show a parameter set NAME (built-in name or TOML file), with --set overrides."""
    from vtcd.config import as_config

    kind = load_set(name).kind  # a track or a vehicle set; --set items apply to its section
    cfg = as_config({kind: {"set": str(name)}},
                    [a if a.strip().startswith(f"{kind}.") else f"{kind}.{a}" for a in assignments])
    pset = cfg.track_parameters() if kind == "track" else cfg.vehicle_parameters()
    if as_json:
        click.echo(pset.to_json())
        return
    table = Table("key", "value", "unit", "range", "source", title=f"{pset.name} ({pset.kind})")
    for key, value in pset.values.items():
        spec = pset.spec(key)
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        rng = "" if spec.choices else spec.range_text()
        table.add_row(key, shown, spec.unit, rng, pset.sources.get(key, ""))
    Console().print(table)
