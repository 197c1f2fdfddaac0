"""The ``ratescale`` console script.

Each sub-command lives in its own module of this package and registers itself through
``register(app)``; heavy imports happen inside the commands so that ``--help`` is fast.
User errors (:class:`ratescale.errors.RatescaleError`) become one line on stderr and exit 2,
and so does a file the system refuses (an :class:`OSError`: an output path that is a directory,
under a regular file, read-only, a full disk), named with the system's reason; usage errors (missing, unknown or malformed arguments) print typer's usage line and error
line, or the help, on stderr and exit 2.
"""

from __future__ import annotations

import sys

import typer

from ratescale import __version__
from ratescale.cli.usage import UsageGroup
from ratescale.errors import ConvergenceError, RatescaleError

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
        typer.echo(f"ratescale: error: {_one_line(str(err))}", err=True)
        return 2
    except OSError as err:
        typer.echo(f"ratescale: error: {os_error_text(err)}", err=True)
        return 2
    except ConvergenceError as err:  # the solver gave up: one line, the run's state in it
        typer.echo(f"ratescale: error: the simulation did not converge: {_one_line(str(err))}",
                   err=True)
        return 2
    except MemoryError:
        # The caps on grid points, table rows and element counts keep known inputs below this;
        # a case they miss still ends as one line.
        typer.echo("ratescale: error: out of memory: the request is too large for this machine",
                   err=True)
        return 2
    except SystemExit as done:  # how standalone mode ends every run, successful or not
        return done.code or 0
    return 0


def os_error_text(err: OSError) -> str:
    """``'PATH': REASON`` (and the second path of a rename) for an error the system raised."""
    reason = err.strerror or str(err) or type(err).__name__
    paths = [p for p in (err.filename, err.filename2) if p is not None]
    if not paths:
        return _one_line(reason)
    return _one_line(f"{' -> '.join(repr(str(p)) for p in paths)}: {reason}")


def _one_line(text: str) -> str:
    # A message quoting user input (a path, a TOML value) may hold a newline; the promise is
    # one line on stderr.
    return " ".join(text.split()) if "\n" in text or "\r" in text else text


if __name__ == "__main__":
    sys.exit(main())
