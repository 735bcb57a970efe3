"""`vtcd estimate`: the track's stiffness distribution from a measured record.

``vtcd estimate MEASURED CONFIG [options]`` estimates; ``vtcd estimate check`` runs the blind
checks on synthetic cases with hidden truths.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from vtcd.cli.common import overwrite_option, set_option
from vtcd.estimation.forward import TARGETS


class _DefaultCommandGroup(click.Group):
    """A group whose first argument, when not a sub-command, goes to the default command."""

    default = "file"

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("-h", "--help"):
            args = [self.default, *args]
        return super().parse_args(ctx, args)


@click.group("estimate", cls=_DefaultCommandGroup)
def group():
    """Estimate the rail-pad (or CAM) stiffness distribution from a measured record:

    vtcd estimate MEASURED.csv CONFIG.toml [--method map|paper|sbi] [--channel NAME ...]

    MEASURED is a CSV (x or time column, then channels such as rail_displacement_z_w1_left) or a
    `vtcd run` netCDF; CONFIG is the run configuration of the measurement (vehicle, speed, line,
    irregularity). The options of an estimate: `vtcd estimate file --help` (the word `file` may
    be left out). `vtcd estimate check` runs blind checks on synthetic cases."""


def _sigma(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise click.BadParameter(f"{text!r}: give a positive noise standard deviation in SI "
                                 "units (m or N), or VARIABLE=SIGMA", param_hint="--noise")
    return value


def _noise_values(noise):
    if not noise:
        return None
    out = {}
    for item in noise:
        if "=" in item:
            k, v = item.split("=", 1)
            out[k.strip()] = _sigma(v)
        else:
            out["*"] = _sigma(item)
    if "*" in out:
        if len(out) > 1:
            raise click.BadParameter("give either one SIGMA or VARIABLE=SIGMA entries",
                                     param_hint="--noise")
        return out["*"]
    return out


def _far_field_limit(ctx, param, value):
    if value is not None and not value > 0:
        raise click.BadParameter(f"{value} is not a positive fraction (e.g. 0.3, or inf for "
                                 "no check)")
    return value


@group.command("file")
@click.argument("measured", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("config", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--channel", "channels", multiple=True, metavar="NAME",
              help="Use only these channels (repeatable), e.g. rail_displacement_z_w1_left, "
                   "or a variable's name for all its channels, e.g. rail_displacement_z.")
@click.option("--method", default="map", show_default=True,
              type=click.Choice(["map", "paper", "sbi"]),
              help="map: per-pad Gauss-Newton map + hierarchical theta; paper: Section 3; "
                   "sbi: ABC over theta on a reusable bank of prior simulations.")
@click.option("--noise", multiple=True, metavar="SIGMA|VAR=SIGMA",
              help="Measurement noise standard deviation (SI); default: from the residual.")
@click.option("--target", default="pad.stiffness_z", show_default=True,
              type=click.Choice(TARGETS))
@click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
              help="Write the result as netCDF (.nc).")
@overwrite_option
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Write figures (map, PDF) into this folder.")
@click.option("--cache", "cache_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path(".vtcd-cache") / "estimate", show_default=True,
              help="Finished simulations are kept here; a restarted estimate reuses them.")
@click.option("--samples", "n_samples", type=int, default=None,
              help="paper: number V of generator samples (default 32).")
@click.option("--segments", type=int, default=None, help="paper: number A of time segments.")
@click.option("--generator-cv", type=float, default=None,
              help="paper: the generator's CV (default: the configuration's random table).")
@click.option("--simulations", "n_simulations", type=click.IntRange(min=40), default=None,
              help="sbi: bank simulations to use (default 256; kept in --cache and reused).")
@click.option("--rounds", type=click.IntRange(min=1), default=None,
              help="sbi: inference rounds; each further one simulates 128 members in the box "
                   "the last posterior occupies and infers again there (default 1).")
@click.option("--far-field-limit", type=float, default=None, callback=_far_field_limit,
              help="map: leave out the records whose far-field difference (the colour with no "
                   "pad in the window) exceeds this fraction of the attributed ones (default "
                   "0.3; inf: keep every record).")
@set_option
@click.option("--quiet", is_flag=True, help="No progress messages.")
def estimate_file(measured, config, channels, method, noise, target, output, overwrite, as_json,
                  plot_dir, cache_dir, n_samples, segments, generator_cv, n_simulations,
                  rounds, far_field_limit, assignments, quiet):
    """Estimate from MEASURED (CSV or `vtcd run` netCDF) with the run configuration CONFIG."""
    from vtcd.cli.common import write_dataset
    from vtcd.config import check_output
    from vtcd.estimation.api import estimate

    if output is not None:
        check_output(output, (".nc",), overwrite, "output")
    noise = _noise_values(noise)
    progress = None if (quiet or as_json) else (lambda msg: click.echo(msg, err=True))
    options = {}
    if method == "paper":
        options = {k: v for k, v in (("n_samples", n_samples), ("segments", segments),
                                     ("generator_cv", generator_cv)) if v is not None}
    for name, value in (("n_simulations", n_simulations), ("rounds", rounds)):
        if value is not None:
            if method != "sbi":
                raise click.BadParameter(f"applies to --method sbi, not {method}",
                                         param_hint="--" + name.replace("n_", ""))
            options[name] = value
    if far_field_limit is not None:
        if method != "map":
            raise click.BadParameter(f"applies to --method map, not {method}",
                                     param_hint="--far-field-limit")
        options["far_field_limit"] = far_field_limit
    res = estimate(measured, config, assignments=assignments, channels=list(channels) or None,
                   method=method, noise=noise, target=target,
                   cache_dir=cache_dir, progress=progress, **options)
    if output is not None:
        write_dataset(res.to_dataset(), output)
    if plot_dir is not None:
        from vtcd.estimation.plots import result_figures

        for p in result_figures(res, plot_dir):
            click.echo(f"figure {p}", err=True)
    if as_json:
        if not quiet:
            for line in res.values.get("diagnostics", []):
                click.echo(f"note: {line}", err=True)
        click.echo(json.dumps(res.as_dict(), indent=2))
    else:
        _summary(res, output)


def _summary(res, output):
    v = res.values
    lo, hi = v["mean_interval_90"]
    clo, chi = v["cv_interval_90"]
    probs = ", ".join(f"{k} {p:.2f}" for k, p in v["family_probabilities"].items())
    click.echo(f"method {v['method']}: {res.target} family {v['family']} ({probs})")
    click.echo(f"  mean {v['mean']:.5g} N/m  (90 %: {lo:.5g} .. {hi:.5g})")
    click.echo(f"  cv   {v['cv']:.4f}      (90 %: {clo:.4f} .. {chi:.4f})")
    if "mean_eq18_interval_90" in v:
        elo, ehi = v["mean_eq18_interval_90"]
        qlo, qhi = v["cv_eq18_interval_90"]
        click.echo(f"  eq.-18 parameters of the {v['family']} family: mean {v['mean_eq18']:.5g} "
                   f"N/m ({elo:.5g} .. {ehi:.5g}), cv {v['cv_eq18']:.4f} ({qlo:.4f} .. "
                   f"{qhi:.4f})")
    click.echo(f"  correlation length {v['correlation_length']:g} m")
    for line in v.get("diagnostics", []):
        click.echo(f"  {line}")
    click.echo(f"  {v['n_simulations']} simulations, {v['wall_time_s']:.1f} s"
               + (f"; wrote {output}" if output else ""))


@group.command("check")
@click.option("--cases", type=click.IntRange(min=1), default=3, show_default=True)
@click.option("--noise", type=click.FloatRange(min=0.0, max=1.0), default=0.02,
              show_default=True,
              help="Noise standard deviation as a fraction of each channel's standard deviation.")
@click.option("--length", type=float, default=60.0, show_default=True, help="Line length (m).")
@click.option("--variable", type=click.Choice(["rail_displacement_z", "wheel_rail_force_z"]),
              multiple=True, help="Measured variable(s) (default: both, one at a time).")
@click.option("--methods", default="map", show_default=True,
              help="Comma-separated methods to check (map, paper, sbi).")
@click.option("--seed", type=int, default=2026, show_default=True)
@click.option("--target", default="pad.stiffness_z", show_default=True,
              type=click.Choice(TARGETS),
              help="Track parameter whose distribution the truths draw and the methods estimate.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results/estimate-check"), show_default=True)
@click.option("--quiet", is_flag=True)
def check(cases, noise, length, variable, methods, seed, target, out_dir, quiet):
    """Blind checks: truths from a broad prior, measurements from a finer model (half the time
    step, a longer window) plus noise, every method on each case."""
    from vtcd.estimation.check import run_checks

    if not 0.0 <= noise <= 1.0:  # also refuses NaN
        raise click.BadParameter(f"{noise!r}: give a fraction in [0, 1]", param_hint="--noise")
    if not 0.0 < length < 1e5:
        raise click.BadParameter(f"{length!r}: give a line length in m, e.g. 60",
                                 param_hint="--length")

    progress = None if quiet else (lambda msg: click.echo(msg, err=True))
    table = run_checks(cases, noise, length, list(variable) or None,
                       [m.strip() for m in methods.split(",") if m.strip()], seed, out_dir,
                       progress=progress, target=target)
    click.echo(table)
