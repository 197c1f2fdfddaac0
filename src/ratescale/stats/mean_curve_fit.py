"""The paper's fit: the mean size-effect curve (Eq. 9) at each strain rate, weighted least squares.

Le et al. 2018, "Comparison with rate-dependent weakest link model", made explicit (see
:mod:`ratescale.stats.calibrate` for the whole procedure): per (rate, size) cell the mean and
its standard error; at the lowest rate the static set (l0s, m0, P_gr0, mu_G0, delta_G0) from
the mean curve, weights 1/SE; above it, with the static set fixed, the fibre parameters of
that rate. Each rate starts from the paper's simplest model and frees a parameter only where
the data need it (a chi-square test at 5 %); what the data cannot identify is fixed by the
rules of :func:`ratescale.stats.parameter_space.fix_rule`, with its reason. The std curves
(Eq. 10) are predicted, not fitted. Parameters are optimised as logarithms
(:mod:`ratescale.stats.parameter_space`). No file I/O.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import optimize

from ratescale.errors import InputError
from ratescale.stats import likelihood as lk
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.fit_result import RateFit
from ratescale.stats.parameter_space import (
    L_INF,
    SLOTS,
    fix_rule,
    from_log,
    log_bounds,
    sd_from_curvature,
)
from ratescale.stats.strength_table import CellSummary, StrengthTable, summarise


def _mean_model(x, sizes, static: bool, l0s, bundle):
    p = from_log(x)
    return lk.moments(sizes, p, p.l0 if static else l0s, bundle)[0]


def _lsq(x0, free, lo, hi, sizes, mean, se, static, l0s, bundle):
    """Weighted least squares over the free slots; returns (x, jacobian over free, chi2)."""
    idx = np.flatnonzero(free)

    def resid(y):
        x = x0.copy()
        x[idx] = y
        return (_mean_model(x, sizes, static, l0s, bundle) - mean) / se

    y0 = np.clip(x0[idx], lo[idx] + 1e-9, hi[idx] - 1e-9)
    res = optimize.least_squares(resid, y0, bounds=(lo[idx], hi[idx]), method="trf",
                                 diff_step=1e-5, x_scale=1.0, max_nfev=400)
    x = x0.copy()
    x[idx] = res.x
    return x, res.jac, float(2.0 * res.cost)


def _log_se(jac: np.ndarray) -> np.ndarray:
    """Standard errors of the log parameters from the Jacobian of the standardised residuals.

    The covariance is (J^T J)^-1 through its eigen-decomposition (see
    :func:`~ratescale.stats.parameter_space.sd_from_curvature`); a column without any
    sensitivity gives an infinite one.
    """
    w, vec = np.linalg.eigh(jac.T @ jac)
    se = sd_from_curvature(w, vec)
    se[np.linalg.norm(jac, axis=0) < 1e-10] = np.inf
    return se


def _identify(x, free, fixed, sizes, mean, se, std, static, l0s, prev, lo, hi, opts, fit):
    """Fix non-identifiable slots one at a time (worst first), refitting after each."""
    jac, chi2 = fit["jac"], fit["chi2"]
    thr = opts.identifiability_threshold
    d_max = float(sizes.max())
    while free.any():
        idx = np.flatnonzero(free)
        s = _log_se(jac)
        at_bound = (np.abs(x[idx] - lo[idx]) < 1e-6) | (np.abs(x[idx] - hi[idx]) < 1e-6)
        score = np.where(at_bound, np.inf, s)
        if free[0] and math.exp(x[0]) >= d_max:
            score[idx == 0] = np.inf    # an RVE above every specimen: the curve ignores l0
        score[idx == 3] = -np.inf       # mu (the level) is always identified by the means
        if not np.any(score > thr):
            break
        j = int(np.argmax(score))
        k = int(idx[j])
        how = (f"log-parameter standard error {s[j]:.3g} > {thr:g}" if np.isfinite(s[j])
               else "the mean curve does not depend on it")
        if at_bound[j]:
            how = "the fit ran into its bound"
        x[k], fixed[SLOTS[k]] = fix_rule(k, x, static, prev, std, d_max, how, opts)
        free[k] = False
        if free.any():
            x, jac, chi2 = _lsq(x, free, lo, hi, sizes, mean, se, static, l0s,
                                opts.bundle_count)
    return x, jac, chi2


#: 95 % quantiles of chi-square with 1 and 2 degrees of freedom (likelihood-ratio tests).
_CHI2_95 = {1: 3.841458820694124, 2: 5.991464547107979}


def _test_l0(x, free, jac, chi2, lsq, prev, d_max: float, fixed: dict):
    """Step 2 of :func:`_fit_one_rate` (above the static rate): l0 very large, or else held at
    the previous rate's value, unless the data reject it. Returns (x, free, jac, chi2)."""
    y = x.copy()
    y[0] = math.log(L_INF)
    f2 = free.copy()
    f2[0] = False
    y, jac2, chi2b = lsq(y, f2)
    dchi2 = chi2b - chi2
    if dchi2 < _CHI2_95[1] or math.exp(x[0]) >= d_max:
        fixed["l0"] = (f"every specimen (D <= {d_max:.3g} m) is smaller than the RVE: l0 "
                       f"set very large ({L_INF:g} m), as the paper does (delta chi2 = "
                       f"{max(dchi2, 0.0):.2f} < {_CHI2_95[1]:.2f}, 5 % test)")
        return y, f2, jac2, chi2b
    if prev[0] < math.log(0.999 * L_INF):
        # "The RVE size is almost a constant for the relatively low strain rates": keep the
        # previous rate's l0 unless the data reject it. This also keeps ceil(n_b) = 1
        # where l0 barely exceeds l0s (a tiny excess would double m through Eq. 5).
        y = x.copy()
        y[0] = prev[0]
        y, jac2, chi2b = lsq(y, f2)
        dchi2 = chi2b - chi2
        if dchi2 < _CHI2_95[1]:
            fixed["l0"] = (f"held at the previous rate's value (the paper: nearly constant "
                           f"at low rates): freeing it improves chi2 by {max(dchi2, 0):.2f}"
                           f" < {_CHI2_95[1]:.2f} (5 % test)")
            return y, f2, jac2, chi2b
    return x, free, jac, chi2


def _test_q(x, free, jac, chi2, lsq, fixed: dict):
    """Step 3a (above the static rate): does the data need q to change from the previous
    rate? Returns (x, free, jac, chi2)."""
    f3 = free.copy()
    f3[4] = True
    y, jac3, chi2c = lsq(x.copy(), f3)
    gain = chi2 - chi2c
    if gain > _CHI2_95[1]:
        return y, f3, jac3, chi2c
    fixed["delta"] = (f"held at the previous rate's value: freeing q improves chi2 by "
                      f"{max(gain, 0.0):.2f} < {_CHI2_95[1]:.2f} (5 % test)")
    return x, free, jac, chi2


def _test_tail(x, free, jac, chi2, lsq, count, static: bool, tail_source: str,
               opts: FitOptions, fixed: dict):
    """Step 3b: does the data need the tail (m, P_gr)? Only cells that see low failure
    probabilities (>= min_tail_specimens specimens each) can say. Returns (x, free, jac,
    chi2)."""
    fewest = int(count.min())
    if fewest < opts.min_tail_specimens:
        for k in (1, 2):
            fixed[SLOTS[k]] = (f"tail not identifiable: a cell has only {fewest} specimens "
                               f"(< {opts.min_tail_specimens}), which see P_f down to about "
                               f"1/{fewest} only: fixed at {tail_source}")
        return x, free, jac, chi2
    f3 = free.copy()
    f3[1] = f3[2] = True
    y, jac3, chi2c = lsq(x.copy(), f3)
    gain = chi2 - chi2c
    if gain > _CHI2_95[2]:
        return y, f3, jac3, chi2c
    why = ("power-law tail too short to be determined (paper: above 7500/s)"
           if not static else "tail not identifiable from the mean curve")
    for k in (1, 2):
        fixed[SLOTS[k]] = (f"{why}: fixed at {tail_source}; freeing the tail improves "
                           f"chi2 by {max(gain, 0.0):.2f} < {_CHI2_95[2]:.2f} (5 % test)")
    return x, free, jac, chi2


def _fit_one_rate(sizes, mean, se, std, count, rate, static: bool, base, prev: np.ndarray,
                  starts: list[np.ndarray], opts: FitOptions) -> RateFit:
    """Fit one rate by forward selection from the paper's simplest model.

    1. Tail fixed (static: the priors; above: held at the previous rate), fit l0, mu and
       (static) delta from several starts.
    2. Above the static rate: "every specimen smaller than the RVE" (l0 -> L_INF) is kept
       unless the data reject it (likelihood-ratio / delta-chi^2 test at 5 %, 1 dof);
       otherwise l0 is held at the previous rate's value unless the data reject that.
    3. Above the static rate, q is freed only if that improves chi^2 significantly (5 %,
       1 dof); then the tail (m, P_gr) likewise (5 %, 2 dof).
    4. Any remaining parameter whose log has a standard error above the threshold is fixed
       by the rules of :func:`~ratescale.stats.parameter_space.fix_rule`, worst first,
       refitting after each.
    """
    l0s = None if static else base.l0
    lo, hi = log_bounds(static, sizes, mean, base)
    bundle = opts.bundle_count

    def lsq(y, free):
        return _lsq(y, free, lo, hi, sizes, mean, se, static, l0s, bundle)

    tail_value = ((math.log(opts.prior_m0), math.log(opts.prior_p_gr0)) if static
                  else (prev[1], prev[2]))
    tail_source = "the prior" if static else "the previous rate's value"
    # Static: l0s, mu0, delta0 free. Above: l0 and mu free, q and the tail held (step 3).
    free = np.array([True, False, False, True, static])
    best = None
    for x_start in starts:
        y = np.asarray(x_start, float).copy()
        y[1], y[2] = tail_value
        cand = lsq(y, free)
        if best is None or cand[2] < best[2]:
            best = cand
    x, jac, chi2 = best
    fixed: dict[str, str] = {}
    if not static:
        x, free, jac, chi2 = _test_l0(x, free, jac, chi2, lsq, prev, float(sizes.max()), fixed)
        x, free, jac, chi2 = _test_q(x, free, jac, chi2, lsq, fixed)
    x, free, jac, chi2 = _test_tail(x, free, jac, chi2, lsq, count, static, tail_source, opts,
                                    fixed)
    args = (sizes, mean, se, std, static, l0s, prev, lo, hi, opts)
    x, jac, chi2 = _identify(x, free, fixed, *args, {"jac": jac, "chi2": chi2})
    log_se = dict.fromkeys(SLOTS, float("nan"))
    if free.any():   # _identify has fixed some of ``free`` in place
        for k, v in zip(np.flatnonzero(free), _log_se(jac)):
            log_se[SLOTS[k]] = float(v)
    p = from_log(x)
    model_mean, model_std = lk.moments(sizes, p, p.l0 if static else l0s, bundle)
    return RateFit(rate=float(rate), params=p, log_se=log_se, fixed=fixed, sizes=sizes,
                   mean=mean, std=std, se=se, count=count, model_mean=model_mean,
                   model_std=model_std, chi2=float((((model_mean - mean) / se) ** 2).sum()))


def _static_starts(sizes, mean, std) -> list[np.ndarray]:
    mu = 1.05 * float(mean[0])
    delta = float(std[0])
    out = []
    for l0 in (0.3 * sizes[0], sizes[0], float(np.sqrt(sizes[0] * sizes[-1]))):
        out.append(np.log([l0, 30.0, 1e-3, mu, delta]))
    return out


def _rate_starts(prev: np.ndarray, sizes, mean) -> list[np.ndarray]:
    d_max = float(sizes.max())
    x = prev.copy()
    x[3] = math.log(float(mean[0]))
    out = []
    l0_prev = min(math.exp(prev[0]), d_max)
    for l0 in dict.fromkeys((l0_prev, math.sqrt(l0_prev * d_max), 2.0 * d_max)):
        y = x.copy()
        y[0] = math.log(l0)
        out.append(y)
    return out


def _select_cells(summary: CellSummary, opts: FitOptions) -> tuple[list, list[str]]:
    """Cells usable for the fit per rate, or an InputError saying what is missing."""
    notes: list[str] = []
    if summary.sizes.size < 2:
        raise InputError(
            f"only one specimen size ({summary.sizes[0]:.3g} m) in the data: the size effect "
            "needs at least 2 sizes (3 or more recommended); with one size only the mean and "
            "std per rate can be reported (ratescale campaign summary)")
    enough = summary.count >= opts.min_realizations
    short = [(r, s) for r in range(summary.rates.size) for s in range(summary.sizes.size)
             if 0 < summary.count[r, s] < opts.min_realizations]
    ok_rates = [summary.rates[r] for r in range(summary.rates.size) if enough[r].sum() >= 2]
    if short and not opts.skip_incomplete:
        listing = ", ".join(f"{summary.rates[r]:g}/s at {summary.sizes[s] * 1e6:g} um has "
                            f"{summary.count[r, s]}" for r, s in short[:8])
        more = f" (and {len(short) - 8} more)" if len(short) > 8 else ""
        can = (f"rates with >= 2 complete sizes: {', '.join(f'{r:g}' for r in ok_rates)} /s; "
               "rerun with --skip-incomplete (skip_incomplete=True) to fit those"
               if ok_rates else "no rate has two complete sizes yet; run more realizations")
        raise InputError(f"too few realizations for a standard error (need >= "
                         f"{opts.min_realizations} per size and rate): {listing}{more}; {can}")
    cells = []
    for r, rate in enumerate(summary.rates):
        use = enough[r]
        if use.sum() < 2:
            notes.append(f"rate {rate:g}/s skipped: fewer than 2 sizes with >= "
                         f"{opts.min_realizations} realizations")
            continue
        if (~use & (summary.count[r] > 0)).any():
            gone = summary.sizes[~use & (summary.count[r] > 0)]
            notes.append(f"rate {rate:g}/s: size(s) {', '.join(f'{d * 1e6:g}' for d in gone)}"
                         " um dropped (too few realizations)")
        se = summary.se[r, use].copy()
        floor = 1e-6 * summary.mean[r, use]
        if (se < floor).any():
            notes.append(f"rate {rate:g}/s: zero scatter at some sizes; standard error floored "
                         "at 1e-6 of the mean")
            se = np.maximum(se, floor)
        cells.append((float(rate), summary.sizes[use], summary.mean[r, use], se,
                      summary.std[r, use], summary.count[r, use]))
    if not cells:
        raise InputError(f"no strain rate has two sizes with >= {opts.min_realizations} "
                         "realizations each: nothing can be fitted; run more realizations")
    if cells[0][0] != summary.rates[0]:
        notes.append(f"the static set comes from {cells[0][0]:g}/s, the lowest rate with data")
    return cells, notes


def fit_mean_curves(table: StrengthTable, opts: FitOptions,
                    progress=None) -> tuple[tuple[RateFit, ...], list[str]]:
    """The paper's fit of ``table``: one :class:`RateFit` per usable rate, increasing (the
    first the static set), and notes on the cells it dropped or adjusted.

    ``progress(stage, done, total)`` is called with stage ``"mean-curve fit"`` after each
    rate (and once before the first). Raises :class:`InputError` where the cells do not allow
    a fit: a single size, too few realizations per cell (unless
    ``opts.skip_incomplete``), no rate with two usable sizes.
    """
    cells, notes = _select_cells(summarise(table), opts)
    fits: list[RateFit] = []
    prev = None
    base = None
    if progress is not None:
        progress("mean-curve fit", 0, len(cells))
    for rate, sizes, mean, se, std, count in cells:
        static = prev is None
        starts = _static_starts(sizes, mean, std) if static else _rate_starts(prev, sizes, mean)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            rf = _fit_one_rate(sizes, mean, se, std, count, rate, static, base, prev, starts,
                               opts)
        fits.append(rf)
        prev = np.log([rf.params.l0, rf.params.m, rf.params.p_gr, rf.params.mu,
                       rf.params.delta])
        if static:
            base = rf.params
        if progress is not None:
            progress("mean-curve fit", len(fits), len(cells))
    return tuple(fits), notes
