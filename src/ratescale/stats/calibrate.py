"""Calibration of the rate-dependent finite weakest-link model on measured or simulated strengths.

The data are a :class:`~ratescale.stats.strength_table.StrengthTable`, one row per specimen,
from a campaign store (:func:`~ratescale.stats.strength_table.table_from_store`) or from a
table of laboratory results
(:mod:`ratescale.stats.strength_csv`); the fit does not care which. The procedure of the paper
(Le et al. 2018, "Comparison with rate-dependent weakest link model"), made explicit:

1. At every strain rate, summarise the realizations per size: count, mean, std, standard error.
2. At the **lowest** rate, fit the mean size-effect curve (Eq. 9) by weighted least squares
   (weights 1/SE) for the static set (l0s, m0, P_gr0, mu_G0, delta_G0).
3. At every other rate, with the static set fixed, fit (l0, m, P_gr, mu_G, delta_G) of the
   fibre at that rate, i.e. the rate functions l0(rate), f = m/m0, g = P_gr/P_gr0,
   p = mu_G/mu_G0, q = delta_G/delta_G0.
4. After each fit, parameters that the data cannot identify -- a standard error of the log
   parameter above ``FitOptions.identifiability_threshold`` (from the Jacobian of the weighted
   residuals), a bound reached, or an RVE larger than every specimen -- are fixed one at a
   time, as the paper does: l0 -> very large (``L_INF``) when every specimen is smaller than
   the RVE; tail parameters held at the previous rate's values ("too short to be determined");
   and the fit is repeated. Every fixed parameter is recorded with its reason.
5. The standard-deviation size-effect curves (Eq. 10) are then *predicted*, not fitted, and
   compared with the simulated ones.
6. Beyond the paper: a maximum-likelihood fit over every realization, with the same sequence
   (static set first, then rate by rate), and bootstrap confidence intervals (resampling the
   realizations within each (size, rate) cell); see :mod:`ratescale.stats.ml_fit`. Specimens
   that did not break (censored) enter it by their survival probability; the mean-curve fit
   can only count them at the stress they carried, a lower bound.
7. What the data cannot say -- one rate only, every size on one side of the RVE, too few
   specimens per cell for the tail, censoring -- is stated in ``FitResult.identifiability``;
   the uncertainty draws vary the parameters it leaves undetermined over their plausible
   ranges, so the prediction intervals widen accordingly.

All parameters are optimised as logarithms, so that bounds are positivity and the standard
errors are relative. SI units throughout (m, Pa, 1/s). No file I/O here.

This module runs the procedure (:func:`fit_table`, :func:`fit_store`); its parts live in
:mod:`~ratescale.stats.strength_table` (the data), :mod:`~ratescale.stats.fit_options`,
:mod:`~ratescale.stats.mean_curve_fit` (steps 1-5), :mod:`~ratescale.stats.ml_fit` (step 6),
:mod:`~ratescale.stats.identifiability` (step 7), :mod:`~ratescale.stats.fit_result`,
:mod:`~ratescale.stats.fit_report` (the report) and :mod:`~ratescale.stats.fitted_model`
(the model and its file).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ratescale.errors import InputError
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.fit_result import FitResult
from ratescale.stats.identifiability import identifiability_notes
from ratescale.stats.mean_curve_fit import fit_mean_curves
from ratescale.stats.ml_fit import fit_maximum_likelihood
from ratescale.stats.strength_table import StrengthTable, data_summary, table_from_store

__all__ = ["fit_store", "fit_table"]


def fit_table(table: StrengthTable, options: FitOptions | None = None,
              rng: np.random.Generator | None = None, progress=None) -> FitResult:
    """Calibrate the model on a table of specimens (see the module docstring).

    Parameters
    ----------
    table : StrengthTable
        One row per realization or tested specimen (sizes in m, rates in 1/s, strengths in
        Pa, optionally censored).
    options : FitOptions, optional
    rng : numpy.random.Generator, optional
        Drives the bootstrap only; default ``numpy.random.default_rng(0)`` for reproducibility.
    progress : callable, optional
        ``progress(stage, done, total)``, called as the fit advances: stage
        ``"mean-curve fit"`` (rates), then those of
        :func:`ratescale.stats.ml_fit.fit_maximum_likelihood`. None (default): silent.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Empty table, a single size, or cells with too few realizations (unless
        ``options.skip_incomplete``); the message says what is missing and what can be done.
    """
    opts = options or FitOptions()
    if len(table) == 0:
        raise InputError("no realizations to fit: the table/store is empty; run the campaign "
                         "first (ratescale campaign run)")
    if table.censored.all():
        raise InputError(f"all {len(table)} specimens are censored (did not break): the data "
                         "do not identify the strength distribution, no specimen broke, they "
                         "only bound the strength from below; add specimens that broke")
    fits, cell_notes = fit_mean_curves(table, opts, progress)
    notes = list(table.notes) + cell_notes
    n_cens = int(table.censored.sum())
    if n_cens:
        notes.append(f"{n_cens} of {len(table)} specimens did not break (censored): the "
                     "mean-curve fit counts them at the stress they carried, a lower bound of "
                     "their strength; the maximum-likelihood fit uses their survival "
                     "probability" + ("" if opts.maximum_likelihood else
                                      " (not run: --no-ml; the mean-curve fit is biased low)"))
    result = FitResult(rate_fits=fits, options=opts, ml=None, notes=tuple(notes),
                       data=data_summary(table))
    if opts.maximum_likelihood:
        rng = rng if rng is not None else np.random.default_rng(0)
        # The ML fit sees the cells the mean-curve fit used (skip_incomplete drops some).
        keep = np.isin(table.rate_per_s, [rf.rate for rf in fits])
        for rf in fits:
            keep &= ~((table.rate_per_s == rf.rate) & ~np.isin(table.size_m, rf.sizes))
        result = replace(result, ml=fit_maximum_likelihood(table.subset(keep), result, rng,
                                                           progress))
    return replace(result, identifiability=tuple(identifiability_notes(table, result)))


def fit_store(store, options: FitOptions | None = None,
              rng: np.random.Generator | None = None) -> FitResult:
    """Calibrate on the finished realizations of a campaign store (see :func:`fit_table`)."""
    return fit_table(table_from_store(store), options, rng)
