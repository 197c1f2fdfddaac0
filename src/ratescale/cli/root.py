"""The ``ratescale`` application itself, before its commands: the Typer app, its help and
``--version``.

:mod:`ratescale.cli.main` registers every command on it (each command module's
``register(app)``) and runs it; :mod:`ratescale.cli.demo` runs the other commands through it.
Both import this module, which imports neither.
"""

from __future__ import annotations

import typer

from ratescale._version import __version__
from ratescale.cli.usage import UsageGroup

app = typer.Typer(
    name="ratescale",
    help=(
        "Rate-dependent size effect on the tensile strength of quasibrittle structures: "
        "simulate specimens with a discrete mesoscale model, run campaigns, calibrate the "
        "rate-dependent finite weakest-link model and predict strength distributions."
    ),
    cls=UsageGroup,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Click's plain help, for every command and group (they inherit it): typer's rich help
    # panel shows a value type after every option, so flags read `--json <bool>`, while the
    # plain formatter leaves flags bare. Usage errors are then plain text too.
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"ratescale {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """ratescale command line."""
