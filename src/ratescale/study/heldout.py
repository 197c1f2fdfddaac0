"""Out of sample: the model fitted on some sizes, judged at the others and beyond the grid.

The calibration is judged where it was not fitted (:mod:`ratescale.stats.holdout`):

* two held-out cases on the grid itself: train on the sizes up to 400 µm and predict 800 µm;
  train up to 200 µm (a lab's coupons) and predict 400 and 800 µm;
* beyond the grid: the model calibrated on the whole grid against the 1.6 mm specimens of
  ``campaigns/beyond.toml`` (``validation/beyond/store``), which no calibration saw.

Each with the default calibration (the joint "chains" calibration of
:func:`ratescale.stats.joint_fit.calibrate_joint`, judged through its model file's intervals)
and the paper's model with the mean-curve fit and the maximum-likelihood parameters, side by
side; the document section and the numbers for ``claims.json``-like data come from
:func:`heldout_study`, its figures from :func:`figure` (errors and std ratios against rate)
and :func:`beyond_figure` (the simulated distributions beyond the grid against the predicted
ones). The chains structure was chosen while looking at the 800 µm results of the first two
cases, so only the 1.6 mm comparison is blind.
"""

from __future__ import annotations

import numpy as np

from ratescale.study.markdown import format_rate, format_size, markdown_table

#: (name, largest training size [m]); the test sizes are every larger size of the grid.
CASES = (("train ≤ 400 µm → 800 µm", 400e-6), ("train ≤ 200 µm → 400 and 800 µm", 200e-6))
SOURCES = (("chains", "chains, joint fit (the default)"),
           ("mean", "the paper's model, mean-curve fit"),
           ("ml", "the paper's model, maximum likelihood"))
#: The sources of the paper's fit (one fit, two parameter sets).
PAPER_SOURCES = ("mean", "ml")


def concatenate(a, b):
    """The specimens of two StrengthTables in one."""
    from ratescale.stats.strength_table import StrengthTable

    return StrengthTable.from_arrays(np.concatenate([a.size_m, b.size_m]),
                                     np.concatenate([a.rate_per_s, b.rate_per_s]),
                                     np.concatenate([a.strength_pa, b.strength_pa]),
                                     np.concatenate([a.censored, b.censored]))


def heldout_study(table, beyond=None, say=lambda message: None) -> dict:
    """{case name: {source: HeldOutCheck}} for the two grid cases and, where ``beyond`` (a
    StrengthTable of sizes above the grid's) is given, ``"beyond"``."""
    from ratescale.stats.fit_options import FitOptions
    from ratescale.stats.holdout import held_out_checks
    from ratescale.stats.joint_fit import held_out_calibrated

    sizes = np.unique(table.size_m)

    def checks(data, train, test):
        out = {"chains": held_out_calibrated(data, train, test, "chains")}
        out.update(zip(PAPER_SOURCES, held_out_checks(data, train, test,
                                                      FitOptions(skip_incomplete=True),
                                                      PAPER_SOURCES)))
        return out

    out = {}
    for name, largest in CASES:
        train = [float(d) for d in sizes if d <= largest * (1 + 1e-9)]
        if len(train) < 2 or len(train) == len(sizes):
            continue
        say(f"held out: {name}")
        out[name] = checks(table, train, None)
    if beyond is not None and len(beyond):
        say("beyond the grid")
        out["beyond"] = checks(concatenate(table, beyond), [float(d) for d in sizes],
                               sorted({float(d) for d in beyond.size_m}))
    return out


def _mark(value) -> str:
    return "–" if value is None else ("✅" if value else "❌")


def _band(interval) -> str:
    return "–" if interval is None else f"{interval[0] / 1e6:.2f} … {interval[1] / 1e6:.2f}"


def _table(check) -> list[str]:
    rows = [[format_rate(c.rate_per_s), format_size(c.size_m),
             f"{c.mean_pa / 1e6:.2f} ± {c.mean_se_pa / 1e6:.2f}",
             f"{c.predicted_mean_pa / 1e6:.2f} [{_band(c.mean_interval_pa)}]",
             f"{100 * c.mean_error:+.1f} % ({c.mean_error_se:+.0f})", f"{c.std_pa / 1e6:.2f}",
             f"{c.predicted_std_pa / 1e6:.2f} [{_band(c.std_interval_pa)}]",
             f"{c.std_ratio:.2f}", f"{_mark(c.mean_covered)} {_mark(c.std_covered)}"]
            for c in check.cells]
    return markdown_table(["rate", "D", "held-out mean ± SE", "predicted [95 %]", "error (SE)",
                           "held-out std", "predicted [95 %]", "ratio",
                           "in the intervals (mean, std)"], rows)


def summary_sentence(check) -> str:
    s = check.summary()
    at = s["worst_mean_error_at"]
    width = ("" if s["mean_half_width"] is None else
             f", mean half-width of the mean's interval {100 * s['mean_half_width']:.1f} %")
    return (f"worst mean error {100 * s['worst_mean_error']:+.1f} % "
            f"({format_rate(at['rate_per_s'])}, {format_size(at['size_m'])}), "
            f"std ratio {s['std_ratio_min']:.2f} … {s['std_ratio_max']:.2f}, "
            f"{s['intervals_containing']} of {s['intervals_judged']} intervals containing the "
            f"held-out value{width}")


def _targets(summary: dict):
    """(target, met) of a held-out case: the mean within 1.5 %, the std ratio within
    0.75 … 1.33, at least 90 % of the intervals containing the held-out value."""
    share = summary["intervals_containing"] / max(summary["intervals_judged"], 1)
    return [("|mean error| ≤ 1.5 %", abs(summary["worst_mean_error"]) <= 0.015),
            ("std ratio within 0.75 … 1.33",
             summary["std_ratio_min"] >= 0.75 and summary["std_ratio_max"] <= 1.33),
            ("≥ 90 % of the intervals containing the held-out value", share >= 0.9)]


FIGURE = "held_out.png"


def figure(study: dict, path) -> bool:
    """The first case's predictions against the held-out cells, every calibration of
    :data:`SOURCES` (:func:`ratescale.report.figures.held_out`); False where there is no such
    case."""
    from ratescale.report import figures

    checks = study.get(CASES[0][0])
    if not checks:
        return False
    series = {}
    for source, label in SOURCES:
        if source not in checks:
            continue
        cells = checks[source].cells
        iv = lambda c, name, k: np.nan if getattr(c, name) is None else getattr(c, name)[k]  # noqa: E731
        series[label] = {
            "rate": [c.rate_per_s for c in cells],
            "mean_error": [c.mean_error for c in cells],
            "mean_low": [iv(c, "mean_interval_pa", 0) / c.mean_pa - 1 for c in cells],
            "mean_high": [iv(c, "mean_interval_pa", 1) / c.mean_pa - 1 for c in cells],
            "std_ratio": [c.std_ratio for c in cells],
            "ratio_low": [iv(c, "std_interval_pa", 0) / c.std_pa for c in cells],
            "ratio_high": [iv(c, "std_interval_pa", 1) / c.std_pa for c in cells]}
    figures.held_out(series, path, f"Held out: {CASES[0][0]} (bars: 95 % intervals; grey: "
                                   "where a calibration that extrapolates stays)")
    return True


BEYOND_FIGURE = "beyond_grid.png"
#: Failure probabilities at which the figure beyond the grid draws the band of the predicted
#: distribution (the 95 % intervals of its quantiles).
BAND_PF = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99)


def _broken_at(table, rate: float, size: float, censored: bool = False) -> np.ndarray:
    """The strengths [Pa] of the broken specimens (``censored``: of the censored ones) of one
    (rate, size) cell of a table."""
    from ratescale.stats.holdout import same_value

    at = (same_value(table.rate_per_s, rate) & same_value(table.size_m, size)
          & (np.asarray(table.censored, bool) == censored))
    return np.asarray(table.strength_pa, float)[at]


def beyond_panels(study: dict, grid, beyond) -> list[dict]:
    """The data of :func:`beyond_figure`, one panel per cell beyond the grid (the panels of
    :func:`ratescale.report.figures.predicted_distributions`): the cell's broken specimens,
    the distribution the default calibration of the whole grid predicts there (its P_f on a
    strength grid from its 0.1 % to its 99.9 % quantile, widened to every specimen shown),
    the 95 % intervals of its quantiles at :data:`BAND_PF` (the distribution's own, without
    the sampling scatter of a cell's n specimens; none outside the calibrated rates) and, for
    reference, the specimens of the largest grid size at that rate. Censored specimens are
    left out of the points and counted in the title. Empty where the study has no blind
    check of a model file."""
    from ratescale.stats.holdout import same_value
    from ratescale.stats.model_file import model_from_dict
    from ratescale.stats.uncertainty import draws_of

    check = study.get("beyond", {}).get("chains")
    if check is None or check.model is None:
        return []
    model = model_from_dict(check.model, source="the grid's calibration")
    draws = draws_of(check.model, "the grid's calibration")
    grid_sizes = np.asarray(grid.size_m, float)
    panels = []
    for cell in check.cells:
        at_rate = same_value(grid.rate_per_s, cell.rate_per_s)
        largest = float(np.max(grid_sizes[at_rate] if at_rate.any() else grid_sizes))
        simulated = _broken_at(beyond, cell.rate_per_s, cell.size_m)
        censored = _broken_at(beyond, cell.rate_per_s, cell.size_m, censored=True).size
        reference = _broken_at(grid, cell.rate_per_s, largest)
        strength = model.strength(cell.size_m, cell.rate_per_s)
        shown = np.concatenate([simulated, reference])
        s = np.linspace(min(strength.ppf(1e-3), shown.min()),
                        max(strength.ppf(1 - 1e-3), shown.max()), 300)
        panel = {"title": f"{format_size(cell.size_m)}, {format_rate(cell.rate_per_s)}: "
                          f"{simulated.size} simulated"
                          + (f", {censored} censored left out" if censored else ""),
                 "label": f"predicted (grid ≤ {format_size(largest)})",
                 "strength": simulated,
                 "simulated_label": f"simulated, {format_size(cell.size_m)}",
                 "model_strength": s, "model_pf": strength.cdf(s),
                 "reference": reference, "reference_label": f"simulated, {format_size(largest)}",
                 "rate_per_s": cell.rate_per_s, "size_m": cell.size_m}
        if draws is not None and cell.mean_interval_pa is not None:
            with np.errstate(all="ignore"):
                band = draws.cells(model.joint, [cell.size_m], cell.rate_per_s, BAND_PF)
            panel.update(band_pf=BAND_PF,
                         band_low=[float(band.quantile_intervals[p][0, 0]) for p in BAND_PF],
                         band_high=[float(band.quantile_intervals[p][0, 1]) for p in BAND_PF])
        panels.append(panel)
    return panels


def beyond_figure(study: dict, grid, beyond, path) -> bool:
    """Draw :func:`beyond_panels` (the simulated strengths beyond the grid against the
    distribution the grid's calibration predicts there) to ``path``; False where there is
    nothing to draw."""
    from ratescale.report import figures

    panels = beyond_panels(study, grid, beyond)
    if not panels:
        return False
    figures.predicted_distributions(panels, path, "Blind: the grid's calibration (chains) "
                                    "against the specimens beyond it")
    return True


def beyond_lines(study: dict) -> list[str]:
    """The blind comparison per rate, every calibration side by side: mean error (% and SE),
    std ratio, whether the 95 % intervals contain the simulated mean and std."""
    checks = study.get("beyond")
    if not checks:
        return []
    rows = []
    for source, label in SOURCES:
        if source not in checks:
            continue
        for c in checks[source].cells:
            rows.append([label, format_rate(c.rate_per_s), format_size(c.size_m),
                         str(c.count), f"{100 * c.mean_error:+.2f} % ({c.mean_error_se:+.1f})",
                         f"{c.std_ratio:.2f}", _mark(c.mean_covered), _mark(c.std_covered),
                         "–" if c.mean_interval_pa is None
                         else f"{100 * c.mean_half_width:.1f} %"])
    return (["", "### The blind check: the grid's calibration at 1.6 mm, per rate", ""]
            + markdown_table(["calibration", "rate", "D", "n", "mean error (SE)", "std ratio",
                              "mean in interval", "std in interval",
                              "half-width of the mean's interval"], rows))


def section(study: dict, beyond_stores=(), figure_link: str | None = None,
            beyond_link: str | None = None) -> list[str]:
    """The document's section: a summary table of every case and source, then the cells;
    ``beyond_stores``: (path, specimens) of the stores beyond the grid; ``figure_link`` and
    ``beyond_link``: Markdown images of :func:`figure` and :func:`beyond_figure`."""
    if not study:
        return []
    L = ["", "## Out of sample: held-out sizes and beyond the grid", "",
         "A calibration is judged where it was not fitted. The model is fitted on some sizes of "
         "the grid exactly as `ratescale fit` does and compared with the specimens of the "
         "others (`ratescale holdout STORE --train SIZES [--calibration paper]`); \"in the "
         "intervals\" says whether the 95 % intervals contain the held-out mean and std. The "
         "default calibration (`chains`, the joint fit of every rate, "
         "`docs/calibration.md`) is judged through its model file: the intervals are those "
         "`ratescale predict` makes of the file (parameter covariance and the model-form "
         "error measured by refitting without the largest training size, grown with the "
         "distance of the extrapolation) plus the held-out cell's own sampling error. The "
         "paper's model's intervals are its fit's parameter uncertainty (bootstrap draws).", "",
         "The chains structure was chosen while looking at the 800 µm results of the two grid "
         "cases, so those numbers are not blind; the 1.6 mm specimens beyond the grid were "
         "simulated for this comparison and used in no choice: that comparison is the blind "
         "one.", "",
         "| case | calibration | result |", "|---|---|---|"]
    names = {"beyond": "grid (50–800 µm) → 1.6 mm, beyond the grid (blind)"}
    for case, checks in study.items():
        for source, label in SOURCES:
            if source in checks:
                L.append(f"| {names.get(case, case)} | {label} | "
                         f"{summary_sentence(checks[source])} |")
    first = CASES[0][0]
    verdicts = []
    for source, label in SOURCES:
        check = study.get(first, {}).get(source)
        if check is None:
            continue
        targets = _targets(check.summary())
        met = [name for name, ok in targets if ok]
        verdicts.append(f"{label} {len(met)} of {len(targets)}"
                        + (f" ({'; '.join(met)})" if met else ""))
    if verdicts:
        wanted = "; ".join(name for name, _ in _targets(study[first][SOURCES[0][0]].summary()))
        L += ["", f"What a calibration that extrapolates should do ({first}): {wanted}. "
              "Targets met: " + "; ".join(verdicts) + "."]
    if figure_link:
        L += ["", figure_link]
    for case, checks in study.items():
        for source, label in SOURCES:
            if source not in checks:
                continue
            L += ["", f"### {names.get(case, case)}, {label}", ""] + _table(checks[source])
    L += beyond_lines(study)
    if beyond_link and "beyond" in study:
        L += ["", "The distributions behind that table: each simulated specimen beyond the grid "
              "(dots) against the distribution the default calibration of the whole grid "
              "predicts there (line; shaded, the 95 % intervals of its quantiles, without the "
              "sampling scatter of n specimens that the table's intervals add), with the "
              "largest grid size's specimens (grey squares) for how far the prediction "
              "carries it.",
              "", beyond_link]
    if "beyond" in study and beyond_stores:
        listed = "; ".join(f"`{path}` ({count} specimen{'s' if count != 1 else ''})"
                           for path, count in beyond_stores)
        L += ["", f"The specimens beyond the grid: {listed} (`campaigns/beyond.toml`: 1.6 mm at "
              "10⁴ and 10⁵/s, 30 realizations each; `campaigns/beyond_low_rate.toml`: 1.6 mm at "
              "1/s, 16 realizations; each with its own root seed, no damage maps). A cell "
              "with fewer realizations than its campaign names is a campaign still running: "
              "its n says how many are in."]
    return L
