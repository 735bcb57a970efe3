"""The `vtcd` command line: a thin layer over the public API.

Each command group lives in its own module ``vtcd.cli.<name>`` exposing ``group`` (a click
group or command); groups are imported only when used, so ``vtcd --help`` stays fast.
Input errors (:class:`vtcd.errors.VtcdError`) and file-system errors (``OSError``) are printed
as one line, ``--traceback`` shows their stack; any other exception is a bug and keeps its
traceback.
"""

from __future__ import annotations

import importlib
import sys
import warnings

import click

from vtcd import __version__
from vtcd.errors import VtcdError
from vtcd.errors import one_line as _one_line

# command name -> module that defines `group`
COMMANDS: dict[str, str] = {
    "params": "vtcd.cli.params",
    "track": "vtcd.cli.track",
    "demo": "vtcd.cli.demo",
    "run": "vtcd.cli.run",
    "ensemble": "vtcd.cli.ensemble",
    "vehicle": "vtcd.cli.vehicle",
    "contact": "vtcd.cli.contact",
    "fields": "vtcd.cli.fields",
    "stats": "vtcd.cli.stats",
    "irregularity": "vtcd.cli.irregularity",
    "plot": "vtcd.cli.plot",
    "study": "vtcd.cli.study",
    "estimate": "vtcd.cli.estimate",
}


class LazyGroup(click.Group):
    """Click group whose sub-commands are imported on first use."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        module = COMMANDS.get(name)
        if module is None:
            return None
        return importlib.import_module(module).group


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--traceback", is_flag=True, help="Show the full stack trace on errors.")
@click.version_option(__version__, prog_name="vtcd")
@click.pass_context
def cli(ctx, traceback):
    """Vehicle-slab-track coupled dynamics with spatially random track properties (SI units)."""
    ctx.ensure_object(dict)
    ctx.obj["traceback"] = traceback


def main(argv=None):
    """Entry point: run the CLI, turning expected errors into one-line messages."""
    args = list(sys.argv[1:] if argv is None else argv)
    show_trace = "--traceback" in args
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _main(args, show_trace)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    click.echo(f"warning: {_one_line(message)}", err=True)


def _main(args: list[str], show_trace: bool) -> int:
    try:
        cli.main(args=args, prog_name="vtcd", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("Aborted.", err=True)
        return 130
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except (VtcdError, OSError) as exc:  # user errors; anything else is a bug: its trace
        if show_trace:
            raise
        click.echo(f"error: {_one_line(exc)}", err=True)
        return 2
    return 0



