"""CLI: ``ratescale fit``, ``ratescale report`` and ``ratescale export-fe``.

::

    ratescale fit DATA [--out model.json] [--structure chains|paper] [--skip-incomplete]
                       [--min-realizations 5]
    ratescale fit DATA --structure paper [--no-ml] [--bootstrap 20] [--seed 0]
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
    from ratescale.api import read_strengths

    return read_strengths(data_path)


def run_fit(data_path: str, out: str = "model.json", maximum_likelihood: bool = True,
            bootstrap: int = 20, skip_incomplete: bool = False, min_realizations: int = 5,
            seed: int = 0, parameters: str = "auto", widen: bool = True, progress=None,
            warn=None):
    """Fit the model on a store or a strength table, write the model file and the fit report.

    Files: ``out`` (``ratescale-model/1`` with a ``fit`` record and, with the ML fit, an
    ``uncertainty`` record), ``<stem>_fit_report.md`` and ``<stem>_fit_report.json`` beside
    it. ``parameters``: "mean" (the paper's mean-curve fit), "ml" (maximum likelihood) or
    "auto" (ml where specimens are censored, mean otherwise) for the model's parameters; the
    report holds both. ``progress(stage, done, total)``: see
    :func:`ratescale.stats.calibrate.fit_table`; ``warn(text)`` gets each rate or cell at
    which no specimen broke. More than ``ml_fit.MAX_ML_ROWS`` specimens with the ML fit:
    :class:`InputError` saying what to do. Returns (result, model path, report paths).
    """
    import numpy as np

    from ratescale.errors import InputError
    from ratescale.paths import check_output_file, write_text_atomic
    from ratescale.stats.calibrate import fit_table
    from ratescale.stats.fit_options import FitOptions
    from ratescale.stats.fitted_model import fit_records, model_from_fit
    from ratescale.stats.identifiability import censoring_warnings
    from ratescale.stats.ml_fit import MAX_ML_ROWS
    from ratescale.stats.model_file import save_model

    if parameters not in ("auto", "mean", "ml"):
        raise InputError(f"--parameters {parameters!r}: allowed auto, mean, ml")
    out_path = check_output_file(out, "--out")  # before the fit, which can take minutes
    md, js = _report_paths(out_path)
    for report in (md, js):
        check_output_file(report, "the fit report")
    table, kind = read_data(data_path)
    if maximum_likelihood and len(table) > MAX_ML_ROWS:
        raise InputError(
            f"{len(table)} specimens: the maximum-likelihood fit takes at most {MAX_ML_ROWS} "
            "(about a minute per million on one core); thin the data to fewer specimens per "
            "(size, rate) cell, or fit the mean curves only with --no-ml")
    opts = FitOptions(min_realizations=min_realizations, skip_incomplete=skip_incomplete,
                      maximum_likelihood=maximum_likelihood, bootstrap=bootstrap, widen=widen)
    result = fit_table(table, opts, rng=np.random.default_rng(seed), progress=progress)
    if warn is not None:
        for text in censoring_warnings(table, result.rate_fits):
            warn(text)
    model = model_from_fit(result, parameters)
    records = fit_records(result, parameters, **{kind: str(pathlib.Path(data_path).resolve())})
    save_model(model, out_path, **records)  # the one writer of model files (atomic)
    write_text_atomic(md, result.report_markdown())
    write_text_atomic(js, json.dumps(records["fit"], indent=2) + "\n")
    return result, out_path, md, js



def run_joint_fit(data_path: str, out: str = "model.json", min_realizations: int = 5,
                  skip_incomplete: bool = False, structure: str = "chains"):
    """``ratescale fit`` (default structure ``chains``): the joint calibration
    :func:`ratescale.stats.joint_fit.calibrate_joint` of every rate at once with its
    model-form error, written as a model file with a ``structure`` record, the ``fit`` record
    and the ``uncertainty`` record of its prediction intervals, and its report beside it.
    Returns (ChainsFit, model path, report paths). Cells with fewer than
    ``min_realizations`` specimens are left out where ``skip_incomplete``, else refused."""
    from ratescale.paths import check_output_file, write_text_atomic
    from ratescale.stats.joint_fit import calibrate_joint
    from ratescale.stats.model_file import save_model

    out_path = check_output_file(out, "--out")
    md, js = _report_paths(out_path)
    for report in (md, js):
        check_output_file(report, "the fit report")
    table, kind = read_data(data_path)
    result = calibrate_joint(table, structure, min_realizations,
                             provenance={kind: str(pathlib.Path(data_path).resolve())},
                             skip_incomplete=skip_incomplete)
    doc = result.model_dict()
    save_model(result.model(), out_path, fit=doc["fit"], uncertainty=doc["uncertainty"])
    text = result.report_markdown(out_path)
    write_text_atomic(md, text)
    write_text_atomic(js, json.dumps(doc["fit"], indent=2) + "\n")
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
        no_ml: Optional[bool] = typer.Option(
            None, "--no-ml", show_default=False,
            help="--structure paper: skip the maximum-likelihood fit over all specimens (then "
                 "the model has no uncertainty record)."),
        bootstrap: Optional[int] = typer.Option(
            None, "--bootstrap", min=0, show_default=False,
            help="--structure paper: bootstrap resamples for the ML and prediction intervals "
                 "(default 20); 0: from the observed information."),
        skip_incomplete: bool = typer.Option(
            False, "--skip-incomplete",
            help="Drop (size, rate) cells with too few specimens instead of stopping."),
        min_realizations: int = typer.Option(5, "--min-realizations", min=2,
                                             help="Fewest specimens per (size, rate) cell."),
        seed: Optional[int] = typer.Option(None, "--seed", show_default=False,
                                           help="--structure paper: seed of the bootstrap "
                                                "(default 0)."),
        parameters: Optional[str] = typer.Option(
            None, "--parameters", show_default=False,
            help="--structure paper: model parameters from the paper's mean-curve fit (mean), "
                 "from the maximum-likelihood fit (ml), or auto (default): ml where specimens "
                 "are censored."),
        no_widen: Optional[bool] = typer.Option(
            None, "--no-widen", show_default=False,
            help="--structure paper: hold the parameters the data do not determine at their "
                 "fixed values in the uncertainty draws (narrower intervals that ignore what "
                 "the data cannot say)."),
        structure: str = typer.Option(
            "chains", "--structure",
            help="Model structure: chains (default: the joint bundle-of-chains calibration of "
                 "every rate at once, with prediction intervals that include the model-form "
                 "error measured out of sample; chosen by the held-out comparison, "
                 "docs/decisions/calibration.md) or paper (the paper's model, Eqs. 1-8, "
                 "fitted rate by rate, with its RVE parameters)."),
    ) -> None:
        """Calibrate the rate-dependent weakest-link model on simulated or measured strengths.

        Default (--structure chains): one joint fit of every rate, its model-form error
        measured by refitting without the largest size, about 2 s for 3500 specimens in
        5 sizes x 10 rates on one core. --structure paper, with the ML fit and the default
        20 bootstrap resamples: about 13 s for 3500 specimens, 10 s per 10^5 specimens and a
        minute per 10^6 in 4 x 4 cells (progress on stderr past 2 s); tables above 2 000 000
        specimens are refused with its ML fit: thin them per (size, rate) cell, or use
        --no-ml. A table in which no specimen broke is refused.
        """
        import sys
        import time

        from ratescale.errors import InputError
        from ratescale.stats.holdout import CALIBRATIONS

        if structure not in CALIBRATIONS:
            raise InputError(f"--structure {structure!r}: allowed {', '.join(CALIBRATIONS)}")
        if structure != "paper":
            given = [name for name, v in (("--no-ml", no_ml), ("--bootstrap", bootstrap),
                                          ("--seed", seed), ("--parameters", parameters),
                                          ("--no-widen", no_widen)) if v is not None]
            if given:
                shown_value = f" {parameters}" if given[0] == "--parameters" else ""
                raise InputError(f"{given[0]}{shown_value} is for --structure paper (the "
                                 f"{structure} structure has its own intervals); give "
                                 "--structure paper to fit the paper's model")
            result, out_path, md, js = run_joint_fit(data, out, min_realizations,
                                                     skip_incomplete, structure)
            typer.echo(result.report_markdown(out_path))
            typer.echo(f"model: {out_path}\nfit report: {md} and {js}")
            return
        no_ml, no_widen = bool(no_ml), bool(no_widen)
        bootstrap = 20 if bootstrap is None else bootstrap
        seed = 0 if seed is None else seed
        parameters = "auto" if parameters is None else parameters
        start = time.perf_counter()
        shown = {"bar": None, "tasks": {}, "line": 0.0}

        def progress(stage: str, done: int, total: int) -> None:
            # Nothing for the first 2 s; then a transient bar on a terminal, else a line at
            # most every 10 s (a log file).
            now = time.perf_counter() - start
            if now < 2.0:
                return
            if not sys.stderr.isatty():
                if now - shown["line"] >= 10.0 or done == total:
                    shown["line"] = now
                    typer.echo(f"[{now:5.1f} s] {stage} {done}/{total}", err=True)
                return
            if shown["bar"] is None:
                from rich.console import Console
                from rich.progress import (BarColumn, MofNCompleteColumn, Progress,
                                           TextColumn, TimeElapsedColumn)

                shown["bar"] = Progress(TextColumn("{task.description}"), BarColumn(),
                                        MofNCompleteColumn(), TimeElapsedColumn(),
                                        console=Console(stderr=True), transient=True)
                shown["bar"].start()
            bar = shown["bar"]
            if stage not in shown["tasks"]:
                shown["tasks"][stage] = bar.add_task(stage, total=total)
            bar.update(shown["tasks"][stage], completed=done, total=total)

        try:
            result, out_path, md, js = run_fit(
                data, out, not no_ml, bootstrap, skip_incomplete, min_realizations, seed,
                parameters, not no_widen, progress=progress,
                warn=lambda text: typer.echo(f"warning: {text}", err=True))
        finally:
            if shown["bar"] is not None:
                shown["bar"].stop()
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
        from ratescale.paths import check_output_dir
        from ratescale.report.html import write_report

        check_output_dir(out)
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
        beyond: Optional[str] = typer.Option(
            "validation/beyond/store,validation/beyond/low_rate_store", "--beyond",
            help="Stores of sizes beyond the grid, comma-separated (compared with the model "
                 "calibrated on the grid in the out-of-sample section); each skipped where it "
                 "does not exist."),
    ) -> None:
        """The paper's claims measured on a campaign store: document, figures, reference data.

        Reads the store only (no simulation): calibrates the model with the paper's mean-curve
        fit (the shipped model) and by maximum likelihood (claim 8's fitted std curves), draws
        the figures, gives every claim its numbers, 95 % intervals and a verdict,
        and names the cells that are missing or have fewer than 30 realizations.
        """
        import time

        from ratescale.paths import check_output_dir, check_output_file
        from ratescale.study.validation import write_validation

        check_output_file(document, "--document")
        check_output_dir(figures, "--figures")
        if data is not None:
            check_output_dir(data, "--data")
        start = time.perf_counter()
        beyond_store = [path for path in (beyond or "").split(",")
                        if path and pathlib.Path(path).is_dir()]
        out = write_validation(
            store, document, figures, data,
            progress=lambda m: typer.echo(f"[{time.perf_counter() - start:5.1f} s] {m}",
                                          err=True), beyond=beyond_store)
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
        out: str = typer.Option(..., "--out", "-o",
                                help="CSV file to write (a missing directory is created); an "
                                     "existing file is refused unless --force."),
        points: int = typer.Option(121, "--points", min=3,
                                   help="Stress points per rate, at most 10000 (and at most "
                                        "1000000 rows in all)."),
        force: bool = typer.Option(False, "--force", help="Overwrite an existing --out file."),
    ) -> None:
        """Element strength cdf per strain rate for a stochastic FE model, as CSV.

        An element size or rate outside the sizes and rates the model was calibrated on, or an
        element below the static RVE size, gets a 'note:' line (and one in the CSV header)."""
        from ratescale.errors import InputError
        from ratescale.paths import check_output_file, write_text_atomic
        from ratescale.stats.fe_export import fe_table
        from ratescale.stats.model_file import load_document, model_from_dict
        from ratescale.units import parse_rate_list, parse_size

        size = parse_size(element_size)
        rate_list = parse_rate_list(rates)
        if not rate_list:
            raise InputError(f"--rates {rates!r} names no rate; give e.g. 1,1e4,1e5")
        path = check_output_file(out, "--out", force=force)  # before the work
        new_dir = not path.parent.exists()
        doc = load_document(model)
        table = fe_table(model_from_dict(doc, source=model), size, rate_list, points=points,
                         model_doc=doc, source=model)
        write_text_atomic(path, table.to_csv())
        for row in table.per_rate:
            what = (f"n {row['n']:.4g}, n_b {row['n_b']:.4g}" if "n" in row else
                    f"{row['chains']:.4g} chains of {row['links']:.4g} links (side "
                    f"{row['chain_side_m'] * 1e6:.4g} um)")
            typer.echo(f"rate {row['rate_per_s']:g}/s: mean {row['mean_pa'] / 1e6:.4g} MPa, "
                       f"std {row['std_pa'] / 1e6:.3g} MPa, {what}")
        for note in table.notes:
            typer.echo(f"note: {note}")
        typer.echo(f"table: {path}" + (f" (created the directory {str(path.parent)!r})"
                                       if new_dir else ""))
