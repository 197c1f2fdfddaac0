"""The ``ratescale`` console script.

Each sub-command lives in its own module of this package and registers itself through
``register(app)``; heavy imports happen inside the commands so that ``--help`` is fast.
User errors (:class:`ratescale.errors.RatescaleError`) become one line on stderr and exit 2;
usage errors (missing, unknown or malformed arguments) print typer's usage line and error
line, or the help, on stderr and exit 2.
"""

from __future__ import annotations

import sys

import typer

from ratescale import __version__
from ratescale.cli.usage import UsageGroup
from ratescale.errors import RatescaleError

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


def _register_all() -> None:
    # One module per command group; each owns its own file so that they evolve independently.
    from ratescale.cli import campaign, demo, fit, mesh, predict, simulate

    for module in (predict, mesh, simulate, campaign, fit, demo):
        module.register(app)


_register_all()


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    try:
        # Standalone mode: typer prints its usage errors and help itself and exits 2. Their
        # classes are those of the click that typer vendors, not of the `click` package, so
        # code here that catches "click" exceptions misses them and they end in a traceback.
        app(args=argv, prog_name="ratescale")
    except RatescaleError as err:
        typer.echo(f"ratescale: error: {err}", err=True)
        return 2
    except SystemExit as done:  # how standalone mode ends every run, successful or not
        return done.code or 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
