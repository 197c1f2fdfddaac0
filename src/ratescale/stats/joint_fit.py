"""One joint calibration over every rate, and prediction intervals that include model-form error.

Where :mod:`ratescale.stats.calibrate` fits the rates one after another (static set first, each
later rate with the earlier ones fixed and parameters freed by significance tests), this module
fits ONE parameter vector to all specimens of all rates at once: the static set and smooth
monotone rate functions of log10(rate) with two parameters each (a hinge for l0, p, q, f, g;
a power law for the chain length l_d of the "chains" structure), in one of the structures of
:mod:`ratescale.stats.joint_model`. :func:`presets` names the variants compared by
``benchmarks/heldout_variants.py``; ``presets()["chains"]`` is the recommended one. The
objective is either

* ``"wls"``: weighted least squares of the cell means and the cell stds,
  sum_cells [(mean_model - mean)/se]^2 + w_s^2 [(std_model - std)/se_std]^2,
  se = std/sqrt(n), se_std = std/sqrt(2(n - 1)) (normal-theory sampling errors), or
* ``"ml"``: the log-likelihood of every specimen (broken: log pdf; censored: log sf).

Both are functions of the cell summaries or of the sorted strengths of each cell only, and the
cells are taken in sorted (rate, size) order, so the fit does not depend on the order of the
rows or of the rates (``tests/stats/test_joint_fit.py``; the strengths of each cell are sorted
before anything is summed, so the result is the same to the last bit). It is started from
several points (a small grid over l0s, l_d or the rate corners) by WLS and the best end point
polished; the ML fit is maximised from the best ``ml_starts`` WLS end points.

:func:`profile_l0s` gives the profile-likelihood (or profile chi-square) interval of l0s.

Prediction intervals (:func:`predict_with_intervals`) combine, in log space,

1. the parameter uncertainty (delta method: inverse Gauss-Newton scaled by chi2/dof where
   that exceeds 1, or the inverse observed information; parameters on a bound held; at most
   a variance of 1 in log, a factor e, where the data leave a direction flat),
2. the sampling error of the predicted cell statistic for the test count n (a prediction
   interval for the cell mean std/sqrt(n), for the std 1/sqrt(2(n - 1)) in log),
3. the **model-form error measured out of sample**: the fit is repeated without the largest
   training size and its log-errors at that size (minus their sampling variance and the
   reduced fit's own parameter variance, which item 1 covers) are pooled
   over the nearest rates (a rate band); the variance is scaled by (k / k_1)^2, k the
   extrapolation distance in doublings of size beyond the largest training size (k_1 the
   distance of the left-out size), a linear drift of the error with distance. Interpolation
   (k = 0) adds none.

:func:`held_out_joint` returns the same :class:`~ratescale.stats.holdout.HeldOutCheck` as
:func:`ratescale.stats.holdout.held_out_check`, so both are judged by one table.

SI units (m, Pa, 1/s). No I/O.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import optimize, stats

from ratescale.errors import InputError
from ratescale.stats.holdout import rows_of_sizes
from ratescale.stats.joint_model import JointModel, Structure
from ratescale.stats.uncertainty import PARAM_LOG_VAR_CAP, JointUncertainty, ModelFormError

__all__ = ["JointOptions", "JointData", "JointFit", "joint_fit", "presets", "profile_l0s",
           "ModelFormError", "model_form_error", "predict_with_intervals", "held_out_joint",
           "held_out_calibrated", "ChainsFit", "calibrate_joint", "JOINT_STRUCTURES"]


# --------------------------------------------------------------------------------------------
# Options and data
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointOptions:
    """Choices of the joint calibration.

    Attributes
    ----------
    structure : Structure
        Model structure (``"paper"``, ``"field"``, ``"chains"``), tail treatment, field.
    objective : {"wls", "ml"}
    std_weight : float
        WLS weight w_s of the std residuals (0: means only, the paper's objective).
    model_floor : float
        WLS: relative floor added in quadrature to the standard errors of the means and stds
        (a model-form tolerance that keeps the fit from chasing the tightest cells); 0: none.
    min_realizations : int
        Fewest specimens per (rate, size) cell to use it.
    max_starts : int
        Most starting points tried (the best end point is polished).
    max_nfev : int
        Function evaluations per WLS start (the polish takes up to 4x).
    confidence : float
        Level of the profile interval and of the prediction intervals.
    band_rates : int
        Model-form error: the rates pooled per band (each rate with its nearest in log rate).
    ml_starts : int
        ML: the best WLS end points the likelihood is maximised from.
    """

    structure: Structure = field(default_factory=Structure)
    objective: str = "wls"
    std_weight: float = 1.0
    model_floor: float = 0.0
    min_realizations: int = 5
    max_starts: int = 8
    max_nfev: int = 150
    confidence: float = 0.95
    band_rates: int = 3
    ml_starts: int = 2

    def __post_init__(self):
        if self.objective not in ("wls", "ml"):
            raise InputError(f"objective={self.objective!r}: allowed 'wls', 'ml'")
        if self.std_weight < 0 or self.model_floor < 0:
            raise InputError("std_weight and model_floor must be >= 0")
        if not 0 < self.confidence < 1:
            raise InputError("confidence must be in (0, 1)")


@dataclass(frozen=True)
class JointData:
    """The cells of a table, sorted by rate then size; strengths sorted within each cell."""

    rates: np.ndarray               # (R,)
    sizes: tuple                    # R arrays of the sizes used at each rate
    count: tuple
    mean: tuple
    std: tuple
    broken: tuple                   # R lists (per size) of ascending broken strengths
    censored: tuple

    @classmethod
    def from_table(cls, table, min_realizations: int = 5, min_sizes: int = 2) -> "JointData":
        size = np.asarray(table.size_m, float)
        rate = np.asarray(table.rate_per_s, float)
        strength = np.asarray(table.strength_pa, float)
        cens = np.asarray(table.censored, bool)
        rates, sizes, count, mean, std, brk, cen = [], [], [], [], [], [], []
        for r in np.unique(rate):
            at_r = rate == r
            ss, cc, mm, sd, bb, ce = [], [], [], [], [], []
            for d in np.unique(size[at_r]):
                at = at_r & (size == d)
                order = np.lexsort((cens[at], strength[at]))     # sorted: order-free sums
                x = strength[at][order]
                if x.size < min_realizations:
                    continue
                ss.append(d)
                cc.append(x.size)
                mm.append(x.mean())
                sd.append(x.std(ddof=1))
                bb.append(x[~cens[at][order]])
                ce.append(x[cens[at][order]])
            if len(ss) >= 1:
                rates.append(r)
                sizes.append(np.array(ss))
                count.append(np.array(cc))
                mean.append(np.array(mm))
                std.append(np.array(sd))
                brk.append(bb)
                cen.append(ce)
        if not rates:
            raise InputError(f"no (rate, size) cell has {min_realizations} specimens")
        if len({float(d) for s in sizes for d in s}) < min_sizes:
            raise InputError("the joint fit needs at least two specimen sizes")
        return cls(np.array(rates), tuple(sizes), tuple(count), tuple(mean), tuple(std),
                   tuple(brk), tuple(cen))

    @property
    def x_ref(self) -> float:
        return math.log10(float(self.rates[0]))

    @property
    def all_sizes(self) -> np.ndarray:
        return np.unique(np.concatenate(self.sizes))

    def se(self, i):
        return self.std[i] / np.sqrt(self.count[i])

    def std_se(self, i):
        return self.std[i] / np.sqrt(2.0 * (self.count[i] - 1))


def presets() -> dict:
    """The named variants the held-out benchmark compares (name -> JointOptions).

    ``chains`` is the recommended default (see ``benchmarks/heldout_variants.py``): the
    bundle-of-chains structure with the field part over the cracks' bands
    (``field_average="crack_band"``, ``benchmarks/chains_std_variants.py``), one rate function
    (the chain length l_d, a power law of the rate) and the static set, kappa fitted, WLS of
    means and stds. ``chains-specimen`` is the same with the field part over the whole
    specimen, for comparison.
    """
    pq = ("p", "q")
    return {
        "paper": JointOptions(Structure("paper", core_functions=pq, kappa=1.0)),
        "paper-ml": JointOptions(Structure("paper", core_functions=pq, kappa=1.0),
                                 objective="ml"),
        "paper-means": JointOptions(Structure("paper", core_functions=pq, kappa=1.0),
                                    std_weight=0.0),
        "field": JointOptions(Structure("field", core_functions=pq, kappa=1.0)),
        "field-ml": JointOptions(Structure("field", core_functions=pq, kappa=1.0),
                                 objective="ml"),
        "chains-pq": JointOptions(Structure("chains", core_functions=pq, kappa=1.0)),
        "chains": JointOptions(Structure("chains")),
        "chains-specimen": JointOptions(Structure("chains", field_average="specimen")),
        "chains-ml": JointOptions(Structure("chains"), objective="ml"),
        "chains-means": JointOptions(Structure("chains", kappa=1.0), std_weight=0.0),
        "chains-tail": JointOptions(Structure("chains", tail="static")),
    }


# --------------------------------------------------------------------------------------------
# Objective
# --------------------------------------------------------------------------------------------
def _residuals(model: JointModel, data: JointData, opts: JointOptions) -> np.ndarray:
    out = []
    for i, rate in enumerate(data.rates):
        m, s = model.moments(data.sizes[i], float(rate))
        fl = opts.model_floor
        se = np.hypot(data.se(i), fl * data.mean[i])
        sse = np.hypot(data.std_se(i), fl * data.std[i])
        out.append((m - data.mean[i]) / se)
        if opts.std_weight > 0:
            out.append(opts.std_weight * (s - data.std[i]) / sse)
    r = np.concatenate(out)
    return np.where(np.isfinite(r), r, 1e6)


def _neg_log_likelihood(model: JointModel, data: JointData) -> float:
    total = 0.0
    for i, rate in enumerate(data.rates):
        cd = model.cell(data.sizes[i], float(rate))
        total += cd.log_likelihood(data.broken[i], data.censored[i])
    return -total if np.isfinite(total) else 1e300


def _objective_value(model, data, opts) -> float:
    """chi-square (WLS) or -2 log L (ML): the quantity a profile compares."""
    if opts.objective == "wls":
        return float(np.sum(_residuals(model, data, opts) ** 2))
    return 2.0 * _neg_log_likelihood(model, data)


# --------------------------------------------------------------------------------------------
# Starting points and the fit
# --------------------------------------------------------------------------------------------
def _starts(structure: Structure, data: JointData, lo, hi) -> list[np.ndarray]:
    """Deterministic starting points from the cell summaries (sorted, so order-free)."""
    names = structure.names
    d = data.all_sizes
    d_min, d_max = float(d[0]), float(d[-1])
    m0 = float(data.mean[0][0])             # static mean at the smallest size
    s0 = float(data.std[0][0])
    x_max = math.log10(float(data.rates[-1]))
    base = {"ln_mu0": math.log(1.25 * m0), "ln_delta0": math.log(s0),
            "ln_m0": math.log(structure.prior_m0), "ln_p_gr0": math.log(structure.prior_p_gr0),
            "a_l": 1.5, "c_l": x_max - 1.0, "b_d": 0.7,
            "a_p": 0.15, "c_p": x_max - 1.0, "a_q": 0.0, "c_q": x_max - 1.0,
            "a_f": 0.0, "c_f": x_max - 1.0, "a_g": 0.0, "c_g": x_max - 1.0, "ln_kappa": 0.0}
    grid = {"ln_l0s": [math.log(0.25 * d_min), math.log(0.5 * d_min)],
            "ln_ld4": [math.log(2.0 * d_min), math.log(0.5 * d_max)],
            "c_l": [x_max - 1.5, x_max - 0.5],
            "c_p": [x_max - 2.0, x_max - 0.5]}
    keys = [k for k in grid if k in names]
    out = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        v = dict(base)
        v.update(dict(zip(keys, combo)))
        x = np.array([v.get(n, 0.0) for n in names])
        out.append(np.clip(x, lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo)))
    return out


@dataclass(frozen=True)
class JointFit:
    """The result of :func:`joint_fit`."""

    model: JointModel
    options: JointOptions
    data: JointData
    objective: float                 # chi2 (WLS) or -2 log L (ML) at the optimum
    n_points: int                    # residuals (WLS) or specimens (ML)
    covariance: np.ndarray           # of the parameter vector (scaled, see module docstring)
    seconds: float
    starts_tried: int
    start_objectives: tuple

    @property
    def names(self):
        return self.model.structure.names

    @property
    def dof(self) -> int:
        return max(self.n_points - len(self.names), 1)

    def parameters(self) -> dict:
        """Parameter name -> (value, standard error) in the fitted (log / decade) scale."""
        se = np.sqrt(np.maximum(np.diag(self.covariance), 0.0))
        return {n: (float(v), float(s)) for n, v, s in zip(self.names, self.model.x, se)}

    def summary(self) -> dict:
        m = self.model
        out = {"variant": m.structure.variant, "objective": self.options.objective,
               "std_weight": self.options.std_weight, "tail": m.structure.tail,
               "kappa": m.kappa, "value": self.objective, "points": self.n_points,
               "parameters": len(self.names), "seconds": self.seconds,
               "l0s_m": m.l0s, "starts": self.starts_tried,
               "x": {n: float(v) for n, v in zip(self.names, m.x)},
               "rate_functions": m.rate_functions(self.data.rates)}
        return out


def _fit_from(x0, free, structure, data, opts, lo, hi, max_nfev, x_ref):
    idx = np.flatnonzero(free)

    def build(y):
        x = x0.copy()
        x[idx] = y
        return JointModel(structure, x, x_ref)

    y0 = np.clip(x0[idx], lo[idx] + 1e-9, hi[idx] - 1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if opts.objective == "wls":
            res = optimize.least_squares(lambda y: _residuals(build(y), data, opts), y0,
                                         bounds=(lo[idx], hi[idx]), method="trf",
                                         diff_step=1e-4, x_scale=1.0, max_nfev=max_nfev)
            y, val = res.x, float(2.0 * res.cost)
        else:
            res = optimize.minimize(lambda y: _neg_log_likelihood(build(y), data), y0,
                                    method="L-BFGS-B", bounds=list(zip(lo[idx], hi[idx])),
                                    options={"maxfun": max_nfev * (len(idx) + 1),
                                             "ftol": 1e-12, "gtol": 1e-6, "eps": 1e-5})
            y, val = res.x, float(2.0 * res.fun)
    x = x0.copy()
    x[idx] = y
    return x, val


def _covariance(model: JointModel, data: JointData, opts: JointOptions, lo, hi,
                n_points: int, value: float, use: np.ndarray) -> np.ndarray:
    """Covariance of the parameters ``use``: (J^T J)^-1 chi2/dof (WLS) or the inverse
    observed information (ML), from finite differences; eigenvalues floored so a flat
    direction gets a huge, finite variance."""
    full = model.x
    idx = np.flatnonzero(use)
    k = idx.size

    class _Sub:
        def __init__(self, y):
            self.x = full.copy()
            self.x[idx] = y

    def at(y):
        return JointModel(model.structure, _Sub(y).x, model.x_ref)

    x = full[idx]
    h = (1e-4 if opts.objective == "wls" else 2e-3) * np.maximum(1.0, np.abs(x))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if opts.objective == "wls":
            r0 = _residuals(model, data, opts)
            jac = np.empty((r0.size, k))
            for j in range(k):
                xp = x.copy()
                xp[j] += h[j]
                jac[:, j] = (_residuals(at(xp), data, opts) - r0) / h[j]
            curv = jac.T @ jac
            scale = max(value / max(n_points - k, 1), 1.0)
        else:
            def f(xx):
                return _neg_log_likelihood(at(xx), data)
            curv = np.empty((k, k))
            f0 = f(x)
            for a in range(k):
                for b in range(a, k):
                    ea = np.zeros(k)
                    eb = np.zeros(k)
                    ea[a], eb[b] = h[a], h[b]
                    val = (f(x + ea + eb) - f(x + ea - eb) - f(x - ea + eb) + f(x - ea - eb)) \
                        / (4 * h[a] * h[b]) if a != b else (f(x + ea) - 2 * f0 + f(x - ea)) \
                        / h[a] ** 2
                    curv[a, b] = curv[b, a] = val
            scale = 1.0
    w, vec = np.linalg.eigh(0.5 * (curv + curv.T))
    floor = 1e-10 * max(float(np.abs(w).max()), 1e-300)
    cov = (vec / np.maximum(w, floor)[None, :]) @ vec.T
    return cov * scale


def joint_fit(table, options: JointOptions | None = None, *, fixed: dict | None = None,
              start: np.ndarray | None = None, covariance: bool = True) -> JointFit:
    """Fit the joint model to every rate of ``table`` at once (see the module docstring).

    ``fixed``: parameter name -> value held (e.g. ``{"ln_l0s": ...}`` for a profile);
    ``start``: one starting vector instead of the grid (the profile's warm start).
    """
    t0 = time.perf_counter()
    opts = options or JointOptions()
    data = table if isinstance(table, JointData) else JointData.from_table(
        table, opts.min_realizations)
    structure = opts.structure
    names = structure.names
    d = data.all_sizes
    x_ref = data.x_ref
    level = float(np.median(np.concatenate(data.mean)))
    lo, hi = structure.bounds(x_ref, math.log10(float(data.rates[-1])), float(d[0]),
                              float(d[-1]), level)
    free = np.ones(len(names), bool)
    starts = [np.asarray(start, float).copy()] if start is not None else _starts(
        structure, data, lo, hi)[: opts.max_starts]
    for n, v in (fixed or {}).items():
        j = names.index(n)
        free[j] = False
        for s in starts:
            s[j] = v
    # WLS from every start (cheap); the ML fit starts from the best WLS end points (from
    # a given warm start directly).
    wls = opts if opts.objective == "wls" else replace(opts, objective="wls")
    if start is not None and opts.objective == "ml":
        results = [(starts[0], _objective_value(JointModel(structure, starts[0], x_ref), data,
                                                wls))]
    else:
        results = [_fit_from(s, free, structure, data, wls, lo, hi, opts.max_nfev, x_ref)
                   for s in starts]
    start_values = tuple(v for _, v in results)
    ranked = sorted(results, key=lambda r: (r[1], tuple(r[0])))
    if opts.objective == "wls":
        best = ranked[0]
        x, val = _fit_from(best[0], free, structure, data, opts, lo, hi, 4 * opts.max_nfev,
                           x_ref)
        if val > best[1]:
            x, val = best
    else:
        polished = [_fit_from(r[0], free, structure, data, opts, lo, hi, 2 * opts.max_nfev,
                              x_ref) for r in ranked[:opts.ml_starts]]
        x, val = min(polished, key=lambda r: (r[1], tuple(r[0])))
    model = JointModel(structure, x, x_ref)
    if opts.objective == "wls":
        n_points = sum(s.size for s in data.sizes) * (2 if opts.std_weight > 0 else 1)
    else:
        n_points = int(sum(b.size + c.size for bb, cc in zip(data.broken, data.censored)
                           for b, c in zip(bb, cc)))
    # A parameter on its bound (e.g. a rate slope at 0) is treated as fixed there: the
    # local covariance cannot describe a one-sided direction.
    span = hi - lo
    inner = free & (x > lo + 1e-4 * span) & (x < hi - 1e-4 * span)
    if covariance and inner.any():
        sub = _covariance(model, data, opts, lo, hi, n_points, val, inner)
        cov = np.zeros((x.size, x.size))
        cov[np.ix_(inner, inner)] = sub
    else:
        cov = np.full((x.size, x.size), np.nan) if not covariance else np.zeros((x.size,) * 2)
    return JointFit(model=model, options=opts, data=data, objective=val, n_points=n_points,
                    covariance=cov, seconds=time.perf_counter() - t0,
                    starts_tried=len(starts), start_objectives=start_values)


# --------------------------------------------------------------------------------------------
# Profile of l0s
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Profile:
    """Profile of the objective over l0s: values (m), objective, the interval (m)."""

    l0s: np.ndarray
    objective: np.ndarray
    estimate: float
    interval: tuple            # the plain likelihood-ratio (Delta chi2) interval; NaN: open
    scaled_interval: tuple     # with Delta divided by chi2/dof (WLS overdispersion); = ML's
    threshold: float


def profile_l0s(fit: JointFit, factors=None, points: int = 13, span_se: float = 4.0) -> Profile:
    """Profile likelihood (ML) or profile chi-square (WLS) of l0s: refit everything else at
    each l0s of a log grid around the estimate (``points`` over +-``span_se`` standard errors
    of ln l0s, or the given ``factors``), from warm starts outward; the interval is where the
    objective exceeds its minimum by less than chi2_1(confidence), its ends interpolated
    linearly between grid points (for WLS also the interval with that excess divided by
    chi2/dof, the overdispersion of the fit)."""
    j = fit.names.index("ln_l0s")
    x_hat = fit.model.x
    if factors is None:
        se = float(np.sqrt(fit.covariance[j, j])) if np.isfinite(fit.covariance[j, j]) else 0.0
        se = se if se > 1e-4 else 0.05
        factors = np.exp(se * np.linspace(-span_se, span_se, points))
    factors = np.sort(np.asarray(factors, float))
    opts = fit.options
    ordered = np.argsort(np.abs(np.log(factors)), kind="stable")
    out = np.empty(factors.size)
    warm = {}
    for k in ordered:
        f = float(factors[k])
        key = float(np.sign(math.log(f)))
        start = warm.get(key, x_hat).copy()
        v = x_hat[j] + math.log(f)
        start[j] = v
        r = joint_fit(fit.data, opts, fixed={"ln_l0s": v}, start=start, covariance=False)
        warm[key] = r.model.x
        out[k] = r.objective
    values = np.exp(x_hat[j] + np.log(factors))
    best = min(float(out.min()), fit.objective)
    thr = stats.chi2.ppf(fit.options.confidence, 1)
    scale = max(fit.objective / fit.dof, 1.0) if fit.options.objective == "wls" else 1.0

    def interval(s):
        excess = (out - best) / s - thr
        inside = np.flatnonzero(excess <= 0)
        if inside.size == 0:
            return (fit.model.l0s, fit.model.l0s)
        lv = np.log(values)
        a, b = int(inside.min()), int(inside.max())

        def cross(i_in, i_out):
            if i_out < 0 or i_out >= values.size:
                return float("nan")        # the grid does not reach the end: open
            t = excess[i_in] / (excess[i_in] - excess[i_out])
            return float(math.exp(lv[i_in] + t * (lv[i_out] - lv[i_in])))

        return (cross(a, a - 1), cross(b, b + 1))

    return Profile(l0s=values, objective=out, estimate=fit.model.l0s, interval=interval(1.0),
                   scaled_interval=interval(scale), threshold=float(thr))


# --------------------------------------------------------------------------------------------
# Model-form error and prediction intervals
# --------------------------------------------------------------------------------------------
def model_form_error(table, options: JointOptions, train_sizes) -> ModelFormError:
    """Fit without the largest training size, compare there (see the module docstring)."""
    t0 = time.perf_counter()
    train = sorted(float(s) for s in train_sizes)
    if len(train) < 3:
        raise InputError("the model-form error needs >= 3 training sizes (one is left out)")
    out_size, rest = train[-1], train[:-1]
    size = np.asarray(table.size_m, float)
    inner = table.subset(rows_of_sizes(size, rest, "training"))
    outer = JointData.from_table(table.subset(rows_of_sizes(size, [out_size], "left-out")),
                                 options.min_realizations, min_sizes=1)
    fit = joint_fit(inner, options, covariance=True)
    reduced = JointUncertainty.from_fit(fit)        # its parameter part only (no model form)
    rates = outer.rates
    em, es, vm, vs = [], [], [], []
    for i, r in enumerate(rates):
        c = reduced.cells(fit.model, outer.sizes[i][:1], float(r))
        em.append(math.log(float(c.mean[0]) / float(outer.mean[i][0])))
        es.append(math.log(float(c.std[0]) / float(outer.std[i][0])))
        vp = c.budgets[0]["param"]
        # what the left-out cell's sampling and the reduced fit's own estimation error explain
        vm.append(float((outer.se(i)[0] / outer.mean[i][0]) ** 2) + float(vp[0]))
        vs.append(float(1.0 / (2.0 * (outer.count[i][0] - 1))) + float(vp[1]))
    em, es, vm, vs = map(np.array, (em, es, vm, vs))
    x = np.log10(rates)
    k = min(options.band_rates, rates.size)
    band_m, band_s = np.empty(rates.size), np.empty(rates.size)
    for i in range(rates.size):
        near = np.argsort(np.abs(x - x[i]), kind="stable")[:k]
        band_m[i] = max(float(np.mean(em[near] ** 2 - vm[near])), 0.0)
        band_s[i] = max(float(np.mean(es[near] ** 2 - vs[near])), 0.0)
    return ModelFormError(rates=rates, left_out_size=out_size,
                          distance=math.log2(out_size / rest[-1]), mean_log_error=em,
                          std_log_error=es, mean_var=band_m, std_var=band_s,
                          seconds=time.perf_counter() - t0)


@dataclass(frozen=True)
class Prediction:
    """A prediction at one (size, rate) with its intervals and their variance budget (log)."""

    size_m: float
    rate_per_s: float
    mean_pa: float
    std_pa: float
    quantiles_pa: dict
    mean_interval_pa: tuple
    std_interval_pa: tuple
    budget: dict
    quantile_intervals_pa: dict = field(default_factory=dict)


def predict_with_intervals(fit: JointFit, size: float, rate: float, count: int | None,
                           mfe: ModelFormError | None = None, pfs=(0.05, 0.01)) -> Prediction:
    """Mean, std, quantiles at (size, rate) and their intervals: for the statistics of a cell
    of ``count`` specimens there (None: of the distribution itself), with the model-form
    error ``mfe`` (:class:`ratescale.stats.uncertainty.JointUncertainty`, which a model file
    keeps, computes them)."""
    c = JointUncertainty.from_fit(fit, mfe).cells(fit.model, [size], rate, pfs,
                                                   None if count is None else [count])
    return _prediction(c, 0)


def _prediction(c, i: int) -> Prediction:
    pair = lambda a: (float(a[i, 0]), float(a[i, 1]))  # noqa: E731
    return Prediction(size_m=float(c.sizes[i]), rate_per_s=c.rate, mean_pa=float(c.mean[i]),
                      std_pa=float(c.std[i]),
                      quantiles_pa={p: float(v[i]) for p, v in c.quantiles.items()},
                      mean_interval_pa=pair(c.mean_interval),
                      std_interval_pa=pair(c.std_interval), budget=c.budgets[i],
                      quantile_intervals_pa={p: pair(v) for p, v in c.quantile_intervals.items()})


# --------------------------------------------------------------------------------------------
# Held-out check with the joint fit
# --------------------------------------------------------------------------------------------
#: The structures ``ratescale fit --structure`` and ``holdout --calibration`` offer besides the
#: paper's model: the joint calibrations of :func:`presets` that a model file can hold.
JOINT_STRUCTURES = ("chains",)


@dataclass(frozen=True)
class ChainsFit:
    """A joint calibration with its model-form error: what ``ratescale fit`` (default
    structure ``chains``) and ``rs.fit`` give. ``model()`` is the
    :class:`~ratescale.stats.chains_model.ChainsModel`, ``model_dict()`` its model file with
    the ``fit`` and ``uncertainty`` records (:class:`JointUncertainty`), ``report_markdown()``
    the fit report."""

    fit: JointFit
    model_form: ModelFormError | None
    provenance: dict = field(default_factory=dict)

    @property
    def uncertainty(self) -> JointUncertainty:
        return JointUncertainty.from_fit(self.fit, self.model_form)

    def model(self, source: str | None = None):
        """The calibrated model (``source`` is accepted for the paper fit's signature)."""
        from ratescale.stats.chains_model import ChainsModel

        return ChainsModel(self.fit.model)

    def report_dict(self) -> dict:
        from ratescale.stats.chains_model import fit_record

        return fit_record(self.fit, self.model_form, **self.provenance)

    def model_dict(self, source: str | None = None) -> dict:
        """The ``ratescale-model/1`` document (what ``ratescale fit`` writes)."""
        from ratescale.stats.model_file import model_to_dict

        return model_to_dict(self.model(), fit=self.report_dict(),
                             uncertainty=self.uncertainty.to_dict())

    def report_markdown(self, out_path=None) -> str:
        from ratescale.stats.chains_model import record_markdown

        return record_markdown(self.report_dict(), out_path)


def calibrate_joint(table, structure: str = "chains", min_realizations: int = 5,
                    model_form: bool = True, options: JointOptions | None = None,
                    provenance: dict | None = None, skip_incomplete: bool = False) -> ChainsFit:
    """The joint calibration ``presets()[structure]`` of ``table`` with its model-form error
    (measured by leaving the largest size out; none with fewer than three sizes or where
    ``model_form`` is False). Where specimens are censored (did not break) the objective is
    the likelihood of every specimen ("ml": a censored strength is a lower bound, which cell
    means and stds cannot say); otherwise the WLS of the cell means and stds. ``provenance``
    (``{"table": path}`` or ``{"store": path}``) goes into the ``fit`` record. Cells with
    fewer than ``min_realizations`` specimens are refused (the paper fit's message, naming
    them) unless ``skip_incomplete``, which leaves them out."""
    if options is None and structure not in JOINT_STRUCTURES:
        raise InputError(f"structure {structure!r}: allowed {', '.join(JOINT_STRUCTURES)}")
    opts = options or replace(presets()[structure], min_realizations=min_realizations)
    censored = None
    if not isinstance(table, JointData):
        # the paper fit's checks and messages: one size only, thin cells (named, with
        # --skip-incomplete), no rate with two complete sizes
        from ratescale.stats.fit_options import FitOptions
        from ratescale.stats.mean_curve_fit import _select_cells
        from ratescale.stats.strength_table import summarise

        _select_cells(summarise(table), FitOptions(min_realizations=opts.min_realizations,
                                                   skip_incomplete=skip_incomplete))
        censored = np.asarray(table.censored, bool)
    if censored is not None and censored.all():
        raise InputError("the data do not identify the strength distribution: no specimen "
                         "broke (every one is censored)")
    if options is None and censored is not None and censored.any():
        opts = replace(opts, objective="ml")
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        fit = joint_fit(table, opts)
        sizes = fit.data.all_sizes
        mfe = (model_form_error(table, opts, sizes) if model_form and sizes.size >= 3
               else None)
    return ChainsFit(fit=fit, model_form=mfe, provenance=dict(provenance or {}))


def held_out_joint(table, train_sizes, test_sizes=None, options: JointOptions | None = None,
                   model_form: bool = True, label: str | None = None):
    """Fit jointly on ``train_sizes`` (m), write the model file (in memory: its JSON text),
    read it back and predict the cells at ``test_sizes`` with the file's intervals for a cell
    of the held-out count; a :class:`~ratescale.stats.holdout.HeldOutCheck` (``parameters``
    = ``label``, ``model`` the file's document) and a dict of extras (the fit, the model-form
    error, the run times). The intervals judged are therefore exactly those ``ratescale
    predict`` makes of the file (plus the held-out cell's own sampling error)."""
    import json

    from ratescale.stats.holdout import HeldOutCell, HeldOutCheck, _cell_statistics, split_by_size
    from ratescale.stats.model_file import model_from_dict
    from ratescale.stats.uncertainty import draws_of

    opts = options or presets()["chains"]
    train, test, train_sizes, test_sizes = split_by_size(table, train_sizes, test_sizes)
    # options None: the default calibration (WLS, or ML where specimens are censored)
    result = calibrate_joint(train, opts.structure.variant, model_form=model_form,
                             options=options, skip_incomplete=True)
    opts = result.fit.options
    doc = json.loads(json.dumps(result.model_dict(), allow_nan=False))
    model = model_from_dict(doc, source="held-out fit")
    unc = draws_of(doc, "held-out fit")
    rates = np.asarray(test.rate_per_s, float)
    sizes = np.asarray(test.size_m, float)
    strength = np.asarray(test.strength_pa, float)
    lo_r, hi_r = unc.data_rates
    cells, budgets = [], []
    for rate in np.unique(rates):
        for size in np.unique(sizes[rates == rate]):
            at = (rates == rate) & (sizes == size)
            st = _cell_statistics(strength[at], test.censored[at])
            if st is None:
                continue
            n, mean, se, std, quantiles = st
            c = unc.cells(model.joint, [float(size)], float(rate), tuple(quantiles), [n])
            p = _prediction(c, 0)
            inside = lo_r * (1 - 1e-9) <= rate <= hi_r * (1 + 1e-9)
            budgets.append(p.budget)
            cells.append(HeldOutCell(rate_per_s=float(rate), size_m=float(size), count=n,
                                     mean_pa=mean, mean_se_pa=se, std_pa=std,
                                     quantiles_pa=quantiles, predicted_mean_pa=p.mean_pa,
                                     predicted_std_pa=p.std_pa,
                                     predicted_quantiles_pa=p.quantiles_pa,
                                     mean_interval_pa=p.mean_interval_pa if inside else None,
                                     std_interval_pa=p.std_interval_pa if inside else None,
                                     quantile_intervals_pa=(p.quantile_intervals_pa
                                                            if inside else None)))
    if not cells:
        raise InputError("no test cell has two broken specimens to compare with")
    label = label or f"joint-{opts.structure.variant}-{opts.objective}"
    check = HeldOutCheck(train_sizes_m=train_sizes, test_sizes_m=test_sizes, parameters=label,
                         cells=tuple(cells), model=doc)
    mfe = result.model_form
    extras = {"fit": result.fit, "model_form": mfe, "budgets": budgets,
              "fit_seconds": result.fit.seconds,
              "model_form_seconds": mfe.seconds if mfe else 0.0}
    return check, extras


def held_out_calibrated(table, train_sizes, test_sizes=None, calibration: str = "chains",
                        options=None, parameters: str = "auto",
                        rng: np.random.Generator | None = None, progress=None):
    """The :class:`~ratescale.stats.holdout.HeldOutCheck` of ``calibration``: "chains" (the
    default) the joint held-out check of :func:`calibrate_joint` (``options``,
    ``parameters``, ``rng`` and ``progress`` belong to the paper's fit and are not used; the
    joint fit is deterministic), "paper" :func:`ratescale.stats.holdout.held_out_check`."""
    from ratescale.stats.holdout import CALIBRATIONS, held_out_check

    if calibration not in CALIBRATIONS:
        raise InputError(f"calibration {calibration!r}: allowed {', '.join(CALIBRATIONS)}")
    if calibration == "paper":
        return held_out_check(table, train_sizes, test_sizes, options, parameters, rng,
                              progress)
    # the model-form error leaves the largest training size out: it needs three
    n_train = len({float(s) for s in train_sizes})
    check, _ = held_out_joint(table, train_sizes, test_sizes, model_form=n_train >= 3,
                              label=f"joint-{calibration}")
    return check
