"""The ``ratescale`` console script.

The application (:data:`ratescale.cli.root.app`) gets its commands here: each sub-command
lives in its own module of this package and registers itself through ``register(app)``; heavy
imports happen inside the commands so that ``--help`` is fast.
User errors (:class:`ratescale.errors.RatescaleError`) become one line on stderr and exit 2,
and so does a file the system refuses (an :class:`OSError`: an output path that is a directory,
under a regular file, read-only, a full disk), named with the system's reason; usage errors (missing, unknown or malformed arguments) print typer's usage line and error
line, or the help, on stderr and exit 2.
"""

from __future__ import annotations

import sys

import typer

from ratescale.cli.root import app
from ratescale.errors import ConvergenceError, RatescaleError


def _register_all() -> None:
    # One module per command group; each owns its own file so that they evolve independently.
    from ratescale.cli import campaign, demo, fit, holdout, mesh, predict, simulate

    for module in (predict, mesh, simulate, campaign, fit, holdout, demo):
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
