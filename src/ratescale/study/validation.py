"""``ratescale validation``: the paper's study, claim by claim, from a campaign store.

:func:`write_validation` reads a store (the shipped one: ``validation/paper/store``), and
without simulating anything

* calibrates the model on it (the paper's mean-curve fit, :func:`ratescale.stats.calibrate.
  fit_table`, which is the shipped model; then a maximum-likelihood point fit over every
  realization, whose std curves claim 8 shows beside the mean fit's predicted ones);
* draws the report's figures (:func:`ratescale.report.html.write_report`) and three more
  (:mod:`ratescale.study.figures`: the size-effect exponents against rate, the main-crack
  positions, Fig. 10 with the maximum-likelihood curves);
* measures every claim (:func:`ratescale.study.verdicts.measure_claims`), claims 5–8 also
  under the joint calibrations (:mod:`ratescale.stats.joint_fit`: the paper's nesting and the
  chains structure) and under the per-rate fit without the smallest size (a sensitivity fit);
* writes the reference data beside the store (:mod:`ratescale.study.data_files`:
  ``cells.csv``, ``mean_curves.csv``, ``model.json``, ``fit_report.md``/``.json``,
  ``claims.json`` and ``manifest.json`` with the checksums of all of them) and the Markdown
  document (:mod:`ratescale.study.document`: ``docs/validation.md``) that cites the numbers.

A partial store (a grid still running) is reported as it stands: the document names the cells
that are missing or thin (fewer than :data:`~ratescale.study.statistics.THIN` realizations) and
draws what the data allow.
"""

from __future__ import annotations

import pathlib
import shutil
import tempfile
import warnings
from dataclasses import dataclass

import numpy as np

from ratescale.study import figures, heldout
from ratescale.study.claims import FIG6_SIZE
from ratescale.study.data_files import (DATA_FILES, cell_rows, curve_measures,
                                        write_reference_data)
from ratescale.study.document import document_text, store_lacks
from ratescale.study.measures import crack_positions
from ratescale.study.statistics import completeness, grid_of
from ratescale.study.verdicts import measure_claims

#: What the report writes beside its figures that the study keeps beside the store.
REPORT_DATA = ("model.json", "fit_report.md", "fit_report.json")


@dataclass(frozen=True)
class ValidationOutput:
    """What :func:`write_validation` wrote and measured."""

    document: pathlib.Path
    figures: tuple
    data: tuple
    claims: tuple
    completeness: dict


def _failure(err: Exception) -> str:
    """``Type: message`` of an error, as one line (the message's whitespace folded)."""
    return f"{type(err).__name__}: {' '.join(str(err).split()) or type(err).__name__}"


def _fit(store):
    """The paper's mean-curve fit of the store's strengths (the shipped model), and a
    maximum-likelihood point fit over every realization (the project's default calibration,
    which uses the spread of the realizations as data) for claim 8's fitted std curves.

    Returns (mean fit or None, ML fit or None, why the mean fit could not run or None, the
    store's StrengthTable or None where it could not be read). The
    ML fit is a separate call, so that the shipped fit keeps its own notes and statements of
    what the data do not determine, and a failure of the ML stage costs only claim 8's extra
    curves. It is a point estimate: one bootstrap replicate and no widening, because only its
    std curves enter the report (0 replicates would switch to observed-information draws,
    which cost more; the 20 replicates of ``ratescale fit`` ~1.5 min more).
    """
    from ratescale.errors import InputError
    from ratescale.stats.calibrate import fit_table
    from ratescale.stats.fit_options import FitOptions
    from ratescale.stats.strength_table import table_from_store

    strengths = None
    try:
        strengths = table_from_store(store)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mean_fit = fit_table(strengths, FitOptions(maximum_likelihood=False,
                                                               skip_incomplete=True))
    except InputError as err:
        return None, None, str(err), strengths
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        # Degenerate data the fit does not refuse itself (e.g. every realization of a rate
        # equally strong: no spread to fit), reported in the document as a fit that could not
        # run rather than a traceback.
        return None, None, f"the mean-curve fit failed on these strengths ({_failure(err)})", \
            strengths
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ml_fit = fit_table(strengths, FitOptions(maximum_likelihood=True,
                                                             bootstrap=1, widen=False,
                                                             skip_incomplete=True))
    except Exception:  # noqa: BLE001 -- the report goes on without the extra curves
        ml_fit = None
    return mean_fit, ml_fit, None, strengths


#: The joint calibrations whose claims 5–8 stand beside the per-rate fit's
#: (``ratescale.stats.joint_fit.presets()`` names, labels).
JOINT_CALIBRATIONS = (("paper", "joint fit, the paper's nesting"),
                      ("chains", "joint fit, chains (the nesting reversed)"))


def _calibrations(strengths, mean_fit, say) -> list:
    """The calibrations of claims 5–8 (:class:`~ratescale.study.model_verdicts.Calibration`):
    first the per-rate mean-curve fit (the verdicts above), then the joint fits of
    :data:`JOINT_CALIBRATIONS` with the profile interval of l0s, and the per-rate fit again
    without the smallest size's cells (a sensitivity fit: the grips bias the smallest size).
    A calibration that cannot run on these strengths is left out."""
    from ratescale.errors import InputError
    from ratescale.stats.calibrate import fit_table
    from ratescale.stats.fit_options import FitOptions
    from ratescale.stats.joint_fit import joint_fit, presets, profile_l0s
    from ratescale.study.markdown import format_size
    from ratescale.study.model_verdicts import Calibration, joint_report

    if strengths is None or mean_fit is None:
        return []
    out = [Calibration("per-rate", "per-rate mean-curve fit (the paper's method; above)",
                       fit_report=mean_fit.report_dict(), model=mean_fit.model_dict())]
    failures = (InputError, ValueError, ArithmeticError, np.linalg.LinAlgError)
    for name, label in JOINT_CALIBRATIONS:
        say(f"joint calibration: {name}")
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                fit = joint_fit(strengths, presets()[name])
                profile = profile_l0s(fit)
        except failures as err:
            say(f"the joint fit {name!r} could not run ({_failure(err)})")
            continue
        out.append(Calibration(f"joint-{name}", label, fit_report=joint_report(fit),
                               joint=fit, profile=profile))
    sizes = np.unique(np.asarray(strengths.size_m, float))
    if sizes.size >= 3:
        smallest = float(sizes[0])
        keep = np.asarray(strengths.size_m, float) > smallest * (1 + 1e-9)
        say(f"sensitivity fit without {format_size(smallest)}")
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                fit = fit_table(strengths.subset(keep),
                                FitOptions(maximum_likelihood=False, skip_incomplete=True))
        except failures as err:
            say(f"the fit without {format_size(smallest)} could not run ({_failure(err)})")
        else:
            out.append(Calibration("per-rate-without-smallest",
                                   f"per-rate mean-curve fit without {format_size(smallest)}",
                                   fit_report=fit.report_dict(), model=fit.model_dict(),
                                   min_size=float(sizes[1])))
    return out


def _field(spec) -> tuple[float, float]:
    """The campaign's random field: (correlation length l_a [m], point CoV)."""
    from ratescale.meso.fields import FieldSpec

    field = FieldSpec.from_mapping(dict(spec.field))
    return float(field.correlation_length), float(field.cov)


def _report_figures(store, mean_fit, n_done: int, figures_dir: pathlib.Path,
                    data_dir: pathlib.Path, say) -> tuple[list[str], str | None]:
    """The report of the store with the mean fit, written to a temporary directory: its
    figures named in :data:`~ratescale.study.figures.REPORT_FIGURES` are copied to
    ``figures_dir``, its model and fit report (:data:`REPORT_DATA`) to ``data_dir``. Returns
    (the figures copied, why the report could not be drawn or None)."""
    from ratescale.report.html import write_report

    drawn, problem = [], None
    with tempfile.TemporaryDirectory() as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if n_done:
                try:
                    write_report(store, model=mean_fit, out_dir=tmp)
                except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
                    # Without a mean fit the report fits the store itself, and degenerate
                    # data can fail there too: the document goes on without its figures.
                    problem = _failure(err)
                    say(f"the report's figures could not be drawn ({problem})")
        for name in figures.REPORT_FIGURES:
            if (pathlib.Path(tmp) / name).is_file():
                shutil.copyfile(pathlib.Path(tmp) / name, figures_dir / name)
                drawn.append(name)
        for name in REPORT_DATA:
            if (pathlib.Path(tmp) / name).is_file():
                shutil.copyfile(pathlib.Path(tmp) / name, data_dir / name)
    return drawn, problem


def _out_of_sample(strengths, state, beyond, say, figures_dir, document):
    """The document's held-out section and the figures it drew (both empty for a grid with
    thin cells: with fewer than THIN realizations a cell's std is too uncertain to judge a
    prediction by)."""
    import os

    from ratescale.campaign.store import open_store
    from ratescale.stats.strength_table import table_from_store
    from ratescale.study.statistics import THIN

    if (strengths is None or state["missing"] or state["thin"]
            or int(np.min(state["count"])) < THIN):
        return [], []
    stores = [beyond] if isinstance(beyond, (str, os.PathLike)) else list(beyond or [])
    beyond_table, shown = None, []
    for path in stores:
        table = table_from_store(open_store(path))
        if not len(table):
            continue
        beyond_table = table if beyond_table is None else heldout.concatenate(beyond_table, table)
        shown.append((os.path.relpath(path), len(table)))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        study = heldout.heldout_study(strengths, beyond_table, say)

    def link(name):
        return f"![{name}]({os.path.relpath(figures_dir / name, document.parent)})"

    held_out = heldout.figure(study, figures_dir / heldout.FIGURE)
    if "beyond" in study:
        say("figure beyond the grid")
    beyond_drawn = heldout.beyond_figure(study, strengths, beyond_table,
                                         figures_dir / heldout.BEYOND_FIGURE)
    lines = heldout.section(study, shown, link(heldout.FIGURE) if held_out else None,
                            link(heldout.BEYOND_FIGURE) if beyond_drawn else None)
    drawn = [name for name, ok in ((heldout.FIGURE, held_out),
                                   (heldout.BEYOND_FIGURE, beyond_drawn)) if ok]
    return lines, drawn


def _refresh_tables(store) -> None:
    """Rewrite the store's ``table.csv`` and ``summary.csv`` from its records (a campaign
    stopped by a kill never wrote them), unless a campaign is writing the store right now."""
    from ratescale.errors import InputError

    try:
        store.lock()
    except (InputError, OSError):
        return
    try:
        if any(store.records_dir.glob("*.json")):
            store.write_tables()
    finally:
        store.unlock()


def write_validation(store_path, document="docs/validation.md", figures_dir="docs/validation",
                     data_dir=None, progress=None, beyond=None) -> ValidationOutput:
    """Measure the claims on the store and write the document, its figures and the data.

    Parameters
    ----------
    store_path : path
        A campaign store (``validation/paper/store``).
    document : path
        The Markdown file to write.
    figures_dir : path
        Where the PNGs go (linked from the document by a relative path).
    data_dir : path, optional
        Where the reference data files go; default the store's parent directory.
    progress : callable, optional
        ``progress(message)`` for each stage.
    beyond : path or list of paths, optional
        Stores of sizes beyond the grid's (``validation/beyond/store``,
        ``validation/beyond/low_rate_store``; their specimens pooled) for the out-of-sample
        section (:mod:`ratescale.study.heldout`), which runs when every cell of the grid holds
        :data:`~ratescale.study.statistics.THIN` realizations.
    """
    from ratescale.campaign.store import open_store

    say = progress or (lambda message: None)
    store = open_store(store_path)
    spec = store.spec
    document = pathlib.Path(document)
    figures_dir = pathlib.Path(figures_dir)
    data_dir = pathlib.Path(data_dir) if data_dir is not None else store.path.parent
    for directory in (document.parent, figures_dir, data_dir):
        directory.mkdir(parents=True, exist_ok=True)

    say("reading the store")
    _refresh_tables(store)
    table = store.table()
    n_done = int(np.sum(np.asarray(table["status"]).astype(str) == "done"))
    state = completeness(table, spec.sizes, spec.rates, spec.realizations)
    lacks = store_lacks(spec, state)
    for line in lacks:
        say(f"note: {line}")
    say("calibrating (mean-curve fit, then maximum likelihood)")
    mean_fit, ml_fit, fit_problem, strengths = _fit(store)
    grid = grid_of(table, spec.sizes, spec.rates)
    say("post-peak measures and mean curves of every cell")
    softening, mean_curves_csv = curve_measures(store, table, grid)

    say("figures")
    # Files of an earlier run that this one may not write again (no fit, no fields yet).
    for name in figures.STUDY_FIGURES:
        (figures_dir / name).unlink(missing_ok=True)
    for name in DATA_FILES:
        (data_dir / name).unlink(missing_ok=True)
    drawn, report_problem = _report_figures(store, mean_fit, n_done, figures_dir, data_dir, say)
    fit_report = mean_fit.report_dict() if mean_fit is not None else None
    model = mean_fit.model_dict() if mean_fit is not None else None
    # The shipped model and fit report are the mean-curve fit's; the ML fit only adds its std
    # curves to claim 8 (the "maximum_likelihood" entry the claims read) and a figure.
    if fit_report is not None and ml_fit is not None and ml_fit.ml is not None:
        fit_report["maximum_likelihood"] = ml_fit.report_dict()["maximum_likelihood"]
        figures.ml_std_figure(ml_fit, figures_dir / figures.ML_STD_FIGURE)
        drawn.append(figures.ML_STD_FIGURE)

    calibrations = _calibrations(strengths, mean_fit, say)
    correlation_length, field_cov = _field(spec)
    say("claims")
    measured = measure_claims(table, softening, fit_report, model, field_size=FIG6_SIZE,
                              sizes=spec.sizes, rates=spec.rates,
                              calibrations=calibrations[1:],
                              correlation_length=correlation_length, field_cov=field_cov)
    if figures.size_exponents_figure(measured, grid.rates, figures_dir / "size_exponents.png"):
        drawn.append("size_exponents.png")
    cracks = crack_positions(table, grid)
    if figures.crack_positions_figure(cracks, figures_dir / "crack_positions.png"):
        drawn.append("crack_positions.png")

    heldout_lines, heldout_drawn = _out_of_sample(strengths, state, beyond, say, figures_dir,
                                                  document)
    drawn += heldout_drawn

    say("reference data")
    rows = cell_rows(table, grid, softening)
    written, manifest = write_reference_data(store, table, grid, state, rows, mean_curves_csv,
                                             measured, data_dir)

    say("document")
    text = document_text(store, table, grid, state, measured, fit_problem, drawn, cracks,
                         rows[1], figures_dir, document, data_dir, manifest, lacks=lacks,
                         report_problem=report_problem, sections=heldout_lines,
                         calibrations=calibrations)
    document.write_text(text, encoding="utf-8")
    return ValidationOutput(document=document, figures=tuple(figures_dir / n for n in drawn),
                            data=tuple(data_dir / n for n in written + ["manifest.json"]),
                            claims=tuple(measured), completeness=state)
