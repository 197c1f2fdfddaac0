"""CLI: ``ratescale fit``, ``ratescale report`` and ``ratescale export-fe``.

::

    ratescale fit DATA [--out model.json] [--no-ml] [--bootstrap 20] [--skip-incomplete]
                       [--parameters auto|mean|ml] [--no-widen]

DATA is a campaign store (a directory) or a CSV table of measured strengths (a file, format in
``docs/calibration.md``).
    ratescale report STORE [--model model.json] --out DIR
    ratescale export-fe --model model.json --element-size 1mm --rates 1,1e4,1e5 --out table.csv

Parsing and file writing only; the numbers come from :mod:`ratescale.stats.calibrate`,
:mod:`ratescale.stats.fe_export` and :mod:`ratescale.report.html`.
"""

from __future__ import annotations

import json
import pathlib
from typing import Optional

import typer


def _report_paths(out: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    stem = out.with_suffix("")
    return (stem.with_name(stem.name + "_fit_report.md"),
            stem.with_name(stem.name + "_fit_report.json"))


def read_data(data_path: str):
    """(StrengthTable, fit-record key) of a campaign store directory or a CSV table file."""
    from ratescale.errors import InputError

    path = pathlib.Path(data_path)
    if path.is_dir():
        from ratescale.campaign.store import open_store
        from ratescale.stats.calibrate import table_from_store

        return table_from_store(open_store(path)), "store"
    if path.is_file():
        from ratescale.stats.strength_csv import read_strength_csv

        return read_strength_csv(path), "table"
    raise InputError(f"{data_path!r} does not exist: give a campaign store (directory) or a "
                     "CSV table of measured strengths (file)")


def run_fit(data_path: str, out: str = "model.json", maximum_likelihood: bool = True,
            bootstrap: int = 20, skip_incomplete: bool = False, min_realizations: int = 5,
            seed: int = 0, parameters: str = "auto", widen: bool = True):
    """Fit the model on a store or a strength table, write the model file and the fit report.

    Files: ``out`` (``ratescale-model/1`` with a ``fit`` record and, with the ML fit, an
    ``uncertainty`` record), ``<stem>_fit_report.md`` and ``<stem>_fit_report.json`` beside
    it. ``parameters``: "mean" (the paper's mean-curve fit), "ml" (maximum likelihood) or
    "auto" (ml where specimens are censored, mean otherwise) for the model's parameters; the
    report holds both. Returns (result, model path, report paths).
    """
    import numpy as np

    from ratescale.errors import InputError
    from ratescale.stats.calibrate import FitOptions, fit_table

    if parameters not in ("auto", "mean", "ml"):
        raise InputError(f"--parameters {parameters!r}: allowed auto, mean, ml")
    table, kind = read_data(data_path)
    opts = FitOptions(min_realizations=min_realizations, skip_incomplete=skip_incomplete,
                      maximum_likelihood=maximum_likelihood, bootstrap=bootstrap, widen=widen)
    result = fit_table(table, opts, rng=np.random.default_rng(seed))
    out_path = pathlib.Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    doc = result.model_dict(parameters)
    doc["fit"][kind] = str(pathlib.Path(data_path).resolve())
    tmp = out_path.with_name(out_path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    tmp.replace(out_path)
    md, js = _report_paths(out_path)
    md.write_text(result.report_markdown(), encoding="utf-8")
    js.write_text(json.dumps(doc["fit"], indent=2) + "\n", encoding="utf-8")
    return result, out_path, md, js


def register(app: typer.Typer) -> None:
    """Add ``fit``, ``report`` and ``export-fe``."""

    @app.command("fit")
    def fit_cmd(
        data: str = typer.Argument(
            ..., help="Campaign store directory, or a CSV table of measured strengths: one row "
                      "per specimen, columns size, rate, strength (units in the header, e.g. "
                      "size_mm, strength_MPa), optional censored, series, length, thickness."),
        out: str = typer.Option("model.json", "--out", "-o", help="Model file to write."),
        no_ml: bool = typer.Option(False, "--no-ml",
                                   help="Skip the maximum-likelihood fit over all specimens "
                                        "(then the model has no uncertainty record)."),
        bootstrap: int = typer.Option(20, "--bootstrap", min=0,
                                      help="Bootstrap resamples for the ML and prediction "
                                           "intervals; 0: from the observed information."),
        skip_incomplete: bool = typer.Option(
            False, "--skip-incomplete",
            help="Drop (size, rate) cells with too few specimens instead of stopping."),
        min_realizations: int = typer.Option(5, "--min-realizations", min=2,
                                             help="Fewest specimens per (size, rate) cell."),
        seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap."),
        parameters: str = typer.Option(
            "auto", "--parameters",
            help="Model parameters from the paper's mean-curve fit (mean), from the "
                 "maximum-likelihood fit (ml), or auto: ml where specimens are censored."),
        no_widen: bool = typer.Option(
            False, "--no-widen",
            help="Hold the parameters the data do not determine at their fixed values in the "
                 "uncertainty draws (narrower intervals that ignore what the data cannot say)."),
    ) -> None:
        """Calibrate the rate-dependent weakest-link model on simulated or measured strengths."""
        result, out_path, md, js = run_fit(data, out, not no_ml, bootstrap, skip_incomplete,
                                           min_realizations, seed, parameters, not no_widen)
        typer.echo(result.report_markdown())
        typer.echo(f"model: {out_path}\nfit report: {md} and {js}")

    @app.command("report")
    def report_cmd(
        store: str = typer.Argument(..., help="Campaign store directory."),
        out: str = typer.Option(..., "--out", "-o", help="Output directory (created)."),
        model: Optional[str] = typer.Option(
            None, "--model", help="Calibrated model file; default: fit the store's means now."),
    ) -> None:
        """Figures of the paper (Figures 5-10 analogues, rate effect, localisation) + index.html."""
        from ratescale.campaign.store import open_store
        from ratescale.report.html import write_report

        doc = None
        if model is not None:
            from ratescale.stats.model_file import load_document

            doc = load_document(model)
        index = write_report(open_store(store), doc, out)
        typer.echo(f"report: {index}")

    @app.command("validation")
    def validation_cmd(
        store: str = typer.Argument("validation/paper/store",
                                    help="Campaign store of the paper's grid."),
        document: str = typer.Option("docs/validation.md", "--document",
                                     help="Markdown document to write."),
        figures: str = typer.Option("docs/validation", "--figures",
                                    help="Directory of the document's PNG figures."),
        data: Optional[str] = typer.Option(
            None, "--data", help="Directory of the reference data files (cells.csv, "
                                 "mean_curves.csv, model.json, fit report, claims.json, "
                                 "manifest.json); default: the store's parent."),
    ) -> None:
        """The paper's claims measured on a campaign store: document, figures, reference data.

        Reads the store only (no simulation): calibrates the model with the paper's mean-curve
        fit (the shipped model) and by maximum likelihood (claim 8's fitted std curves), draws
        the figures, gives every claim its numbers, 95 % intervals and a verdict,
        and names the cells that are missing or have fewer than 30 realizations.
        """
        import time

        from ratescale.report.validation import write_validation

        start = time.perf_counter()
        out = write_validation(
            store, document, figures, data,
            progress=lambda m: typer.echo(f"[{time.perf_counter() - start:5.1f} s] {m}",
                                          err=True))
        state = out.completeness
        if state["missing"] or state["thin"]:
            bar = min(30, state["expected"])
            typer.echo(f"partial store: {len(state['missing'])} cells missing, "
                       f"{len(state['thin'])} with fewer than {bar} realizations", err=True)
        for c in out.claims:
            typer.echo(f"claim {c.number:2d}: {c.verdict}")
        typer.echo(f"document: {out.document}\nfigures: {figures}\ndata: "
                   f"{out.data[0].parent if out.data else data}")

    @app.command("export-fe")
    def export_fe_cmd(
        model: str = typer.Option(..., "--model", help="Calibrated model file."),
        element_size: str = typer.Option(..., "--element-size",
                                         help="Element size, e.g. 1mm (area = size^2)."),
        rates: str = typer.Option(..., "--rates", help="Strain rates, e.g. 1,1e4,1e5 (1/s)."),
        out: str = typer.Option(..., "--out", "-o", help="CSV file to write."),
        points: int = typer.Option(121, "--points", min=3, help="Stress points per rate."),
    ) -> None:
        """Element strength cdf per strain rate for a stochastic FE model, as CSV."""
        from ratescale.errors import InputError
        from ratescale.stats.fe_export import fe_table
        from ratescale.stats.model_file import load_document, model_from_dict
        from ratescale.units import parse_rate_list, parse_size

        doc = load_document(model)
        rate_list = parse_rate_list(rates)
        if not rate_list:
            raise InputError(f"--rates {rates!r} names no rate; give e.g. 1,1e4,1e5")
        table = fe_table(model_from_dict(doc, source=model), parse_size(element_size),
                         rate_list, points=points, model_doc=doc, source=model)
        path = pathlib.Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(table.to_csv(), encoding="utf-8")
        for row in table.per_rate:
            typer.echo(f"rate {row['rate_per_s']:g}/s: mean {row['mean_pa'] / 1e6:.4g} MPa, "
                       f"std {row['std_pa'] / 1e6:.3g} MPa, n {row['n']:.4g}, "
                       f"n_b {row['n_b']:.4g}")
        typer.echo(f"table: {path}")
