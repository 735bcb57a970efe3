"""`vtcd stats`: PDFs, entropy (eq. 20) and convergence of ensemble responses."""

from __future__ import annotations

import json
from pathlib import Path

import click

from vtcd.cli.common import overwrite_option
from vtcd.errors import VtcdError


def _parse_select(items) -> dict:
    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key or not raw:
            raise click.BadParameter(f"{item!r}: write DIM=VALUE, e.g. wheelset=1",
                                     param_hint="--select")
        for cast in (int, float):
            try:
                out[key] = cast(raw)
                break
            except ValueError:
                continue
        else:
            out[key] = raw
    return out


def _labels(stores, labels) -> list[str]:
    if labels and len(labels) != len(stores):
        raise click.BadParameter(f"give one --label per store ({len(stores)}), got {len(labels)}",
                                 param_hint="--label")
    if labels:
        return list(labels)
    stems = [Path(s).name.removesuffix(".zarr").removesuffix(".nc") for s in stores]
    return stems if len(set(stems)) == len(stems) else [str(s) for s in stores]


def _fraction(ctx, param, value):
    if not 0.0 < value <= 1.0:  # also refuses NaN
        raise click.BadParameter(f"{value!r}: give a fraction in (0, 1], e.g. 0.01")
    return value


@click.command("stats")
@click.argument("stores", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--var", "variables", multiple=True, required=True,
              help="Response variable (repeat for several).")
@click.option("--select", "selects", multiple=True, metavar="DIM=VALUE",
              help="Select along a dimension first, e.g. --select wheelset=1 --select side=left.")
@click.option("--label", "labels", multiple=True, help="Legend label per store (default: name).")
@click.option("--estimator", type=click.Choice(["resubstitution", "integral"]),
              default="resubstitution", show_default=True, help="Entropy estimator (eq. 20).")
@click.option("--bandwidth", default="scott", show_default=True,
              help="KDE bandwidth rule (scott, silverman) or a kernel std in the variable's unit.")
@click.option("--rtol", type=float, default=0.01, show_default=True, callback=_fraction,
              help="Convergence: running mean entropy within rtol * |final value| from then on.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Write a PNG in the style of the paper's Figures 6-7.")
@overwrite_option
def group(stores, variables, selects, labels, estimator, bandwidth, rtol, as_json, plot_path,
          overwrite):
    """Mean PDF, entropy and convergence of VARIABLE over the samples of each STORE.

    STORE is a Zarr store or a netCDF file with a `sample` dimension; several stores are
    overlaid (e.g. uniform / normal / log-normal pad stiffness). Samples whose run_status is
    not 0 are excluded, and the summary says so. Entropies are in nats for the values in the
    stored unit (a differential entropy shifts by ln c when the unit changes by c), so the
    relative convergence test --rtol depends on that unit too.
    """
    from vtcd.config import check_output
    from vtcd.stats import open_store, response_statistics, summarize

    if plot_path:
        check_output(plot_path, (".png",), overwrite, "figure")
    select = _parse_select(selects)
    bw = _bandwidth(bandwidth)
    names = _labels(stores, labels)
    results: dict[str, dict] = {v: {} for v in variables}
    summary: dict[str, dict] = {v: {} for v in variables}
    for store, label in zip(stores, names):
        ds = open_store(store, verify=True)
        for var in variables:
            res = response_statistics(ds, var, select=select, estimator=estimator, bandwidth=bw,
                                      rtol=rtol)
            results[var][label] = res
            summary[var][label] = summarize(res) | {"store": str(store)}
            if res.attrs["exclusion_note"]:
                click.echo(f"note: {label}, {var}: {res.attrs['exclusion_note']}", err=True)
    if plot_path:
        from vtcd.plotting.stats import plot_statistics

        plot_statistics(results, plot_path)
    if as_json:
        click.echo(json.dumps(summary, indent=2))
    else:
        _print_table(summary, rtol)
    if plot_path:
        click.echo(f"wrote {plot_path}", err=True)


def _bandwidth(text: str):
    if text in ("scott", "silverman"):
        return text
    try:
        return float(text)
    except ValueError:
        raise VtcdError(f"--bandwidth {text!r}: use scott, silverman or a positive number in the "
                        "variable's unit") from None


def _print_table(summary: dict, rtol: float) -> None:
    for var, by_label in summary.items():
        first = next(iter(by_label.values()))
        sel = f" [{first['selection']}]" if first["selection"] else ""
        click.echo(f"{var}{sel} (entropy in nats for values in {first['units']}, "
                   f"{first['estimator']} estimator)")
        click.echo(f"  {'store':20s} {'samples':>7s} {'excl.':>5s} {'mean H':>10s} {'std H':>9s} "
                   f"{'mean CV':>9s} {'conv. n':>7s}")
        for label, s in by_label.items():
            conv = s["convergence_n_samples"]
            flag = "" if conv < s["n_samples"] else "*"
            click.echo(f"  {label:20s} {s['n_samples']:7d} {s['n_excluded']:5d} "
                       f"{s['mean_entropy_nat']:10.5f} {s['std_entropy_nat']:9.5f} "
                       f"{s['mean_cv']:9.4g} {conv:6d}{flag:1s}")
    click.echo(f"conv. n: samples after which the running mean entropy stays within "
               f"{100 * rtol:g} % of its final value (* = not before the last sample)")
