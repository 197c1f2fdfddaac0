"""Maximum-likelihood calibration over every specimen, and the uncertainty of the fit.

The sequence is that of the mean-curve fit (:mod:`ratescale.stats.mean_curve_fit`), which it
starts from: the static set first, then rate by rate with the static set fixed. A specimen that
broke at sigma contributes ``log pdf(sigma)``; one that did not break (right-censored: it
carried sigma and survived) contributes its survival probability, ``log(1 - P_f(sigma))``.

The uncertainty of the fit is a set of parameter draws; the prediction intervals of
:mod:`ratescale.stats.uncertainty` are percentiles over them:

* **bootstrap** (``FitOptions.bootstrap > 0``): specimens resampled within each
  (size, rate) cell, the whole sequence refitted;
* **observed information** (``bootstrap = 0``): Gaussian draws around the estimate with the
  inverse Hessian of the negative log-likelihood (Laplace approximation).

In both, a parameter that the data do not determine (fixed, with its reason in the fit
record) is not held at its fixed value: it is drawn log-uniformly from its plausible range
(:func:`plausible_ranges`) and kept only where the data do not reject it, by the
likelihood-ratio test at ``FitOptions.confidence`` with the other parameters refitted to the
data. The intervals then say what the
data cannot: a tail fixed at its prior makes the design quantiles' interval as wide as the
prior range, an RVE size known only to exceed the specimens makes a large part's interval
wide, while predictions the data do pin down stay narrow.

All parameters are logarithms of the five fibre slots (``parameter_space.SLOTS``). No file
I/O; the fit's record is :func:`ratescale.stats.fit_report.ml_dict`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import optimize, stats

from ratescale.stats import likelihood as lk
from ratescale.stats.fit_result import FitResult, MLFit
from ratescale.stats.parameter_space import (
    L_INF,
    SLOTS,
    fix_rule,
    from_log,
    log_bounds,
    parameter_key,
    sd_from_curvature,
)
from ratescale.stats.strength_table import StrengthTable

_LOG_L_INF = math.log(L_INF)
#: Tries per replicate and rate to draw fixed parameters that the data do not reject.
DRAW_TRIES = 4
#: Relative stopping tolerance of the replicates' and draws' refits (the point fit: 1e-10).
_REPLICATE_FTOL = 1e-7
#: Most specimens ``ratescale fit`` takes with the ML fit. Its time grows in proportion to
#: the specimens: with the defaults (20 bootstrap resamples, widened draws) about 10 s per
#: 10^5 and a minute per 10^6 on one core (benchmarks/bench_ml_fit.py), so 2-3 min and
#: 1.3 GB of memory at this cap.
MAX_ML_ROWS = 2_000_000


@dataclass(frozen=True)
class _Rows:
    """The specimens of one rate, grouped by size for the likelihood kernel."""

    sizes: np.ndarray       # unique sizes (m)
    inverse: np.ndarray     # row -> index into sizes
    strength: np.ndarray    # (Pa)
    censored: np.ndarray    # bool

    @classmethod
    def of(cls, table: StrengthTable, rate: float) -> "_Rows":
        sel = table.rate_per_s == rate
        sizes, inverse = np.unique(table.size_m[sel], return_inverse=True)
        return cls(sizes, inverse, table.strength_pa[sel], table.censored[sel])

    @property
    def size_per_row(self) -> np.ndarray:
        return self.sizes[self.inverse]

    @cached_property
    def cells(self):
        """Per size, the sorted strengths of the specimens that broke and of those that did
        not (for :func:`ratescale.stats.likelihood.summed_log_likelihood`); None where a
        strength is not positive and finite (then the per-row path)."""
        s = np.asarray(self.strength, dtype=float)
        if not np.all(np.isfinite(s) & (s > 0)):
            return None
        order = np.argsort(self.inverse, kind="stable")
        ends = np.searchsorted(self.inverse[order], np.arange(self.sizes.size + 1))
        cens = np.asarray(self.censored, bool)
        broken, censored = [], []
        for a, b in zip(ends[:-1], ends[1:]):
            rows = order[a:b]
            broken.append(np.sort(s[rows[~cens[rows]]]))
            censored.append(np.sort(s[rows[cens[rows]]]))
        return broken, censored


def log_likelihood(x, rows: _Rows, static: bool, l0s, bundle) -> np.ndarray:
    """Per-specimen log-likelihood at log parameters ``x``: log pdf, or log survival where
    the specimen did not break."""
    p = from_log(x)
    sp = lk.specimen_parameters(rows.sizes, p, p.l0 if static else l0s, bundle)
    spo = lk.SpecimenParameters(*(getattr(sp, f)[rows.inverse] for f in sp.__dataclass_fields__))
    ll = lk.log_pdf(rows.strength, spo)
    if rows.censored.any():
        ll = np.where(rows.censored, lk.log_sf(rows.strength, spo), ll)
    return ll


def _nll(x, rows: _Rows, static, l0s, bundle) -> float:
    """Negative log-likelihood (1e300 where a specimen has probability 0): the sum of
    :func:`log_likelihood`, evaluated cell by cell on the sorted strengths."""
    cells = rows.cells
    if cells is None:
        ll = log_likelihood(x, rows, static, l0s, bundle)
        if not np.all(np.isfinite(ll)):
            return 1e300
        return float(-ll.sum())
    p = from_log(x)
    sp = lk.specimen_parameters(rows.sizes, p, p.l0 if static else l0s, bundle)
    total = lk.summed_log_likelihood(sp, *cells)
    return float(-total) if np.isfinite(total) else 1e300


def _ml_rate(x0, free, rows: _Rows, static, l0s, bundle, lo, hi,
             ftol: float = 1e-10) -> tuple[np.ndarray, float]:
    """Minimise the negative log-likelihood over the free slots (L-BFGS-B in log parameters);
    ``ftol`` is the relative change of the objective at which it stops (at the replicates'
    tolerance also a gradient of 1e-3 per unit log parameter: moving a parameter by its
    standard error, ~0.05, then changes the log-likelihood by ~5e-5)."""
    idx = np.flatnonzero(free)

    def obj(y):
        x = x0.copy()
        x[idx] = y
        return _nll(x, rows, static, l0s, bundle)

    y0 = np.clip(x0[idx], lo[idx] + 1e-9, hi[idx] - 1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = optimize.minimize(obj, y0, method="L-BFGS-B", bounds=list(zip(lo[idx], hi[idx])),
                                options={"maxiter": 500, "ftol": ftol,
                                         "gtol": 1e-6 if ftol < _REPLICATE_FTOL else 1e-3})
    x = x0.copy()
    x[idx] = np.clip(res.x, lo[idx], hi[idx])
    return x, -float(res.fun)


def _hessian(x, idx, rows: _Rows, static, l0s, bundle, h=2e-3) -> np.ndarray:
    """Finite-difference Hessian of the negative log-likelihood over the slots ``idx``."""
    f = lambda y: _nll(y, rows, static, l0s, bundle)  # noqa: E731
    k = len(idx)
    hess = np.zeros((k, k))
    f0 = f(x)
    for a_, i in enumerate(idx):
        for b_, j in enumerate(idx[: a_ + 1]):
            def at(di, dj):
                y = x.copy()
                y[i] += di
                y[j] += dj
                return f(y)
            if i == j:
                v = (at(h, 0) - 2 * f0 + at(-h, 0)) / h**2
            else:
                v = (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4 * h * h)
            hess[a_, b_] = hess[b_, a_] = v
    return hess


def _ml_log_sd(x, free, rows: _Rows, static, l0s, bundle) -> np.ndarray:
    """Standard errors of the free log parameters from the observed information; very large
    along directions without curvature."""
    w, vec = np.linalg.eigh(_hessian(x, np.flatnonzero(free), rows, static, l0s, bundle))
    return sd_from_curvature(w, vec)


def _ml_bounds(rows: _Rows, static: bool, base):
    """The mean fit's bounds, with room for the very large RVE (l0 = L_INF)."""
    lo, hi = log_bounds(static, rows.sizes, rows.strength, base)
    lo[0] = min(lo[0], _LOG_L_INF)
    hi[0] = max(hi[0], _LOG_L_INF)
    return lo, hi


@dataclass(frozen=True)
class _Chain:
    """One pass of the rate-by-rate ML sequence."""

    xs: list        # log parameters per rate
    lls: list       # log-likelihood per rate
    fixed: list     # slot -> reason, per rate (slots fixed by the identifiability test)
    log_se: list    # slot -> observed-information SE of the log, per rate

    @property
    def log_likelihood(self) -> float:
        return float(sum(self.lls))


def _ml_all(table: StrengthTable, rates, starts, frees, opts, identify: bool,
            propose=None, ftol: float = 1e-10, progress=None, rows=None) -> _Chain:
    """ML rate by rate (static set first).

    With ``identify``, non-identifiable slots (observed-information standard error above the
    threshold, or at a bound) are fixed by the same rules as the mean-curve fit; ``frees`` is
    updated in place. ``propose(i, x0, free)`` may replace the start (and so the fixed values)
    of rate ``i``: the widened bootstrap draws the fixed parameters there. ``ftol``: see
    :func:`_ml_rate` (the replicates stop at 1e-7: 1e-4 in a log-likelihood of ~1e3, a
    hundredth of a standard error in the parameters). ``progress(done, total)``, if given, is
    called before the first rate and after each. ``rows``: ``table``'s :class:`_Rows` per
    rate, if already built (their cached cells are then shared across calls).
    """
    per_rate = rows if rows is not None else [_Rows.of(table, r) for r in rates]
    xs, lls, fixed_all, ses = [], [], [], []
    if progress is not None:
        progress(0, len(rates))
    l0s = None
    base = None
    for i, rate in enumerate(rates):
        rows = per_rate[i]
        static = i == 0
        lo, hi = _ml_bounds(rows, static, base)
        free = frees[i]
        x0 = np.array(starts[i], dtype=float)
        if not static:
            # Slots fixed above the static rate are "held at the previous rate's value": take
            # that value from this (ML) fit, not from the mean-curve fit.
            for k in np.flatnonzero(~free):
                if not (k == 0 and x0[0] >= _LOG_L_INF):
                    x0[k] = xs[-1][k]
        if propose is not None:
            x0 = propose(i, x0, free)
        x, ll = _ml_rate(x0, free, rows, static, l0s, opts.bundle_count, lo, hi, ftol)
        fixed = {}
        while identify and free.sum() > 1:
            idx = np.flatnonzero(free)
            sd = _ml_log_sd(x, free, rows, static, l0s, opts.bundle_count)
            at_bound = (np.abs(x[idx] - lo[idx]) < 1e-6) | (np.abs(x[idx] - hi[idx]) < 1e-6)
            score = np.where(at_bound, np.inf, sd)
            score[idx == 3] = -np.inf
            if not np.any(score > opts.identifiability_threshold):
                break
            j = int(np.argmax(score))
            k = int(idx[j])
            how = "the fit ran into its bound" if at_bound[j] else \
                f"log-parameter standard error {sd[j]:.3g} > {opts.identifiability_threshold:g}"
            smallest = rows.strength[rows.size_per_row == rows.sizes[0]]
            x[k], fixed[SLOTS[k]] = fix_rule(k, x, static, xs[-1] if xs else None,
                                             [float(np.std(smallest, ddof=1))],
                                             float(rows.sizes.max()), how, opts)
            free[k] = False
            x, ll = _ml_rate(x, free, rows, static, l0s, opts.bundle_count, lo, hi)
        se = dict.fromkeys(SLOTS, float("nan"))
        if identify and free.any():
            sd = _ml_log_sd(x, free, rows, static, l0s, opts.bundle_count)
            se.update({SLOTS[k]: float(v) for k, v in zip(np.flatnonzero(free), sd)})
        xs.append(x)
        lls.append(ll)
        fixed_all.append(fixed)
        ses.append(se)
        if static:
            l0s = math.exp(x[0])
            base = from_log(x)
        if progress is not None:
            progress(i + 1, len(rates))
    return _Chain(xs, lls, fixed_all, ses)


# --------------------------------------------------------------------------------------------
# What the data do not determine: plausible ranges, and draws over them
# --------------------------------------------------------------------------------------------
def plausible_ranges(table: StrengthTable, rates, xs, frees, opts, rows=None) -> list[dict]:
    """Per rate, slot index -> (low, high) log range of each fixed slot.

    * a tail parameter (m, P_gr; at the static rate its prior, above it the value held from
      the previous rate): [v / factor, v * factor] around its fixed value v
      (``tail_m_factor`` = 2, ``tail_p_gr_factor`` = 10), within the fit's bounds;
    * an RVE set very large (every specimen smaller): [largest size, L_INF];
    * any other fixed slot: the fit's bounds at that rate (the plausibility bounds of
      :func:`ratescale.stats.parameter_space.log_bounds`).

    ``rows``: ``table``'s :class:`_Rows` per rate, if already built.
    """
    per_rate = rows if rows is not None else [_Rows.of(table, r) for r in rates]
    out = []
    base = None
    for i, rate in enumerate(rates):
        rows = per_rate[i]
        static = i == 0
        lo, hi = _ml_bounds(rows, static, base)
        ranges = {}
        for k in np.flatnonzero(~frees[i]):
            v = float(xs[i][k])
            if k in (1, 2):
                f = math.log(opts.tail_m_factor if k == 1 else opts.tail_p_gr_factor)
                ranges[int(k)] = (max(v - f, float(lo[k])), min(v + f, float(hi[k])))
            elif k == 0 and v >= _LOG_L_INF - 1e-9:
                ranges[0] = (math.log(float(rows.sizes.max())), _LOG_L_INF)
            else:
                ranges[int(k)] = (float(lo[k]), float(hi[k]))
        out.append({k: r for k, r in ranges.items() if r[1] > r[0]})
        if static:
            base = from_log(xs[0])
    return out


class _Proposal:
    """Draws, for one bootstrap replicate, of the fixed slots over their plausible ranges.

    A draw is kept when the ORIGINAL data do not reject it: the rate is refitted with the
    drawn values held (conditional on the static set drawn for this replicate) and the drop
    of its log-likelihood below the point fit's must stay within the likelihood-ratio limit
    chi2(confidence, number of drawn slots) / 2. Otherwise it is drawn again, at most
    ``DRAW_TRIES`` times, then the fixed values are kept.
    """

    def __init__(self, table, rates, chain: _Chain, ranges, opts, rng, rows=None):
        # ``rows``: the table's _Rows per rate, shared by the replicates (sorted once)
        self.rows = rows if rows is not None else [_Rows.of(table, r) for r in rates]
        self.chain, self.ranges, self.opts, self.rng = chain, ranges, opts, rng
        self.l0s = math.exp(chain.xs[0][0])
        self.base = from_log(chain.xs[0])
        self.rejected = 0

    def __call__(self, i: int, x0: np.ndarray, free: np.ndarray) -> np.ndarray:
        r = self.ranges[i]
        if not r:
            return x0
        static = i == 0
        rows = self.rows[i]
        lo, hi = _ml_bounds(rows, static, None if static else self.base)
        idx = list(r)
        a, b = np.array([r[k][0] for k in idx]), np.array([r[k][1] for k in idx])
        limit = 0.5 * stats.chi2.ppf(self.opts.confidence, len(idx))
        for _ in range(DRAW_TRIES):
            y = x0.copy()
            y[idx] = self.rng.uniform(a, b)
            yo, llo = _ml_rate(y, free, rows, static, None if static else self.l0s,
                               self.opts.bundle_count, lo, hi, ftol=_REPLICATE_FTOL)
            if self.chain.lls[i] - llo <= limit:
                if static:
                    self.l0s, self.base = math.exp(yo[0]), from_log(yo)
                return yo
        self.rejected += 1
        return x0


def _laplace_draws(table, rates, chain: _Chain, frees, ranges, opts, rng,
                   progress=None, rows=None) -> np.ndarray:
    """Observed-information draws (count, R, 5) of the log parameters.

    The fixed slots take ``min(count, 20)`` settings drawn as in the bootstrap (plausible
    ranges, likelihood-ratio test, free slots refitted on the data); every draw adds to one
    setting's free slots a Gaussian with the inverse observed information at the estimate
    (per rate; the rates' free slots independent). ``progress(done, total)`` after each
    setting. ``rows``: ``table``'s :class:`_Rows` per rate, if already built.
    """
    per_rate = rows if rows is not None else [_Rows.of(table, r) for r in rates]
    count = opts.covariance_draws
    settings = [chain.xs]
    if any(ranges):
        settings = []
        for k in range(min(count, 20)):
            if progress is not None:
                progress(k, min(count, 20))
            settings.append(_ml_all(table, rates, chain.xs, frees, opts, identify=False,
                                    propose=_Proposal(table, rates, chain, ranges, opts, rng,
                                                      per_rate),
                                    ftol=_REPLICATE_FTOL, rows=per_rate).xs)
        if progress is not None:
            progress(len(settings), len(settings))
    out = np.array(settings)[np.arange(count) % len(settings)]         # (count, R, 5)
    l0s = math.exp(chain.xs[0][0])
    for i, rate in enumerate(rates):
        rows = per_rate[i]
        static = i == 0
        lo, hi = _ml_bounds(rows, static, None if static else from_log(chain.xs[0]))
        f_idx = np.flatnonzero(frees[i])
        w, vec = np.linalg.eigh(_hessian(np.asarray(chain.xs[i], float), f_idx, rows, static,
                                         None if static else l0s, opts.bundle_count))
        w = np.maximum(w, 1e-12 * max(float(np.abs(w).max()), 1e-300))
        z = rng.standard_normal((count, f_idx.size)) / np.sqrt(w)
        out[:, i, f_idx] = np.clip(out[:, i, f_idx] + z @ vec.T, lo[f_idx], hi[f_idx])
    return out


# --------------------------------------------------------------------------------------------
# The fit
# --------------------------------------------------------------------------------------------
def fit_maximum_likelihood(table: StrengthTable, mean_fit: FitResult,
                           rng: np.random.Generator, progress=None) -> MLFit:
    """Maximum-likelihood fit over every specimen, started from the mean-curve fit.

    The free parameters are those of the mean-curve fit plus delta (the spread of the
    specimens identifies it even where the mean curve does not); an l0 set very large stays
    so. Uncertainty: ``mean_fit.options.bootstrap`` resamples of the specimens within each
    (size, rate) cell, each refitted from the point estimate, or observed-information draws
    when that is 0; both widened over the plausible ranges of the fixed parameters (module
    docstring) unless ``options.widen`` is False.

    ``progress(stage, done, total)``, if given, is called as the work advances: stage
    ``"maximum likelihood"`` (rates), ``"bootstrap"`` (resamples) or
    ``"observed information"`` (settings of the fixed parameters); never any I/O here.
    """
    opts = mean_fit.options
    report = (lambda stage: None) if progress is None else \
        (lambda stage: lambda done, total: progress(stage, done, total))
    rates = mean_fit.rates
    starts, frees = [], []
    for rf in mean_fit.rate_fits:
        starts.append(np.log([rf.params.l0, rf.params.m, rf.params.p_gr, rf.params.mu,
                              rf.params.delta]))
        free = np.array([s not in rf.fixed for s in SLOTS])
        # The spread of the realizations identifies delta and the RVE size even where the
        # mean curve does not; an RVE larger than every specimen stays so.
        free[4] = True
        free[0] = not ("l0" in rf.fixed and rf.params.l0 >= L_INF)
        frees.append(free)
    # The table's rows per rate, built (and their cells sorted) once for the point fit, the
    # plausible ranges, the proposals and the observed-information draws; the bootstrap
    # subsets build their own.
    rows = [_Rows.of(table, r) for r in rates]
    chain = _ml_all(table, rates, starts, frees, opts, identify=True,
                    progress=report("maximum likelihood"), rows=rows)
    xs = chain.xs
    ranges = (plausible_ranges(table, rates, xs, frees, opts, rows) if opts.widen
              else [{} for _ in rates])
    interval: dict = {}
    log_sd: dict = {}
    failures = rejected = 0
    if opts.bootstrap > 0:
        method = "bootstrap"
        groups = _cell_rows(table)
        draws = []
        step = report("bootstrap")
        for b in range(opts.bootstrap):
            if step is not None:
                step(b, opts.bootstrap)
            pick = np.concatenate([g[rng.integers(0, g.size, g.size)] for g in groups])
            propose = (_Proposal(table, rates, chain, ranges, opts, rng, rows)
                       if any(ranges) else None)
            boot = _ml_all(table.subset(pick), rates, xs, frees, opts, identify=False,
                           propose=propose, ftol=_REPLICATE_FTOL)
            rejected += propose.rejected if propose else 0
            if not np.isfinite(boot.log_likelihood):
                failures += 1
                continue
            draws.append(_model_log_values(boot.xs))
        if step is not None:
            step(opts.bootstrap, opts.bootstrap)
        d = np.array(draws) if draws else None                    # (B, R, 5)
        if draws:
            a = 0.5 * (1.0 - opts.confidence)
            q = np.quantile(d, [a, 1.0 - a], axis=0)              # (2, R, 5)
            sd = d.std(axis=0, ddof=1) if len(draws) > 1 else np.full(d.shape[1:], np.nan)
            for k in range(len(SLOTS)):
                for i in range(len(rates)):
                    key = parameter_key(i, k, rates)
                    interval[key] = [float(np.exp(q[0, i, k])), float(np.exp(q[1, i, k]))] \
                        if frees[i][k] else [None, None]
                    log_sd[key] = float(sd[i, k]) if np.isfinite(sd[i, k]) else None
    else:
        method = "observed information"
        d = np.array([_model_log_values(x) for x in
                      _laplace_draws(table, rates, chain, frees, ranges, opts, rng,
                                     report("observed information"), rows)])
    varied = {parameter_key(i, k, rates): [float(v) for v in _range_values(i, k, r, xs)]
              for i, rr in enumerate(ranges) for k, r in rr.items()}
    return MLFit(rates=rates, params=tuple(from_log(x) for x in xs),
                 free=tuple(tuple(bool(v) for v in f) for f in frees),
                 log_likelihood=chain.log_likelihood, bootstrap=opts.bootstrap,
                 confidence=opts.confidence, interval=interval, log_sd=log_sd,
                 failures=failures, fixed=tuple(chain.fixed), log_se=tuple(chain.log_se),
                 draws=None if d is None else np.exp(d), method=method, varied=varied,
                 rejected=rejected)


def _cell_rows(table: StrengthTable) -> list[np.ndarray]:
    """Row indices of each (size, rate) cell, increasing, the cells in the order of their
    first row: the bootstrap's resampling groups (the order fixes which random numbers go
    to which cell, so it is that of the per-row grouping this replaces)."""
    _, first, inverse = np.unique(np.stack([table.size_m, table.rate_per_s]), axis=1,
                                  return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    ends = np.cumsum(np.bincount(inverse, minlength=first.size))
    rows = np.split(order, ends[:-1])
    return [rows[c] for c in np.argsort(first)]


def _range_values(i, k, r, xs) -> tuple[float, float]:
    """A log range of slot k at rate i in model-file terms (ratios to the static set above)."""
    shift = 0.0 if i == 0 or k == 0 else float(xs[0][k])
    return math.exp(r[0] - shift), math.exp(r[1] - shift)


def _model_log_values(xs) -> np.ndarray:
    """Logs of the model-file quantities: static set, then ratios to it (shape (R, 5))."""
    x = np.array(xs)
    out = x.copy()
    out[1:, 1:] = x[1:, 1:] - x[0, 1:]
    return out
