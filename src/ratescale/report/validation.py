"""``ratescale validation``: the paper's study, claim by claim, from a campaign store.

:func:`write_validation` reads a store (the shipped one: ``validation/paper/store``), and
without simulating anything

* calibrates the model on it (the paper's mean-curve fit, :func:`ratescale.stats.calibrate.
  fit_table`, which is the shipped model; then a maximum-likelihood point fit over every
  realization, whose std curves claim 8 shows beside the mean fit's predicted ones);
* draws the report's figures (:func:`ratescale.report.html.write_report`) and three more (the
  size-effect exponents against rate, the main-crack positions, Fig. 10 with the
  maximum-likelihood curves);
* measures every claim (:func:`ratescale.report.claims.measure_claims`);
* writes the reference data beside the store (``cells.csv``, ``mean_curves.csv``, ``model.json``,
  ``fit_report.md``/``.json``, ``claims.json`` and ``manifest.json`` with the checksums of all
  of them) and the Markdown document (``docs/validation.md``) that cites the numbers.

A partial store (a grid still running) is reported as it stands: the document names the cells
that are missing or thin (fewer than :data:`~ratescale.report.claims.THIN` realizations) and
draws what the data allow.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import pathlib
import re
import shutil
import tempfile
import warnings
from dataclasses import dataclass

import numpy as np

from ratescale.report import claims as cl
from ratescale.report import figures

#: The report's figures that the document shows, in its order.
REPORT_FIGURES = ("fig5_stress_strain.png", "fig6_damage_maps.png", "fig6_damage_final.png",
                  "localisation.png", "fig7_mean_size_effect.png", "fig8_rve_size.png",
                  "fig9_rve_statistics.png", "fig10_std_size_effect.png", "rate_effect.png")
#: Claim 8's second figure: the std curves of the maximum-likelihood fit.
ML_STD_FIGURE = "fig10_std_ml_fit.png"
#: Files written beside the store, covered by the manifest's checksums.
DATA_FILES = ("cells.csv", "mean_curves.csv", "model.json", "fit_report.md", "fit_report.json",
              "claims.json")
#: The size whose damage maps the paper shows (Fig. 6).
FIG6_SIZE = 400e-6
#: Outer tenths next to the loaded faces: where a uniform crack position falls with p = 0.2.
OUTER = 0.1


@dataclass(frozen=True)
class ValidationOutput:
    """What :func:`write_validation` wrote and measured."""

    document: pathlib.Path
    figures: tuple
    data: tuple
    claims: tuple
    completeness: dict


def _any_finite(values) -> bool:
    """Whether ``values`` (None, a number or an array) holds a finite number: a quantity whose
    every rate is NaN (no cell with enough realizations, a single size) has nothing to draw."""
    if values is None:
        return False
    try:
        return bool(np.isfinite(np.asarray(values, dtype=float)).any())
    except (TypeError, ValueError):
        return False


def _sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cell_rows(table, grid, softening) -> tuple[list[str], list[list]]:
    from ratescale.campaign.summary import cell_statistics

    cpu = np.asarray(table["task_cpu_s"], float)
    wall = np.asarray(table["task_wall_s"], float)
    width = np.asarray(table.get("band_width_at_peak_rel", np.full(cpu.size, np.nan)), float)
    frac = np.asarray(table.get("damaged_fraction_at_peak", np.full(cpu.size, np.nan)), float)
    header = ["rate_per_s", "size_m", "count", "mean_pa", "mean_ci_low_pa", "mean_ci_high_pa",
              "std_pa", "std_ci_low_pa", "std_ci_high_pa", "band_width_at_peak_rel_mean",
              "damaged_fraction_at_peak_mean", "softening_ratio_median", "cpu_s_total",
              "cpu_s_median", "wall_s_median"]
    rows = []
    sigma = np.asarray(table.get("nominal_strength_pa", np.full(cpu.size, np.nan)), float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for i, r in enumerate(grid.rates):
            for j, d in enumerate(grid.sizes):
                sel = list(grid.rows[i][j])
                st = cell_statistics(sigma[sel])
                rows.append([float(r), float(d), len(sel), st["mean"], st["mean_ci_low"],
                             st["mean_ci_high"], st["std"], st["std_ci_low"], st["std_ci_high"],
                             float(np.nanmean(width[sel])) if sel else math.nan,
                             float(np.nanmean(frac[sel])) if sel else math.nan,
                             float(np.nanmedian(softening[sel])) if sel else math.nan,
                             float(np.sum(cpu[sel])), float(np.median(cpu[sel])) if sel else
                             math.nan, float(np.median(wall[sel])) if sel else math.nan])
    return header, rows


def _curve_measures(store, table: dict, grid) -> tuple[np.ndarray, str]:
    """One pass over every cell's curves (read, checksums verified, by the store): the
    :func:`~ratescale.report.claims.softening_ratio` of each table row (NaN where none) and
    the mean stress–strain curve of each cell as CSV text."""
    from ratescale.report.html import mean_curve

    softening = np.full(len(table["task_id"]), np.nan)
    realization = np.asarray(table["realization"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["rate_per_s", "size_m", "realizations", "strain", "stress_pa"])
    for i, r in enumerate(grid.rates):
        for j, d in enumerate(grid.sizes):
            row_of = {int(realization[k]): k for k in grid.rows[i][j]}
            cs = [c for c in store.curves(float(d), float(r))
                  if "strain" in c and c["realization"] in row_of]
            for c in cs:
                softening[row_of[c["realization"]]] = cl.softening_ratio(c["strain"],
                                                                         c["stress_pa"])
            if not cs:
                continue
            e, s = mean_curve(cs)
            for a, b in zip(e, s):
                w.writerow([f"{r:g}", f"{d:g}", len(cs), f"{a:.8g}", f"{b:.8g}"])
    return softening, buf.getvalue()


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def _fit(store):
    """The paper's mean-curve fit of the store's strengths (the shipped model), and a
    maximum-likelihood point fit over every realization (the project's default calibration,
    which uses the spread of the realizations as data) for claim 8's fitted std curves.

    Returns (mean fit or None, ML fit or None, why the mean fit could not run or None). The
    ML fit is a separate call, so that the shipped fit keeps its own notes and statements of
    what the data do not determine, and a failure of the ML stage costs only claim 8's extra
    curves. It is a point estimate: one bootstrap replicate and no widening, because only its
    std curves enter the report (0 replicates would switch to observed-information draws,
    which cost more; the 20 replicates of ``ratescale fit`` ~1.5 min more).
    """
    from ratescale.errors import InputError
    from ratescale.stats import calibrate as cal

    try:
        strengths = cal.table_from_store(store)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mean_fit = cal.fit_table(strengths, cal.FitOptions(maximum_likelihood=False,
                                                               skip_incomplete=True))
    except InputError as err:
        return None, None, str(err)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        # Degenerate data the fit does not refuse itself (e.g. every realization of a rate
        # equally strong: no spread to fit), reported in the document as a fit that could not
        # run rather than a traceback.
        reason = " ".join(str(err).split()) or type(err).__name__
        return None, None, (f"the mean-curve fit failed on these strengths "
                            f"({type(err).__name__}: {reason})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ml_fit = cal.fit_table(strengths, cal.FitOptions(maximum_likelihood=True,
                                                             bootstrap=1, widen=False,
                                                             skip_incomplete=True))
    except Exception:  # noqa: BLE001 -- the report goes on without the extra curves
        ml_fit = None
    return mean_fit, ml_fit, None


def _ml_std_figure(fit, path) -> None:
    """Fig. 10 with the std curves of the maximum-likelihood parameters (fitted, not
    predicted: that fit uses the spread of the realizations), over the cells the fit used."""
    cell_sizes = np.unique(np.concatenate([rf.sizes for rf in fit.rate_fits]))
    std = np.full((len(fit.rate_fits), cell_sizes.size), np.nan)
    for i, rf in enumerate(fit.rate_fits):
        std[i, np.searchsorted(cell_sizes, rf.sizes)] = rf.std
    sizes = np.geomspace(cell_sizes.min() / 1.5, cell_sizes.max() * 1.5, 60)
    model_std = np.array([fit.ml_moments(i, sizes)[1] for i in range(len(fit.ml.params))])
    figures.std_size_effect(cell_sizes, fit.rates, std, path, sizes, model_std,
                            title="Std size effect: simulations and the maximum-likelihood "
                                  "fit's curves (Eq. 10)")


def write_validation(store_path, document="docs/validation.md", figures_dir="docs/validation",
                     data_dir=None, progress=None) -> ValidationOutput:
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
    """
    from ratescale.campaign.store import open_store, table_to_csv
    from ratescale.report.html import write_report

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
    state = cl.completeness(table, spec.sizes, spec.rates, spec.realizations)
    lacks = store_lacks(spec, state)
    for line in lacks:
        say(f"note: {line}")
    say("calibrating (mean-curve fit, then maximum likelihood)")
    mean_fit, ml_fit, fit_problem = _fit(store)
    grid = cl.grid_of(table, spec.sizes, spec.rates)
    say("post-peak measures and mean curves of every cell")
    softening, mean_curves_csv = _curve_measures(store, table, grid)

    say("figures")
    drawn = []
    # Files of an earlier run that this one may not write again (no fit, no fields yet).
    for name in REPORT_FIGURES + ("size_exponents.png", "crack_positions.png", ML_STD_FIGURE):
        (figures_dir / name).unlink(missing_ok=True)
    for name in DATA_FILES:
        (data_dir / name).unlink(missing_ok=True)
    report_problem = None
    with tempfile.TemporaryDirectory() as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if n_done:
                try:
                    write_report(store, model=mean_fit, out_dir=tmp)
                except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
                    # Without a mean fit the report fits the store itself, and degenerate
                    # data can fail there too: the document goes on without its figures.
                    reason = " ".join(str(err).split()) or type(err).__name__
                    report_problem = f"{type(err).__name__}: {reason}"
                    say(f"the report's figures could not be drawn ({report_problem})")
        for name in REPORT_FIGURES:
            if (pathlib.Path(tmp) / name).is_file():
                shutil.copyfile(pathlib.Path(tmp) / name, figures_dir / name)
                drawn.append(name)
        for name in ("model.json", "fit_report.md", "fit_report.json"):
            if (pathlib.Path(tmp) / name).is_file():
                shutil.copyfile(pathlib.Path(tmp) / name, data_dir / name)
    fit_report = mean_fit.report_dict() if mean_fit is not None else None
    model = mean_fit.model_dict() if mean_fit is not None else None
    # The shipped model and fit report are the mean-curve fit's; the ML fit only adds its std
    # curves to claim 8 (the "maximum_likelihood" entry the claims read) and a figure.
    if fit_report is not None and ml_fit is not None and ml_fit.ml is not None:
        fit_report["maximum_likelihood"] = ml_fit.report_dict()["maximum_likelihood"]
        _ml_std_figure(ml_fit, figures_dir / ML_STD_FIGURE)
        drawn.append(ML_STD_FIGURE)

    say("claims")
    measured = cl.measure_claims(table, softening, fit_report, model, field_size=FIG6_SIZE,
                                 sizes=spec.sizes, rates=spec.rates)
    mean_slopes = measured[3].values.get("slope"), *measured[3].values.get("ci", (None, None))
    std_slopes = measured[7].values.get("slope"), *measured[7].values.get("ci", (None, None))
    cracked_slopes = (measured[1].values.get("cracked_slope"),
                      *measured[1].values.get("cracked_ci", (None, None)))
    series = {label: s for label, s in (("mean σ̄_N (claim 4)", mean_slopes),
                                        ("std δ_N (claim 8)", std_slopes),
                                        ("cracked fraction (claim 2)", cracked_slopes))
              if _any_finite(s[0])}
    if series:
        figures.size_exponents(grid.rates, series, figures_dir / "size_exponents.png",
                               reference={"Eq. (27): std ∝ D⁻¹": ("std δ_N (claim 8)", -1.0),
                                          "one crack: ∝ D⁻¹": ("cracked fraction (claim 2)",
                                                               -1.0)})
        drawn.append("size_exponents.png")
    cracks = _crack_positions(table, grid)
    if cracks["positions"]:
        figures.crack_positions(cracks["positions"], figures_dir / "crack_positions.png")
        drawn.append("crack_positions.png")

    say("reference data")
    header, rows = _cell_rows(table, grid, softening)
    columns = {name: np.array([row[k] for row in rows]) for k, name in enumerate(header)}
    (data_dir / "cells.csv").write_text(table_to_csv(columns), encoding="utf-8")
    (data_dir / "mean_curves.csv").write_text(mean_curves_csv, encoding="utf-8")
    claims_doc = [{"claim": c.number, "statement": c.statement, "verdict": c.verdict,
                   "reason": c.reason, "rule": cl.RULES[c.number],
                   "values": _jsonable(c.values)} for c in measured]
    (data_dir / "claims.json").write_text(json.dumps(claims_doc, indent=1, allow_nan=False)
                                          + "\n", encoding="utf-8")
    written = [n for n in DATA_FILES if (data_dir / n).is_file()]
    manifest = _manifest(store, table, grid, state, data_dir, written)
    (data_dir / "manifest.json").write_text(
        json.dumps(_jsonable(manifest), indent=1, allow_nan=False) + "\n", encoding="utf-8")

    say("document")
    text = _document(store, table, grid, state, measured, fit_problem, drawn, cracks, rows,
                     figures_dir, document, data_dir, manifest, lacks=lacks,
                     report_problem=report_problem)
    document.write_text(text, encoding="utf-8")
    return ValidationOutput(document=document, figures=tuple(figures_dir / n for n in drawn),
                            data=tuple(data_dir / n for n in written + ["manifest.json"]),
                            claims=tuple(measured), completeness=state)


def store_lacks(spec, state) -> list[str]:
    """What a small store cannot show, one sentence each: a size effect needs at least two
    sizes, a rate effect two rates, a spread two realizations per cell (and a statistic over
    several cells :data:`~ratescale.report.claims.MIN_CELL`). The document states them; the
    claims they concern read "not measurable yet"."""
    out = []
    if len(spec.sizes) < 2:
        out.append(f"the campaign has one size ({cl.format_size(spec.sizes[0])}): the size "
                   "effect (claims 2-8) needs at least 2 sizes")
    if len(spec.rates) < 2:
        out.append(f"the campaign has one rate ({cl.format_rate(spec.rates[0])}): the rate "
                   "effect (claims 2, 4 and 6-10) needs at least 2 rates")
    count = np.asarray(state["count"])
    if count.size and int(count.max()) < 2:
        out.append("no cell holds 2 realizations: a spread (std, confidence intervals) needs "
                   f"at least 2 per cell, a statistic over several cells (slopes, exponents) "
                   f"{cl.MIN_CELL}")
    elif count.size and int(count.max()) < cl.MIN_CELL:
        out.append(f"no cell holds {cl.MIN_CELL} realizations, the least a cell needs to "
                   "enter a statistic over several cells (slopes, exponents)")
    return out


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


def _crack_positions(table, grid) -> dict:
    """Main-crack positions at the lowest rate per size and the outer-tenth counts."""
    from scipy.stats import binomtest

    out = {"positions": {}, "rows": []}
    if "crack_position" not in table or grid.rates.size == 0:
        return out
    pos = np.asarray(table["crack_position"], float)
    total_k = total_n = 0
    for j, d in enumerate(grid.sizes):
        x = pos[list(grid.rows[0][j])]
        x = x[np.isfinite(x)]
        if not x.size:
            continue
        out["positions"][float(d)] = x
        k = int(np.sum((x < OUTER) | (x > 1 - OUTER)))
        total_k += k
        total_n += x.size
        p = binomtest(k, x.size, 2 * OUTER, alternative="greater").pvalue
        out["rows"].append([cl.format_size(d), f"{k}/{x.size}", f"{2 * OUTER * x.size:.1f}",
                            f"{p:.2g}"])
    if total_n:
        p = binomtest(total_k, total_n, 2 * OUTER, alternative="greater").pvalue
        out["rows"].append(["all", f"{total_k}/{total_n}", f"{2 * OUTER * total_n:.1f}",
                            f"{p:.2g}"])
        out["total"] = (total_k, total_n, p)
    out["rate"] = float(grid.rates[0])
    # Over the whole grid: the outer-tenth share per rate, all sizes pooled.
    out["by_rate"] = []
    for i, r in enumerate(grid.rates):
        x = pos[[k for cell in grid.rows[i] for k in cell]]
        x = x[np.isfinite(x)]
        if x.size:
            k = int(np.sum((x < OUTER) | (x > 1 - OUTER)))
            p = binomtest(k, x.size, 2 * OUTER, alternative="greater").pvalue
            out["by_rate"].append([cl.format_rate(r), f"{k}/{x.size}", f"{k / x.size:.0%}",
                                   f"{p:.2g}"])
    return out


#: The source that computes a record's numbers (specimen, field, solver, seeds), and the source
#: that writes it (which summary scalars, how the curves are thinned). Records made by commits
#: that agree on the first are one simulation, whatever else changed between them.
SIMULATION_SOURCES = ("src/ratescale/discrete", "src/ratescale/meso", "src/ratescale/stats",
                      "src/ratescale/campaign/seeds.py")
RECORD_SOURCES = ("src/ratescale/campaign/tasks.py", "src/ratescale/report/localisation.py")


def _code_without_docs(source: str) -> str | None:
    """The syntax tree of Python ``source`` without its docstrings, as text (comments are not
    in the tree); None when it does not parse."""
    import ast

    try:
        tree = ast.parse(source)
    except SyntaxError:
        return None
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False)


#: What a record's ``commit`` may hold: an abbreviated or full hexadecimal object name (the
#: workers write 12 digits, :func:`ratescale.campaign.tasks.code_provenance`) and ``-dirty``
#: when the source differed from it. Anything else (a store written by other means, or edited)
#: is not a commit and never reaches git's command line, where ``--output=FILE`` would be an
#: option that writes a file.
COMMIT_ID = re.compile(r"[0-9a-f]{7,40}(-dirty)?")


def valid_commit(value) -> bool:
    """Whether ``value`` is a commit as records hold it (:data:`COMMIT_ID`)."""
    return isinstance(value, str) and COMMIT_ID.fullmatch(value) is not None


def _one_line(text) -> str:
    """A string from the store's records (host, processor, error) as one line of the
    document: its runs of whitespace and control characters become one space."""
    return " ".join("".join(ch if ch.isprintable() else " " for ch in str(text)).split())


def _commit_text(commit: str) -> str:
    """A record's commit for the document: as is when valid, otherwise a mark (a field that
    is not a commit may hold anything, Markdown or line breaks included)."""
    return commit if valid_commit(commit) else "(a field that is not a commit id)"


def code_changes(commits: list[str], repository: pathlib.Path) -> dict:
    """What differs between the first of ``commits`` and each other one (``git diff``).

    Returns ``{"against": first, "changes": [{"commit", "simulation": [files], "record":
    [files], "documentation": [files]}]}``, or ``{"unchecked": reason}`` when there is nothing
    to compare or git cannot (not a checkout, a commit unknown to it, a ``-dirty`` one, a
    record's field that is not a commit id by :data:`COMMIT_ID`: that one is never given to
    git). Revisions follow ``--end-of-options`` on git's command line as well (git >= 2.24;
    an older git fails the call, which leaves the commits unchecked).
    A Python file whose syntax tree is the same once docstrings are dropped (it differs in
    docstrings, comments or layout only) is listed under "documentation", not as a change of
    the simulation or of the record writing.
    """
    import subprocess

    def show(commit: str, path: str) -> str | None:
        done = subprocess.run(["git", "-C", str(repository), "show", "--end-of-options",
                               f"{commit}:{path}"],
                              capture_output=True, text=True, encoding="utf-8",
                              errors="replace", timeout=30)
        return done.stdout if done.returncode == 0 else None

    def same_code(a: str, b: str, path: str) -> bool:
        if not path.endswith(".py"):
            return False
        old, new = show(a, path), show(b, path)
        if old is None or new is None:
            return False
        old, new = _code_without_docs(old), _code_without_docs(new)
        return old is not None and old == new

    commits = [c for c in commits if c]
    invalid = [c for c in commits if not valid_commit(c)]
    if invalid:
        return {"unchecked": f"{len(invalid)} record commit field(s) are not commit ids "
                             f"(e.g. {invalid[0][:40]!r}); git was not asked"}
    if len(commits) < 2:
        return {"unchecked": "one commit"}
    if any(c.endswith("-dirty") for c in commits):
        return {"unchecked": "a record was computed with uncommitted changes"}

    def changed(a: str, b: str, paths) -> list[str]:
        done = subprocess.run(["git", "-C", str(repository), "diff", "--name-only",
                               "--end-of-options", a, b, "--", *paths], capture_output=True,
                              text=True,
                              encoding="utf-8", errors="replace", timeout=30)
        if done.returncode != 0:
            lines = done.stderr.strip().splitlines()
            raise OSError(lines[0] if lines else f"git diff {a} {b} failed")
        return sorted(done.stdout.split())

    first = commits[0]
    try:
        changes = []
        for c in commits[1:]:
            entry = {"commit": c, "documentation": []}
            for key, paths in (("simulation", SIMULATION_SOURCES), ("record", RECORD_SOURCES)):
                files = changed(first, c, paths)
                docs = [f for f in files if same_code(first, c, f)]
                entry[key] = [f for f in files if f not in docs]
                entry["documentation"] += docs
            entry["documentation"].sort()
            changes.append(entry)
    except (OSError, subprocess.SubprocessError) as exc:
        return {"unchecked": f"git: {exc}"}
    return {"against": first, "changes": changes}


def _code_sentence(manifest: dict) -> str:
    """One sentence on whether the records' commits ran the same simulation."""
    per = manifest.get("records_per_commit", {})
    listed = ", ".join(f"{_commit_text(c)} ({n} records)" for c, n in per.items()) or "?"
    check = manifest.get("code_changes", {})
    if "changes" not in check:
        return f"Code: {listed}."
    sim = sorted({f for ch in check["changes"] for f in ch["simulation"]})
    rec = sorted({f for ch in check["changes"] for f in ch["record"]})
    if sim:
        what = ("the simulation differs between them, in " + ", ".join(f"`{f}`" for f in sim)
                + ": the records are not one simulation")
    else:
        what = ("the simulation source (" + ", ".join(f"`{p}`" for p in SIMULATION_SOURCES)
                + ") is the same in all of them")
        if rec:
            what += ("; what differs is how a record is written (" +
                     ", ".join(f"`{f}`" for f in rec) + ")")
    docs = sorted({f for ch in check["changes"] for f in ch.get("documentation", ())}
                  - set(sim) - set(rec))
    if docs:
        what += ("; " + ", ".join(f"`{f}`" for f in docs) + " differ in docstrings and "
                 "comments only")
    return f"Code: {listed}; {what} (`git diff`, syntax trees compared without docstrings)."


def _manifest(store, table, grid, state, data_dir, written) -> dict:
    from ratescale import __version__
    from ratescale.campaign.tasks import code_provenance

    done = np.asarray(table["status"]).astype(str) == "done"
    cpu = np.asarray(table["task_cpu_s"], float)
    wall = np.asarray(table["task_wall_s"], float)
    cells = []
    for i, r in enumerate(grid.rates):
        for j, d in enumerate(grid.sizes):
            sel = list(grid.rows[i][j])
            cells.append({"rate_per_s": float(r), "size_m": float(d), "count": len(sel),
                          "cpu_s_total": float(np.nansum(cpu[sel])),
                          "wall_s_total": float(np.nansum(wall[sel]))})
    distinct = lambda key: sorted({str(v) for v in np.asarray(table.get(key, []))  # noqa: E731
                                   [done] if str(v)})
    # the commits that computed the records, most records first
    commit_of = np.asarray(table.get("commit", [""] * len(done))).astype(str)[done]
    names, counts = np.unique(commit_of, return_counts=True)
    per_commit = {str(names[k]): int(counts[k]) for k in np.argsort(-counts, kind="stable")
                  if names[k]}
    return {
        "format": "ratescale-validation/1",
        "store": os.path.relpath(store.path, data_dir),
        "spec": store.manifest["spec"],
        "spec_digest": store.digest,
        "package_version": store.manifest.get("package_version"),
        "records": int(done.sum()),
        "failed": int(state["failed"]),
        "expected": int(len(grid.rates) * len(grid.sizes) * state["expected"]),
        "commits": distinct("commit"),
        "records_per_commit": per_commit,
        "code_changes": code_changes(list(per_commit), _REPOSITORY),
        "cpu_models": distinct("cpu_model"),
        "hosts": distinct("host"),
        "cpu_s_total": float(np.nansum(cpu[done])),
        "wall_s_total": float(np.nansum(wall[done])),
        "cells": cells,
        "files": {n: _sha256(data_dir / n) for n in written},
        "produced_by": "make validation-report (ratescale validation)",
        "produced_with": {"package_version": __version__, **code_provenance()},
    }


# ------------------------------------------------------------------------------------------
# The document
# ------------------------------------------------------------------------------------------
_VERDICT_MARK = {"reproduced": "✅ reproduced", "partly": "◐ partly",
                 "not reproduced": "❌ not reproduced", "not measurable yet": "… not measurable yet"}

_FIGURE_OF_CLAIM = {
    2: ["fig6_damage_maps.png", "fig6_damage_final.png", "localisation.png",
        "size_exponents.png"],
    3: ["fig5_stress_strain.png"],
    4: ["fig7_mean_size_effect.png", "size_exponents.png"],
    5: [],
    6: ["fig8_rve_size.png"],
    7: ["fig9_rve_statistics.png"],
    8: ["fig10_std_size_effect.png", ML_STD_FIGURE],
    10: ["rate_effect.png"],
}

#: Why the project may differ, per claim (stated whatever the verdict; the numbers decide it).
_CONTEXT = {
    1: ("The strength level does not come from the grips: with h = 1 (no random field) the "
        "50 µm quasi-static strength is 123.5 ± 0.9 MPa "
        "(`python benchmarks/validate_strength.py`), "
        "the paper's ≈ 120 MPa. The Gauss–Weibull field of facet strengths (CoV 20 %) takes "
        "some 10 % off the mean of a specimen this small; a calibration of the facet strength "
        "made with the field would have absorbed that, and the reconstruction of the law and "
        "its constants in `docs/equations.md` §7 keeps the paper's numbers without "
        "recalibrating. The modulus here is the nominal one (σ_a against u/D), which includes "
        "the grip layers: the gripped cells move rigidly, +3–6 % over the interior-gauge "
        "modulus at 100 µm. The interior-gauge modulus is 267–275 GPa at 100–200 µm, below "
        "AlN's 310–320 GPa: the relaxed random network is softer than the uniform-strain "
        "estimate (319 GPa), and the 10 µm (1.7 l_min) slab softer still, e.g. 272 GPa at "
        "b = 10 µm against 295 GPa at b = 20 µm (80 µm, static; `docs/decisions/solver.md`, "
        "\"Elastic constants and quasi-static strength\")."),
    2: ("What decides is how the cracks fill the specimen at the end of the run: one crack "
        "across a D × D slab holds a number of facets ∝ D out of ∝ D², so its share falls as "
        "D⁻¹, while cracking throughout the volume keeps the share fixed. The band width (the "
        "shortest interval along x₁ holding 80 % of Σω) weighs every damaged facet, so at peak "
        "it also counts the scattered microcracking that precedes the band (uniform damage "
        "gives 0.8), and the damaged fraction at peak counts how much of the specimen is "
        "involved at all; both are shown for the paper's reading of Fig. 6 but do not decide. "
        "The maps show one realization at 400 µm at peak and at the end of the run, where a "
        "quasi-static band has become one crack."),
    6: ("l0 is identified from five sizes per rate; with its relative standard error above 1 "
        "it is held (see the fit report), which is how the paper's 'very large' l0 appears "
        "here as well."),
}


#: The source checkout this module lives in (git history, benchmark results).
_REPOSITORY = pathlib.Path(__file__).resolve().parents[3]
#: The boundary-treatment study (``benchmarks/validate_boundary.py``), in a source checkout.
BOUNDARY_RESULTS = (_REPOSITORY / "benchmarks" / "results"
                    / "validate_boundary.json")


def _treatments(path=BOUNDARY_RESULTS) -> list[str]:
    """σ_N and the size effect at 1/s under the spec's literal grips and under the chosen ones,
    side by side, from the boundary study's results (empty outside a source checkout)."""
    try:
        sections = json.loads(pathlib.Path(path).read_text())["sections"]
        old, new = sections["clamped"], sections["cells"]
    except (OSError, ValueError, KeyError):
        return []
    paired = {p["size_um"]: p for p in new.get("paired_vs_clamped") or []}
    rows = []
    for a, b in zip(old["cells"], new["cells"]):
        p = paired.get(a["size_um"])
        rows.append([f"{a['size_um']:g} µm ({a['runs']} seeds)",
                     f"{a['sigma_n_mean_pa'] / 1e6:.1f} ± {a['sigma_n_ci95_pa'] / 1e6:.1f}",
                     f"{b['sigma_n_mean_pa'] / 1e6:.1f} ± {b['sigma_n_ci95_pa'] / 1e6:.1f}",
                     "–" if p is None else
                     f"{100 * p['mean_relative_difference']:+.1f} ± {100 * p['ci95']:.1f} %",
                     f"{a['first_layer']['count']}/{a['first_layer']['n']} / "
                     f"{b['first_layer']['count']}/{b['first_layer']['n']}"])
    slopes = [f"{s['sizes_um'][0]:g} → {s['sizes_um'][1]:g} µm: {s['slope']:+.3f} / "
              f"{t['slope']:+.3f}"
              for s, t in zip(old["size_effect"], new["size_effect"])]
    lines = ["Side by side on the same seeds (1/s, random field; mean ± 95 % t half-width; "
             f"`{new.get('command', 'python benchmarks/validate_boundary.py')}` and the runs "
             "cited in `docs/decisions/solver.md`):", ""]
    lines += cl.markdown_table(["size", "σ_N, on-face nuclei gripped (MPa)",
                        "σ_N, cells touching the face gripped (MPa)", "paired difference",
                        "cracks in the first cell layer"], rows)
    lines += ["", "Log–log slope of the mean over the sizes (nuclei / cells): "
              + "; ".join(slopes) + "."]
    return lines


def _img(figures_dir, document, name) -> str:
    rel = os.path.relpath(figures_dir / name, document.parent)
    return f"![{name}]({rel})"


def _document(store, table, grid, state, measured, fit_problem, drawn, cracks, cell_rows,
              figures_dir, document, data_dir, manifest, lacks=(), report_problem=None) -> str:
    spec = store.spec
    count = state["count"]
    n_done = int(manifest["records"])
    n_expected = int(manifest["expected"])
    rel_data = os.path.relpath(data_dir, document.parent)
    L = ["# Validation: the paper's study at full scale", "",
         "<!-- Generated by `make validation-report` (ratescale validation) from the store; "
         "edit src/ratescale/report/validation.py, not this file. -->", "",
         "The study of Le et al. (2018): AlN specimens of "
         + ", ".join(cl.format_size(d) for d in spec.sizes) + " at "
         + ", ".join(cl.format_rate(r) for r in spec.rates)
         + f", {spec.realizations} realizations per cell (`campaigns/paper.toml`: the paper's "
         "material and random field, the project's default solver; grips on every cell that "
         "touches a loaded face). Every claim of the paper below is measured on the shipped "
         f"realizations (`{rel_data}/store`), with 95 % confidence intervals and a verdict by a "
         "rule stated with it; nothing was tuned to match the paper.", ""]
    # --- state of the data
    L += ["## The data", ""]
    complete = n_done >= n_expected and not state["missing"] and not state["thin"]
    L.append(f"**{n_done} of {n_expected} realizations finished**"
             + (" (the grid is complete)." if complete else
                " — the grid is still running; `ratescale campaign run campaigns/paper.toml` "
                "resumes it, and this document is regenerated from whatever the store holds.")
             + f" Failed: {state['failed']}.")
    fails = store.failures()
    if fails:
        L += ["", "Failed realizations (rerun with `--retry-failed`):", ""]
        L += [f"- `{f['task_id']}`: {_one_line(f.get('error', '?'))}" for f in fails[:20]]
    L += ["", "Realizations per cell (rate × size):", ""]
    L += cl.markdown_table(["rate"] + [cl.format_size(d) for d in grid.sizes],
                   [[cl.format_rate(r)] + [str(int(c)) for c in count[i]]
                    for i, r in enumerate(grid.rates)])
    if lacks:
        L += ["", "What this store cannot show:", ""]
        L += [f"- {line[0].upper()}{line[1:]}." for line in lacks]
    if state["missing"] or state["thin"]:
        L += ["", f"Missing cells: {len(state['missing'])}; thin cells (fewer than "
                  f"{min(cl.THIN, state['expected'])} realizations): {len(state['thin'])}. "
                  "Intervals from thin cells are wide, and a verdict on them is provisional."]
    cpu_h = manifest["cpu_s_total"] / 3600
    per_real = manifest["cpu_s_total"] / max(n_done, 1) * len(grid.rates) * len(grid.sizes)
    cost = "Cost" if complete else "Cost so far"
    L += ["", f"{cost}: {cpu_h:.1f} CPU-hours ({manifest['wall_s_total'] / 3600:.1f} "
              f"worker-hours of wall time) on "
              f"{', '.join(map(_one_line, manifest['cpu_models'])) or '?'} "
              f"(hosts: {', '.join(map(_one_line, manifest['hosts'])) or '?'}); "
              f"that is {per_real:.0f} CPU-s per "
              f"realization of all {len(grid.rates) * len(grid.sizes)} cells. "
              f"{_code_sentence(manifest)} Median CPU seconds per task:", ""]
    L += cl.markdown_table(["rate"] + [cl.format_size(d) for d in grid.sizes],
                   [[cl.format_rate(r)] + [("–" if not math.isfinite(row[13]) else f"{row[13]:.1f}")
                                     for row in cell_rows if row[0] == r]
                    for r in grid.rates])
    # --- verdicts at a glance
    L += ["", "## Verdicts", ""]
    if state["thin"] or state["missing"]:
        low, high = int(count.min()), int(count.max())
        L += [f"**Provisional**: the cells hold {low}–{high} of {spec.realizations} "
              f"realizations; cells with fewer than {cl.MIN_CELL} enter no statistic over "
              "several cells. The verdicts follow the data as the grid fills.", ""]
    L += cl.markdown_table(["#", "claim", "verdict", "why"],
                           [[str(c.number), c.statement, _VERDICT_MARK[c.verdict], c.reason]
                            for c in measured])
    if fit_problem:
        L += ["", f"The calibration could not run on this store yet: {fit_problem}"]
    if report_problem:
        L += ["", f"The report's figures (Figs. 5-10, the rate effect) could not be drawn "
                  f"from this store: {report_problem}"]
    # --- claims
    for c in measured:
        L += ["", f"## Claim {c.number}", "", f"*{c.statement}*", "",
              f"**Verdict: {c.verdict}** — {c.reason}.", "",
              f"Rule: {cl.RULES[c.number]}.", ""]
        L += list(c.lines)
        if c.number in _CONTEXT:
            L += ["", _CONTEXT[c.number]]
        for name in _FIGURE_OF_CLAIM.get(c.number, []):
            if name in drawn:
                L += ["", _img(figures_dir, document, name)]
        if c.number == 5:
            L += ["", f"The full fit report (parameters, their standard errors and status, "
                      f"residuals per cell): `{rel_data}/fit_report.md`."]
    # --- departures
    L += ["", "## Where the project departs from the paper's set-up", "",
          "### Where the crack forms at quasi-static rates", ""]
    if cracks.get("rows"):
        k, n, p = cracks["total"]
        L += [f"Main crack: the densest tenth of x₁/D among the facets with final ω > 0.9. At "
              f"{cl.format_rate(cracks['rate'])}, in the outer tenths next to the loaded faces "
              f"(x₁/D < {OUTER} or > {1 - OUTER}), where uniform positions give 20 %:", ""]
        L += cl.markdown_table(["size", "outer tenths", "expected", "p (more than uniform)"],
                       cracks["rows"])
        L += ["", f"Overall {k}/{n} ({k / n:.0%}). The grips hold every body whose cell touches "
                  "a loaded face (`grip_bodies = \"cells\"`, the default). Gripping only the "
                  "nuclei on the face, as the spec reads literally, leaves 6–7 % of the face on "
                  "cells that do not move with it, a boundary layer weaker than the bulk: on "
                  "paired small samples it put 14 of 48 first-layer cracks where 7.7 are "
                  "expected (p = 0.014) and flattened the 50 → 100 µm size-effect slope from "
                  "−0.170 to −0.118. That study, with σ_N under both treatments side by side, is "
                  "`docs/decisions/solver.md`, \"Boundary layer at the grips\" "
                  "(`python benchmarks/validate_boundary.py`)."]
        if cracks.get("by_rate"):
            L += ["", "Over the whole grid, all sizes pooled per rate (uniform positions: 20 %):",
                  ""]
            L += cl.markdown_table(["rate", "outer tenths", "share", "p (more than uniform)"],
                                   cracks["by_rate"])
        treatments = _treatments()
        if treatments:
            L += [""] + treatments
        if "crack_positions.png" in drawn:
            L += ["", _img(figures_dir, document, "crack_positions.png")]
    else:
        L.append("No crack positions recorded yet.")
    L += ["", "### Strength and stiffness levels", "",
          "Claim 1 above gives the 50 µm quasi-static mean σ_N and network modulus with their "
          "intervals; its note says where the levels come from."]
    # --- reproduce
    L += ["", "## Reproduce", "",
          "- This document, its figures and the data files: `make validation-report` "
          "(reads the store only; no simulation).",
          "- The realizations: `ratescale campaign run campaigns/paper.toml --workers N` "
          "(resumes; records already in the store are kept).",
          f"- The data files and their format: `{rel_data}/README.md`; "
          "`tests/validation/test_paper_data.py` checks their integrity."]
    return "\n".join(L) + "\n"
