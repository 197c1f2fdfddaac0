"""CLI: ``ratescale demo`` — the main job end to end, as ``make demo`` runs it.

It is a composition of the other commands (nothing here computes anything):

1. ``campaign run`` of a small campaign (default ``campaigns/demo.toml``), with progress;
2. ``campaign summary`` — the table of mean, std, CoV and confidence intervals;
3. ``fit`` — the rate-dependent weakest-link model calibrated on the campaign (the default,
   joint chains calibration, with its prediction intervals);
4. ``report`` — figures and ``index.html``;
5. ``predict`` — size-effect curves of the calibrated model from 50 µm to 10 mm.

Rerunning resumes the campaign: finished realizations are not simulated again.
"""

from __future__ import annotations

import pathlib
import time
from typing import Optional

import typer

from ratescale.cli import root

_RATES = "<rates of the model>"


def _model_rates(model: pathlib.Path) -> str:
    from ratescale.stats.model_file import load_document

    doc = load_document(model)
    # the paper's model: its table's rates; the chains structure: the fitted rates
    rates = (doc["rate_functions"]["rate"] if "rate_functions" in doc
             else doc["fit"]["data"]["rates_per_s"])
    return ",".join(f"{float(r):g}" for r in rates)


def register(app: typer.Typer) -> None:
    """Add ``demo`` to the application."""

    @app.command("demo")
    def demo(
        spec: pathlib.Path = typer.Option(pathlib.Path("campaigns/demo.toml"), "--spec",
                                          help="Campaign file to run."),
        out: pathlib.Path = typer.Option(pathlib.Path("demo-out"), "--out",
                                         help="Directory for the store, model and report."),
        workers: Optional[int] = typer.Option(None, "--workers", "-w",
                                              help="Worker processes (default: the cores "
                                                   "this process may use)."),
    ) -> None:
        """Run a small campaign, fit the model, write the report and predict curves."""
        from ratescale.errors import InputError

        if not spec.is_file():
            raise InputError(f"campaign file {str(spec)!r} not found; run the demo from the "
                             "repository root or pass --spec FILE")
        out.mkdir(parents=True, exist_ok=True)
        store, model, report = out / "store", out / "model.json", out / "report"
        steps = [
            # --new-store: a store left by an earlier version (other solver defaults, so another
            # spec digest) is set aside instead of stopping the demo; the same spec resumes.
            ("simulate the campaign", ["campaign", "run", str(spec), "--store", str(store),
                                       "--new-store"]
             + ([] if workers is None else ["--workers", str(workers)])),
            ("summary of nominal strength", ["campaign", "summary", str(store),
                                             "--csv", str(out / "summary.csv")]),
            ("calibrate the weakest-link model", ["fit", str(store), "--out", str(model)]),
            ("report", ["report", str(store), "--model", str(model), "--out", str(report)]),
            ("predict size-effect curves", ["predict", "--model", str(model),
                                            "--sizes", "50um:10mm:13", "--rates", _RATES,
                                            "--plot", str(out / "predicted_curves.png")]),
        ]
        start = time.perf_counter()
        for k, (title, args) in enumerate(steps, 1):
            if _RATES in args:  # predict at the rates the model was calibrated at
                args[args.index(_RATES)] = _model_rates(model)
            typer.secho(f"\n[{k}/{len(steps)}] {title}: ratescale {' '.join(args)}", bold=True)
            status = root.app(args=args, standalone_mode=False)
            if status:  # a step that ends with typer.Exit (e.g. an interrupted campaign)
                raise typer.Exit(status)
        typer.secho(f"\ndemo finished in {time.perf_counter() - start:.0f} s", bold=True)
        typer.echo(f"report: {(report / 'index.html').resolve()}")
        typer.echo(f"model:  {model.resolve()}")
