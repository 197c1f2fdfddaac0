"""The ``ratescale`` console script.

Each sub-command lives in its own module of this package and registers itself through
``register(app)``; heavy imports happen inside the commands so that ``--help`` is fast.
User errors (:class:`ratescale.errors.RatescaleError`) become one line on stderr and exit 2.
"""

from __future__ import annotations

import sys

import typer

from ratescale import __version__
from ratescale.errors import RatescaleError

app = typer.Typer(
    name="ratescale",
    help=(
        "Rate-dependent size effect on the tensile strength of quasibrittle structures: "
        "simulate specimens with a discrete mesoscale model, run campaigns, calibrate the "
        "rate-dependent finite weakest-link model and predict strength distributions."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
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
        app(args=argv, standalone_mode=False)
    except RatescaleError as err:
        typer.echo(f"ratescale: error: {err}", err=True)
        return 2
    except typer.Exit as ex:
        return ex.exit_code
    except typer.Abort:
        typer.echo("ratescale: aborted", err=True)
        return 130
    except Exception as err:  # click usage errors arrive here in non-standalone mode
        import click

        if isinstance(err, click.ClickException):
            err.show()
            return err.exit_code
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
