"""What the data of a fit cannot determine, as plain statements.

:func:`censoring_warnings` names the rates and cells at which no specimen broke;
:func:`identifiability_notes` adds one rate only, every size on one side of the RVE, too few
specimens per cell for the tail, censoring, thickness, and how the uncertainty draws treat
the parameters left undetermined. The fit stores them in ``FitResult.identifiability`` and its
report prints them.
"""

from __future__ import annotations

import numpy as np

from ratescale.stats.fit_result import FitResult
from ratescale.stats.parameter_space import L_INF
from ratescale.stats.strength_table import StrengthTable


def censoring_warnings(table: StrengthTable, rate_fits=None) -> list[str]:
    """One statement per strain rate, or else per (size, rate) cell, at which no specimen
    broke (every row censored): the data only bound the strength from below there.

    ``rate_fits``: only the cells the fit used (default: every cell of the table).
    """
    if rate_fits is not None:
        cells = [(rf.rate, rf.sizes) for rf in rate_fits]
    else:
        cells = [(r, np.unique(table.size_m[table.rate_per_s == r]))
                 for r in np.unique(table.rate_per_s)]
    out = []
    for rate, sizes in cells:
        at = (table.rate_per_s == rate) & np.isin(table.size_m, sizes)
        if at.any() and table.censored[at].all():
            out.append(f"no specimen broke at {rate:g}/s (all {int(at.sum())} censored): the "
                       "data only bound the strength from below there, so they do not "
                       "determine the parameters at this rate")
            continue
        for d in sizes:
            cell = at & (table.size_m == d)
            if cell.any() and table.censored[cell].all():
                out.append(f"no specimen broke at {rate:g}/s, D = {d * 1e6:.4g} um (all "
                           f"{int(cell.sum())} censored): that cell only bounds the strength "
                           "from below")
    return out


def identifiability_notes(table: StrengthTable, result: FitResult) -> list[str]:
    """Plain statements of what the data do not determine, and what that does to the fit."""
    opts = result.options
    out = censoring_warnings(table, result.rate_fits)
    if len(result.rate_fits) == 1:
        out.append(f"one strain rate only ({result.rates[0]:g}/s): the rate functions (l0, f, "
                   "g, p, q) are not identifiable; the model is rate-independent and its "
                   "predictions at any other rate have no interval")
    for i, rf in enumerate(result.rate_fits):
        name = "l0s" if i == 0 else "l0"
        d_lo, d_hi = float(rf.sizes.min()), float(rf.sizes.max())
        where = f"at {rf.rate:g}/s"
        if rf.params.l0 >= 0.999 * L_INF:
            out.append(f"{where} every specimen is smaller than the RVE: {name} is only known "
                       f"to exceed {d_hi * 1e6:.4g} um (set very large); a larger part's "
                       "interval spans every RVE size above that")
        elif d_hi <= rf.params.l0:
            out.append(f"{where} every size ({d_lo * 1e6:.4g}-{d_hi * 1e6:.4g} um) is at or "
                       f"below the RVE size {name} = {rf.params.l0 * 1e6:.4g} um: the mean "
                       f"size effect does not determine {name}")
        elif d_lo >= rf.params.l0:
            out.append(f"{where} every size ({d_lo * 1e6:.4g}-{d_hi * 1e6:.4g} um) is at or "
                       f"above the RVE size {name} = {rf.params.l0 * 1e6:.4g} um: {name} is "
                       "seen only through the weakest-link size effect and trades off against "
                       "the Gaussian core (see its standard error)")
        fewest = int(rf.count.min())
        if fewest < opts.min_tail_specimens:
            out.append(f"{where} the smallest cell has {fewest} specimens (< "
                       f"{opts.min_tail_specimens}): the tail (m, P_gr) is not identifiable; "
                       "design quantiles far below P_f = 1/n rest on its plausible range")
    if table.censored.any():
        out.append(f"{int(table.censored.sum())} specimens did not break (censored): only "
                   "the maximum-likelihood fit treats them exactly")
    if table.thickness_m is not None:
        b = table.thickness_m
        if b.max() > result.static.l0:
            out.append(f"thickness up to {b.max() * 1e6:.4g} um exceeds the static RVE size "
                       f"{result.static.l0 * 1e6:.4g} um: the model is two-dimensional "
                       "(damage through the thickness at once, Eq. 1) and may not hold")
        if b.max() > 1.01 * b.min():
            out.append(f"thickness varies ({b.min() * 1e6:.4g}-{b.max() * 1e6:.4g} um); the "
                       "two-dimensional model does not use it")
    ml = result.ml
    if ml is not None and ml.varied:
        ranges = ", ".join(f"{k} in [{v[0]:.3g}, {v[1]:.3g}]" for k, v in ml.varied.items())
        out.append(f"the uncertainty draws ({ml.method}) vary the fixed parameters over their "
                   f"plausible ranges where the data do not reject them: {ranges}")
    elif ml is None:
        out.append("no maximum-likelihood fit (--no-ml): the model file carries no "
                   "uncertainty, predictions have no interval")
    if ml is not None and ml.method == "observed information":
        out.append("the intervals come from the observed information (--bootstrap 0), a local "
                   "approximation: where the likelihood has kinks (sizes near the RVE size) "
                   "it can be several times too narrow; the bootstrap does not rely on it")
    return out
