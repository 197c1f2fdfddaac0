"""The study's figures beyond the report's: Fig. 10 with the std curves of the
maximum-likelihood fit (claim 8), the size-effect exponents against rate (claims 2, 4 and 8)
and the main-crack positions at the lowest rate.

The report's own figures (Figs. 5–10, the rate effect, the localisation measures) are drawn by
:func:`ratescale.report.html.write_report`; the study keeps those named in
:data:`REPORT_FIGURES`. Every figure here is drawn with :mod:`ratescale.report.figures`.
"""

from __future__ import annotations

import numpy as np

from ratescale.report import figures


#: The report's figures that the document shows, in its order.
REPORT_FIGURES = ("fig5_stress_strain.png", "fig6_damage_maps.png", "fig6_damage_final.png",
                  "localisation.png", "fig7_mean_size_effect.png", "fig8_rve_size.png",
                  "fig9_rve_statistics.png", "fig10_std_size_effect.png", "rate_effect.png")
#: Claim 8's second figure: the std curves of the maximum-likelihood fit.
ML_STD_FIGURE = "fig10_std_ml_fit.png"

#: Every file name the study may draw: an earlier run's copy is removed before a new run,
#: which may not draw it again (no fit, no fields yet).
STUDY_FIGURES = REPORT_FIGURES + ("size_exponents.png", "crack_positions.png", ML_STD_FIGURE,
                                   "held_out.png")


def _any_finite(values) -> bool:
    """Whether ``values`` (None, a number or an array) holds a finite number: a quantity whose
    every rate is NaN (no cell with enough realizations, a single size) has nothing to draw."""
    if values is None:
        return False
    try:
        return bool(np.isfinite(np.asarray(values, dtype=float)).any())
    except (TypeError, ValueError):
        return False


def ml_std_figure(fit, path) -> None:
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


def size_exponents_figure(measured, rates, path) -> bool:
    """The log–log size slopes of the mean (claim 4), the std (claim 8) and the cracked
    fraction (claim 2) against rate, with their intervals, from the measured claims; False
    (nothing drawn) when none has a finite slope."""
    mean_slopes = measured[3].values.get("slope"), *measured[3].values.get("ci", (None, None))
    std_slopes = measured[7].values.get("slope"), *measured[7].values.get("ci", (None, None))
    cracked_slopes = (measured[1].values.get("cracked_slope"),
                      *measured[1].values.get("cracked_ci", (None, None)))
    series = {label: s for label, s in (("mean σ̄_N (claim 4)", mean_slopes),
                                        ("std δ_N (claim 8)", std_slopes),
                                        ("cracked fraction (claim 2)", cracked_slopes))
              if _any_finite(s[0])}
    if not series:
        return False
    figures.size_exponents(rates, series, path,
                           reference={"Eq. (27): std ∝ D⁻¹": ("std δ_N (claim 8)", -1.0),
                                      "one crack: ∝ D⁻¹": ("cracked fraction (claim 2)", -1.0)})
    return True


def crack_positions_figure(cracks: dict, path) -> bool:
    """The main-crack positions of :func:`ratescale.study.measures.crack_positions`; False
    (nothing drawn) when no record has one."""
    if not cracks["positions"]:
        return False
    figures.crack_positions(cracks["positions"], path)
    return True
