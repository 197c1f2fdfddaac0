"""The study's figures beyond the report's: Fig. 10 with the std curves of the
maximum-likelihood fit (claim 8), the size-effect exponents against rate (claims 2, 4 and 8)
and the histograms of the main-crack positions per size.

The report's own figures (Figs. 5–10, the rate effect, the localisation measures) are drawn by
:func:`ratescale.report.html.write_report`; the study keeps those named in
:data:`REPORT_FIGURES`. Every figure here is drawn with :mod:`ratescale.report.figures` or its plotting helpers.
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
                                   "held_out.png", "beyond_grid.png")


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
    """The histograms of the main-crack positions of
    :func:`ratescale.study.measures.crack_positions`, one column per size: at the lowest rate
    (top) and pooled over every rate (bottom), each bin against the count uniform positions
    give and its 95 % binomial range, the two outer tenths (next to the loaded faces) shaded
    darker, with the two-sided p-value of their count; False (nothing drawn) when no record
    has a crack position."""
    from scipy.stats import binom

    from ratescale.study.markdown import format_rate

    sizes = cracks.get("sizes") or []
    if not sizes:
        return False
    plt = figures._plt()
    fig, axes = plt.subplots(2, len(sizes), figsize=(2.3 * len(sizes) + 0.8, 5.4),
                             constrained_layout=True, squeeze=False)
    rows = (("lowest", f"at {format_rate(cracks['rate'])}"), ("pooled", "all rates pooled"))
    for r, (key, label) in enumerate(rows):
        for c, d in enumerate(sizes):
            ax = axes[r, c]
            counts, tests = cracks[key][d]
            bins = counts.size
            edges = np.linspace(0.0, 1.0, bins + 1)
            centres = 0.5 * (edges[1:] + edges[:-1])
            colours = ["C3" if k in (0, bins - 1) else "C0" for k in range(bins)]
            ax.bar(centres, counts, width=0.9 / bins, color=colours)
            n = tests["n"]
            if n:
                lo, hi = binom.ppf([0.025, 0.975], n, 1.0 / bins)
                ax.axhspan(lo, hi, color="0.88", zorder=0)
                ax.axhline(n / bins, color="0.35", ls="--", lw=0.9)
            ax.set_xlim(0, 1)
            ax.set_xticks([0, 0.5, 1])
            ax.set_title(f"{d * 1e6:g} µm, {label}\nouter {tests['outer']}/{n}, "
                         f"p = {tests['p_outer']:.2g}", fontsize=8)
            ax.tick_params(labelsize=7)
            if c == 0:
                ax.set_ylabel("realizations per tenth", fontsize=8)
            if r == 1:
                ax.set_xlabel("x₁ / D", fontsize=8)
    fig.suptitle("Where the main crack forms, per size (loaded faces at 0 and 1; red: the outer "
                 "tenths; dashed: uniform, grey: its 95 % range per bin; p: two-sided binomial "
                 "test of the outer count against 20 %)", fontsize=8)
    figures._save(fig, path)
    return True
