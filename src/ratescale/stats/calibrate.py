"""Calibration of the rate-dependent finite weakest-link model on measured or simulated strengths.

The data are a :class:`StrengthTable`, one row per specimen, from a campaign store
(:func:`table_from_store`) or from a table of laboratory results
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
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import optimize

from ratescale.errors import InputError
from ratescale.stats import likelihood as lk

#: "Very large" RVE size (m) used where every specimen is smaller than the RVE (paper: l0 -> inf).
L_INF = 1.0e3
#: Names of the five per-rate slots (fibre parameters at one rate), in optimiser order.
SLOTS = ("l0", "m", "p_gr", "mu", "delta")
#: Their names in the static set and in the rate functions of the model file.
STATIC_NAMES = ("l0s", "m0", "p_gr0", "mu0", "delta0")
RATE_NAMES = ("l0", "f", "g", "p", "q")


# --------------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StrengthTable:
    """One row per specimen: a finished realization of a campaign or a tested specimen.

    A campaign store (:func:`table_from_store`) and a table of measured strengths
    (:func:`ratescale.stats.strength_csv.read_strength_csv`) both give one; the fit does not
    care which.

    Attributes
    ----------
    size_m : ndarray, shape (k,)
        Specimen size D (m): the side of a square specimen with the loaded area A (a
        specimen of width D and length L enters as sqrt(D L); the model depends on A only).
    rate_per_s : ndarray, shape (k,)
        Applied strain rate (1/s).
    strength_pa : ndarray, shape (k,)
        Nominal strength sigma_N (Pa); for a censored specimen the highest stress it carried.
    censored : ndarray of bool, shape (k,)
        True where the specimen did not break: its strength is only known to exceed
        ``strength_pa`` (right-censored). All False unless given.
    series : ndarray of str, shape (k,), optional
        Label of the test series of each row (provenance only).
    thickness_m : ndarray, shape (k,), optional
        Out-of-plane thickness (m); the two-dimensional model has none (provenance only).
    notes : tuple of str
        What the source said about the rows (e.g. columns it ignored).
    """

    size_m: np.ndarray
    rate_per_s: np.ndarray
    strength_pa: np.ndarray
    censored: np.ndarray | None = None
    series: np.ndarray | None = None
    thickness_m: np.ndarray | None = None
    notes: tuple = ()

    def __post_init__(self):
        cens = (np.zeros(np.shape(self.size_m), dtype=bool) if self.censored is None
                else np.asarray(self.censored, dtype=bool).ravel())
        object.__setattr__(self, "censored", cens)

    @classmethod
    def from_arrays(cls, size_m, rate_per_s, strength_pa, censored=None, series=None,
                    thickness_m=None, notes=()) -> "StrengthTable":
        """Validate and build; rows with a non-finite strength are rejected with a message."""
        arrays = [np.asarray(a, dtype=float).ravel() for a in (size_m, rate_per_s, strength_pa)]
        optional = {"censored": None if censored is None else np.asarray(censored, bool).ravel(),
                    "series": None if series is None else np.asarray(series, dtype=str).ravel(),
                    "thickness": None if thickness_m is None
                    else np.asarray(thickness_m, dtype=float).ravel()}
        sizes = [a.size for a in arrays] + [a.size for a in optional.values() if a is not None]
        if len(set(sizes)) > 1:
            raise InputError("size, rate and strength columns (and censored, series, thickness "
                             f"where given) must have the same length, got {sizes}")
        for name, a in zip(("size", "strain rate", "nominal strength"), arrays):
            bad = ~np.isfinite(a) | (a <= 0)
            if bad.any():
                raise InputError(f"{int(bad.sum())} rows have a non-positive or non-finite "
                                 f"{name} (first: {a[bad][0]!r}); all must be positive")
        return cls(*arrays, censored=optional["censored"], series=optional["series"],
                   thickness_m=optional["thickness"], notes=tuple(notes))

    def __len__(self) -> int:
        return int(self.size_m.size)

    def subset(self, index) -> "StrengthTable":
        """The rows selected by a boolean mask or an index array (repeats allowed)."""
        pick = lambda a: None if a is None else a[index]  # noqa: E731
        return StrengthTable(self.size_m[index], self.rate_per_s[index], self.strength_pa[index],
                             censored=self.censored[index], series=pick(self.series),
                             thickness_m=pick(self.thickness_m), notes=self.notes)


@dataclass(frozen=True)
class CellSummary:
    """Per (rate, size) statistics; arrays of shape (R, S), NaN where a cell has no data.

    ``count`` is an int array; ``se`` is the standard error of the mean, std / sqrt(count).
    """

    sizes: np.ndarray
    rates: np.ndarray
    count: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    se: np.ndarray


def summarise(table: StrengthTable) -> CellSummary:
    """Group the table by (rate, size): count, mean, sample std (ddof=1) and standard error."""
    sizes = np.unique(table.size_m)
    rates = np.unique(table.rate_per_s)
    shape = (rates.size, sizes.size)
    count = np.zeros(shape, dtype=int)
    mean = np.full(shape, np.nan)
    std = np.full(shape, np.nan)
    i_r = np.searchsorted(rates, table.rate_per_s)
    i_s = np.searchsorted(sizes, table.size_m)
    for r in range(rates.size):
        for s in range(sizes.size):
            x = table.strength_pa[(i_r == r) & (i_s == s)]
            count[r, s] = x.size
            if x.size:
                mean[r, s] = x.mean()
            if x.size > 1:
                std[r, s] = x.std(ddof=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        se = std / np.sqrt(count)
    return CellSummary(sizes=sizes, rates=rates, count=count, mean=mean, std=std, se=se)


def table_from_store(store) -> StrengthTable:
    """Read the finished realizations of a campaign store (``ratescale.campaign.store``)."""
    t = store.table()
    if len(t.get("size_m", ())) == 0 or "nominal_strength_pa" not in t:
        raise InputError("the store has no finished realizations with a nominal strength: "
                         "nothing to fit yet; run the campaign first (ratescale campaign run)")
    if "status" in t:
        status = np.asarray(t["status"]).astype(str)
        keep = np.isin(status, ("ok", "done", "finished", "success"))
    else:
        keep = np.ones(len(t["size_m"]), dtype=bool)
    strength = np.asarray(t["nominal_strength_pa"], dtype=float)
    keep &= np.isfinite(strength)
    if not keep.any():
        raise InputError("the store has no finished realizations with a nominal strength: "
                         "nothing to fit yet; run the campaign first (ratescale campaign run)")
    return StrengthTable.from_arrays(np.asarray(t["size_m"], dtype=float)[keep],
                                     np.asarray(t["rate_per_s"], dtype=float)[keep],
                                     strength[keep])


# --------------------------------------------------------------------------------------------
# Options and results
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitOptions:
    """Choices of the calibration (see ``docs/decisions/calibration.md``).

    Attributes
    ----------
    min_realizations : int
        Fewest realizations per (size, rate) cell for its mean and standard error to be used.
    skip_incomplete : bool
        Drop cells below ``min_realizations`` (and rates left with < 2 sizes) instead of
        stopping with a message.
    identifiability_threshold : float
        A parameter whose log has a standard error above this (1.0: known only to within a
        factor e) is declared non-identifiable and fixed.
    prior_m0, prior_p_gr0 : float
        Values the static tail parameters are fixed at when the mean curve cannot identify them.
    bundle_count : {"ceil", "continuous"}
        N_f in Eqs. (5), (6).
    maximum_likelihood : bool
        Also run the maximum-likelihood fit over every realization.
    bootstrap : int
        Bootstrap resamples for the maximum-likelihood confidence intervals (0: the intervals
        of the predictions come from the observed information instead).
    confidence : float
        Level of the bootstrap percentile intervals and of the likelihood-ratio test that
        keeps draws of the parameters the data do not determine.
    min_tail_specimens : int
        Fewest specimens in every cell of a rate for its tail (m, P_gr) to be freed: with n
        specimens a cell sees P_f down to about 1/n only.
    widen : bool
        Let the uncertainty draws vary each parameter the data do not determine (fixed, with
        its reason) over its plausible range instead of holding it (see
        :mod:`ratescale.stats.ml_fit`).
    tail_m_factor, tail_p_gr_factor : float
        Plausible range of a tail parameter (m, P_gr) that the data do not determine:
        [v / factor, v * factor] around its fixed value v (the prior at the static rate, the
        held value above), drawn log-uniformly.
    covariance_draws : int
        Draws of the observed-information (Laplace) uncertainty when ``bootstrap`` is 0.
    """

    min_realizations: int = 5
    skip_incomplete: bool = False
    identifiability_threshold: float = 1.0
    prior_m0: float = 30.0
    prior_p_gr0: float = 1e-3
    bundle_count: str = "ceil"
    maximum_likelihood: bool = True
    bootstrap: int = 20
    confidence: float = 0.95
    min_tail_specimens: int = 30
    widen: bool = True
    tail_m_factor: float = 2.0
    tail_p_gr_factor: float = 10.0
    covariance_draws: int = 200

    def __post_init__(self):
        if self.min_realizations < 2:
            raise InputError(f"min_realizations={self.min_realizations}: need >= 2 for a std")
        if self.bundle_count not in ("ceil", "continuous"):
            raise InputError(f"bundle_count={self.bundle_count!r}: allowed 'ceil', 'continuous'")
        if self.bootstrap < 0:
            raise InputError(f"bootstrap={self.bootstrap}: must be >= 0")
        if not 0 < self.confidence < 1:
            raise InputError(f"confidence={self.confidence}: must be in (0, 1)")
        if not (self.prior_m0 > 0 and 0 < self.prior_p_gr0 < 1):
            raise InputError("prior_m0 must be > 0 and prior_p_gr0 in (0, 1)")
        if not (self.tail_m_factor >= 1 and self.tail_p_gr_factor >= 1):
            raise InputError("tail_m_factor and tail_p_gr_factor must be >= 1")
        if self.covariance_draws < 2:
            raise InputError(f"covariance_draws={self.covariance_draws}: must be >= 2")


@dataclass(frozen=True)
class RateFit:
    """Fit at one strain rate: fibre parameters, their uncertainty and status.

    Attributes
    ----------
    rate : float
        Strain rate (1/s).
    params : RateParameters
        Fibre parameters at this rate (l0 in m, mu and delta in Pa).
    log_se : dict
        Standard error of the log of each slot name in ``SLOTS`` (NaN where fixed).
    fixed : dict
        Slot name -> reason, for the slots fixed instead of fitted.
    sizes, mean, std, se : ndarray, shape (s,)
        The simulated cells used (m, Pa).
    model_mean, model_std : ndarray, shape (s,)
        Model predictions at those sizes (Pa); the std is predicted, never fitted.
    chi2 : float
        Sum of squared weighted residuals of the mean fit.
    """

    rate: float
    params: lk.RateParameters
    log_se: dict
    fixed: dict
    sizes: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    se: np.ndarray
    count: np.ndarray
    model_mean: np.ndarray
    model_std: np.ndarray
    chi2: float

    @property
    def dof(self) -> int:
        """Points minus fitted parameters."""
        return int(self.sizes.size - (len(SLOTS) - len(self.fixed)))

    @property
    def r_squared(self) -> float:
        """1 - SS_res/SS_tot of the mean curve (NaN when the means do not vary)."""
        ss_tot = float(((self.mean - self.mean.mean()) ** 2).sum())
        ss_res = float(((self.mean - self.model_mean) ** 2).sum())
        return 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")

    @property
    def std_relative_error(self) -> np.ndarray:
        """(predicted - simulated) / simulated std, per size."""
        return (self.model_std - self.std) / self.std


@dataclass(frozen=True)
class MLFit:
    """Maximum-likelihood fit over all realizations, with bootstrap intervals.

    ``params[i]`` are the fibre parameters at ``rates[i]`` (``params[0]`` is the static set and
    ``l0s = params[0].l0``); ``interval[name]`` is an array (R, 2) of percentile bounds of the
    model-file quantity (``STATIC_NAMES`` at the lowest rate, ``RATE_NAMES`` above), NaN where
    fixed or when no bootstrap was run; ``log_sd`` the bootstrap std of its logarithm.
    ``draws`` (B, R, 5) are the model-file quantities of every bootstrap replicate (or of the
    observed-information draws, ``method``), from which the prediction intervals come;
    ``varied`` maps "name@rate" of each parameter drawn over a plausible range to that range.
    """

    rates: np.ndarray
    params: tuple
    free: tuple
    log_likelihood: float
    bootstrap: int
    confidence: float
    interval: dict = field(default_factory=dict)
    log_sd: dict = field(default_factory=dict)
    failures: int = 0
    fixed: tuple = ()
    log_se: tuple = ()
    draws: np.ndarray | None = None
    method: str = "bootstrap"
    varied: dict = field(default_factory=dict)
    rejected: int = 0


@dataclass(frozen=True)
class FitResult:
    """Everything the calibration produced; ``model_dict()`` is the model file."""

    rate_fits: tuple
    options: FitOptions
    ml: MLFit | None
    notes: tuple
    data: dict = field(default_factory=dict)
    identifiability: tuple = ()

    @property
    def rates(self) -> np.ndarray:
        """Strain rates of the fit (1/s), increasing; the first is the static rate."""
        return np.array([rf.rate for rf in self.rate_fits])

    @property
    def static(self) -> lk.RateParameters:
        """The static RVE set (l0 = l0s)."""
        return self.rate_fits[0].params

    def _param_sets(self, source: str) -> list:
        if source == "mean":
            return [rf.params for rf in self.rate_fits]
        if source == "ml":
            if self.ml is None:
                raise InputError("source='ml' needs the maximum-likelihood fit; it was not run "
                                 "(maximum_likelihood=False / --no-ml)")
            return list(self.ml.params)
        raise InputError(f"source={source!r}: allowed 'mean' (the paper's mean-curve fit) or "
                         "'ml' (maximum likelihood)")

    def rate_functions(self, source: str = "mean") -> dict:
        """Rate-function table of the model file: l0 (m), f, g, p, q per rate."""
        ps = self._param_sets(source)
        s = ps[0]
        return {"rate": [float(r) for r in self.rates],
                "l0": [float(p.l0) for p in ps],
                "f": [float(p.m / s.m) for p in ps],
                "g": [float(p.p_gr / s.p_gr) for p in ps],
                "p": [float(p.mu / s.mu) for p in ps],
                "q": [float(p.delta / s.delta) for p in ps]}

    def parameter_source(self, source: str = "auto") -> str:
        """Resolve ``"auto"``: the ML parameters where specimens are censored (the mean-curve
        fit can only count them at a lower bound), the paper's mean-curve ones otherwise."""
        if source == "auto":
            return "ml" if self.ml is not None and self.data.get("censored", 0) else "mean"
        return source

    def model_dict(self, source: str = "auto") -> dict:
        """The calibrated model in the ``ratescale-model/1`` format, with a ``fit`` record.

        ``source="mean"``: the parameters of the paper's mean-curve fit; ``source="ml"``:
        those of the maximum-likelihood fit; ``"auto"`` (default): see
        :meth:`parameter_source`. The ``fit`` record holds both, the ``uncertainty`` record
        (where the ML fit ran) the parameter draws of the prediction intervals.
        """
        from ratescale.stats.uncertainty import ParameterDraws

        source = self.parameter_source(source)
        s = self._param_sets(source)[0]
        fit = self.report_dict()
        fit["model_parameters_from"] = source
        doc = {"format": "ratescale-model/1",
               "static_rve": {"l0": float(s.l0), "m": float(s.m), "p_gr": float(s.p_gr),
                              "mu": float(s.mu), "delta": float(s.delta)},
               "rate_functions": self.rate_functions(source),
               "options": {"bundle_count": self.options.bundle_count, "tail": "power"},
               "fit": fit}
        if self.ml is not None and self.ml.draws is not None and len(self.ml.draws):
            doc["uncertainty"] = ParameterDraws.from_fit(self).to_dict()
        return doc

    def ml_moments(self, i: int, sizes) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std of σ_N [Pa] at ``sizes`` [m] of the maximum-likelihood parameters of
        rate ``i`` (the static l0 of the ML fit as l0s)."""
        return lk.moments(sizes, self.ml.params[i], self.ml.params[0].l0,
                          self.options.bundle_count)

    def report_dict(self) -> dict:
        """Parameters, their uncertainty and status, residuals, R^2, std agreement (JSON-able)."""
        per_rate = []
        for i, rf in enumerate(self.rate_fits):
            names = STATIC_NAMES if i == 0 else RATE_NAMES
            values = _model_values(rf.params, self.static, i == 0)
            per_rate.append({
                "rate_per_s": rf.rate,
                "parameters": {
                    n: {"value": values[n],
                        "relative_se": _finite(rf.log_se.get(slot, float("nan"))),
                        "status": "fixed" if slot in rf.fixed else "fitted",
                        **({"reason": rf.fixed[slot]} if slot in rf.fixed else {})}
                    for n, slot in zip(names, SLOTS)},
                "points": [{"size_m": float(d), "count": int(c), "mean_pa": float(m),
                            "se_pa": float(e), "model_mean_pa": float(mm),
                            "weighted_residual": float((mm - m) / e),
                            "std_pa": float(sd), "predicted_std_pa": float(ms),
                            "std_relative_error": float((ms - sd) / sd),
                            # normal-theory sampling error of a sample std, sd/sqrt(2(n-1))
                            "std_se_pa": float(sd / np.sqrt(2.0 * (c - 1))),
                            "std_error_over_se": float((ms - sd) / (sd / np.sqrt(2.0 * (c - 1))))}
                           for d, c, m, e, mm, sd, ms in zip(rf.sizes, rf.count, rf.mean, rf.se,
                                                             rf.model_mean, rf.std,
                                                             rf.model_std)],
                "chi2": rf.chi2, "dof": rf.dof, "r_squared": _finite(rf.r_squared),
                "mean_rms_relative_error": float(np.sqrt(np.mean(
                    ((rf.model_mean - rf.mean) / rf.mean) ** 2))),
                "std_rms_relative_error": float(np.sqrt(np.mean(rf.std_relative_error ** 2))),
                "std_within_2se_fraction": float(np.mean(
                    np.abs(rf.model_std - rf.std) <= 2.0 * rf.std / np.sqrt(2.0 * (rf.count - 1)))),
            })
        all_std = np.concatenate([rf.std_relative_error for rf in self.rate_fits])
        out = {"method": "weighted least squares of the mean size-effect curve (Eq. 9) per "
                         "rate, weights 1/SE; std curves (Eq. 10) predicted",
               "identifiability_threshold": self.options.identifiability_threshold,
               "bundle_count": self.options.bundle_count,
               "rates": per_rate,
               "std_prediction_rms_relative_error": float(np.sqrt(np.mean(all_std ** 2))),
               "data": self.data,
               "identifiability": list(self.identifiability),
               "notes": list(self.notes)}
        if self.ml is not None:
            from ratescale.stats.ml_fit import ml_dict

            out["maximum_likelihood"] = ml_dict(self.ml)
            # The ML parameters' predictions of the same simulated means and stds.
            agree = []
            for i, rf in enumerate(self.rate_fits):
                m, sd = self.ml_moments(i, rf.sizes)
                agree.append({"rate_per_s": rf.rate,
                              "model_mean_pa": [float(v) for v in m],
                              "predicted_std_pa": [float(v) for v in sd],
                              "mean_rms_relative_error": float(np.sqrt(np.mean(
                                  ((m - rf.mean) / rf.mean) ** 2))),
                              "std_rms_relative_error": float(np.sqrt(np.mean(
                                  ((sd - rf.std) / rf.std) ** 2)))})
            out["maximum_likelihood"]["agreement"] = agree
        return out

    def report_markdown(self) -> str:
        """A human-readable fit report (Markdown tables)."""
        return markdown_from_report(self.report_dict())


def _finite(x: float):
    return float(x) if np.isfinite(x) else None


def _model_values(p: lk.RateParameters, s: lk.RateParameters, static: bool) -> dict:
    if static:
        return {"l0s": p.l0, "m0": p.m, "p_gr0": p.p_gr, "mu0": p.mu, "delta0": p.delta}
    return {"l0": p.l0, "f": p.m / s.m, "g": p.p_gr / s.p_gr, "p": p.mu / s.mu,
            "q": p.delta / s.delta}


# --------------------------------------------------------------------------------------------
# Mean-curve fit
# --------------------------------------------------------------------------------------------
def _params(x: np.ndarray) -> lk.RateParameters:
    return lk.RateParameters(*np.exp(x))


def _bounds(static: bool, sizes, mean, base: lk.RateParameters | None):
    """Log-space bounds of the five slots.

    They keep the model well defined and, above the static rate, keep the rate functions in a
    physically plausible range around the static set ``base`` (f in [0.5, 100], g <= 100,
    p in [0.2, 20], q in [0.05, 20]); without them a flat mean curve lets the optimiser trade a
    degenerate tail (m -> 1) against the core.
    """
    d_min, d_max = float(sizes.min()), float(sizes.max())
    m_lo, m_hi = float(np.nanmin(mean)), float(np.nanmax(mean))
    if static:
        lo = [0.05 * d_min, 2.0, 1e-9, 0.2 * m_lo, 1e-3 * m_hi]
        hi = [10.0 * d_max, 500.0, 0.2, 5.0 * m_hi, 2.0 * m_hi]
    else:
        b = base
        lo = [0.2 * b.l0, 0.5 * b.m, 1e-15, max(0.2 * b.mu, 0.2 * m_lo), 0.05 * b.delta]
        hi = [10.0 * d_max, 100.0 * b.m, min(0.2, 100.0 * b.p_gr), 20.0 * b.mu, 20.0 * b.delta]
    return np.log(lo), np.log(hi)


def _mean_model(x, sizes, static: bool, l0s, bundle):
    p = _params(x)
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
    :func:`_sd_from_curvature`); a column without any sensitivity gives an infinite one.
    """
    w, vec = np.linalg.eigh(jac.T @ jac)
    se = _sd_from_curvature(w, vec)
    se[np.linalg.norm(jac, axis=0) < 1e-10] = np.inf
    return se


def _sd_from_curvature(w: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """sqrt(diag(H^-1)) from the eigenpairs of a curvature matrix H.

    Eigenvalues are floored at 1e-12 of the largest (a flat or negative direction does not
    make its parameters "exactly known", as a pseudo-inverse would): their parameters get a
    huge, finite variance and show up as non-identifiable.
    """
    floor = 1e-12 * max(float(np.abs(w).max()), 1e-300)
    return np.sqrt((vec**2 / np.maximum(w, floor)[None, :]).sum(axis=1))


def _fix_rule(k: int, x, static: bool, prev, std, d_max: float, how: str,
              opts: FitOptions) -> tuple[float, str]:
    """Value and reason for fixing slot ``k`` (the paper's rules, see the module docstring)."""
    if k == 0 and math.exp(x[0]) >= d_max:
        return math.log(L_INF), (f"every specimen (D <= {d_max:.3g} m) is smaller than the "
                                 f"RVE: l0 set very large ({L_INF:g} m), as the paper does")
    if static and k in (1, 2):
        v = opts.prior_m0 if k == 1 else opts.prior_p_gr0
        return math.log(v), f"tail not identifiable ({how}): fixed at the prior {v:g}"
    if static and k == 4:
        return math.log(float(std[0])), (f"not identifiable ({how}): fixed at the std of the "
                                         "smallest size")
    if static:
        return float(x[k]), f"not identifiable ({how}): kept at its estimate"
    what = ("power-law tail too short to be determined (paper: above 7500/s)"
            if k in (1, 2) else "not identifiable")
    return float(prev[k]), f"{what} ({how}): held at the previous rate's value"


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
        x[k], fixed[SLOTS[k]] = _fix_rule(k, x, static, prev, std, d_max, how, opts)
        free[k] = False
        if free.any():
            x, jac, chi2 = _lsq(x, free, lo, hi, sizes, mean, se, static, l0s,
                                opts.bundle_count)
    return x, jac, chi2


#: 95 % quantiles of chi-square with 1 and 2 degrees of freedom (likelihood-ratio tests).
_CHI2_95 = {1: 3.841458820694124, 2: 5.991464547107979}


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
       by the rules of :func:`_fix_rule`, worst first, refitting after each.
    """
    l0s = None if static else base.l0
    lo, hi = _bounds(static, sizes, mean, base)
    bundle = opts.bundle_count
    d_max = float(sizes.max())
    tail_value = ((math.log(opts.prior_m0), math.log(opts.prior_p_gr0)) if static
                  else (prev[1], prev[2]))
    tail_source = "the prior" if static else "the previous rate's value"
    # Static: l0s, mu0, delta0 free. Above: l0 and mu free, q and the tail held (step 3).
    free = np.array([True, False, False, True, static])
    best = None
    for x_start in starts:
        y = np.asarray(x_start, float).copy()
        y[1], y[2] = tail_value
        cand = _lsq(y, free, lo, hi, sizes, mean, se, static, l0s, bundle)
        if best is None or cand[2] < best[2]:
            best = cand
    x, jac, chi2 = best
    fixed: dict[str, str] = {}
    if not static:
        y = x.copy()
        y[0] = math.log(L_INF)
        f2 = free.copy()
        f2[0] = False
        y, jac2, chi2b = _lsq(y, f2, lo, hi, sizes, mean, se, static, l0s, bundle)
        dchi2 = chi2b - chi2
        if dchi2 < _CHI2_95[1] or math.exp(x[0]) >= d_max:
            fixed["l0"] = (f"every specimen (D <= {d_max:.3g} m) is smaller than the RVE: l0 "
                           f"set very large ({L_INF:g} m), as the paper does (delta chi2 = "
                           f"{max(dchi2, 0.0):.2f} < {_CHI2_95[1]:.2f}, 5 % test)")
            x, free, jac, chi2 = y, f2, jac2, chi2b
        elif prev[0] < math.log(0.999 * L_INF):
            # "The RVE size is almost a constant for the relatively low strain rates": keep the
            # previous rate's l0 unless the data reject it. This also keeps ceil(n_b) = 1
            # where l0 barely exceeds l0s (a tiny excess would double m through Eq. 5).
            y = x.copy()
            y[0] = prev[0]
            y, jac2, chi2b = _lsq(y, f2, lo, hi, sizes, mean, se, static, l0s, bundle)
            dchi2 = chi2b - chi2
            if dchi2 < _CHI2_95[1]:
                fixed["l0"] = (f"held at the previous rate's value (the paper: nearly constant "
                               f"at low rates): freeing it improves chi2 by {max(dchi2, 0):.2f}"
                               f" < {_CHI2_95[1]:.2f} (5 % test)")
                x, free, jac, chi2 = y, f2, jac2, chi2b
    if not static:
        # Step 3a: does the data need q to change from the previous rate?
        f3 = free.copy()
        f3[4] = True
        y, jac3, chi2c = _lsq(x.copy(), f3, lo, hi, sizes, mean, se, static, l0s, bundle)
        gain = chi2 - chi2c
        if gain > _CHI2_95[1]:
            x, free, jac, chi2 = y, f3, jac3, chi2c
        else:
            fixed["delta"] = (f"held at the previous rate's value: freeing q improves chi2 by "
                              f"{max(gain, 0.0):.2f} < {_CHI2_95[1]:.2f} (5 % test)")
    # Step 3b: does the data need the tail? Only cells that see low failure probabilities
    # (>= min_tail_specimens specimens each) can say.
    fewest = int(count.min())
    if fewest < opts.min_tail_specimens:
        for k in (1, 2):
            fixed[SLOTS[k]] = (f"tail not identifiable: a cell has only {fewest} specimens "
                               f"(< {opts.min_tail_specimens}), which see P_f down to about "
                               f"1/{fewest} only: fixed at {tail_source}")
    else:
        f3 = free.copy()
        f3[1] = f3[2] = True
        y, jac3, chi2c = _lsq(x.copy(), f3, lo, hi, sizes, mean, se, static, l0s, bundle)
        gain = chi2 - chi2c
        if gain > _CHI2_95[2]:
            x, free, jac, chi2 = y, f3, jac3, chi2c
        else:
            why = ("power-law tail too short to be determined (paper: above 7500/s)"
                   if not static else "tail not identifiable from the mean curve")
            for k in (1, 2):
                fixed[SLOTS[k]] = (f"{why}: fixed at {tail_source}; freeing the tail improves "
                                   f"chi2 by {max(gain, 0.0):.2f} < {_CHI2_95[2]:.2f} (5 % test)")
    args = (sizes, mean, se, std, static, l0s, prev, lo, hi, opts)
    x, jac, chi2 = _identify(x, free, fixed, *args, {"jac": jac, "chi2": chi2})
    log_se = dict.fromkeys(SLOTS, float("nan"))
    if free.any():
        for k, v in zip(np.flatnonzero(free), _log_se(jac)):
            log_se[SLOTS[k]] = float(v)
    p = _params(x)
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
    cells, notes = _select_cells(summarise(table), opts)
    notes = list(table.notes) + notes
    n_cens = int(table.censored.sum())
    if n_cens:
        notes.append(f"{n_cens} of {len(table)} specimens did not break (censored): the "
                     "mean-curve fit counts them at the stress they carried, a lower bound of "
                     "their strength; the maximum-likelihood fit uses their survival "
                     "probability" + ("" if opts.maximum_likelihood else
                                      " (not run: --no-ml; the mean-curve fit is biased low)"))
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
    result = FitResult(rate_fits=tuple(fits), options=opts, ml=None, notes=tuple(notes),
                       data=_data_summary(table))
    if opts.maximum_likelihood:
        from ratescale.stats.ml_fit import fit_maximum_likelihood

        rng = rng if rng is not None else np.random.default_rng(0)
        used = [c[0] for c in cells]
        keep = np.isin(table.rate_per_s, used)
        for rate, sizes, *_ in cells:
            keep &= ~((table.rate_per_s == rate) & ~np.isin(table.size_m, sizes))
        result = replace(result, ml=fit_maximum_likelihood(table.subset(keep), result, rng,
                                                           progress))
    return replace(result, identifiability=tuple(_identifiability(table, result)))


def _data_summary(table: StrengthTable) -> dict:
    """Counts and ranges of the data, for the fit record (JSON-able)."""
    out = {"specimens": len(table), "censored": int(table.censored.sum()),
           "sizes_m": [float(v) for v in np.unique(table.size_m)],
           "rates_per_s": [float(v) for v in np.unique(table.rate_per_s)]}
    if table.series is not None:
        labels, counts = np.unique(table.series, return_counts=True)
        out["series"] = {str(k): int(c) for k, c in zip(labels, counts)}
    if table.thickness_m is not None:
        out["thickness_m"] = [float(table.thickness_m.min()), float(table.thickness_m.max())]
    return out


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


def _identifiability(table: StrengthTable, result: FitResult) -> list[str]:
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


def fit_store(store, options: FitOptions | None = None,
              rng: np.random.Generator | None = None) -> FitResult:
    """Calibrate on the finished realizations of a campaign store (see :func:`fit_table`)."""
    return fit_table(table_from_store(store), options, rng)


# --------------------------------------------------------------------------------------------
# Report text
# --------------------------------------------------------------------------------------------
def _fmt(name: str, v: float) -> str:
    if name in ("l0s", "l0"):
        return "very large" if v >= 0.999 * L_INF else f"{v * 1e6:.4g} um"
    if name in ("mu0", "delta0"):
        return f"{v / 1e6:.4g} MPa"
    return f"{v:.4g}"


def markdown_from_report(report: dict) -> str:
    """The Markdown fit report from :meth:`FitResult.report_dict` (or a model file's ``fit``)."""
    lines = ["# Calibration report", "",
             "Mean size-effect curves fitted per strain rate (weighted least squares, weights "
             "1/SE); standard-deviation curves predicted.", ""]
    lines += ["## Parameters", "",
              "| rate (1/s) | parameter | value | rel. SE | status |", "|---|---|---|---|---|"]
    for row in report["rates"]:
        for n, p in row["parameters"].items():
            se = "" if p["relative_se"] is None else f"{p['relative_se']:.2g}"
            status = p["status"] + (f": {p['reason']}" if "reason" in p else "")
            lines.append(f"| {row['rate_per_s']:g} | {n} | {_fmt(n, p['value'])} | {se} | "
                         f"{status} |")
    lines += ["", "## Agreement", "",
              "| rate (1/s) | D (um) | n | mean (MPa) | model (MPa) | resid/SE | std (MPa) | "
              "predicted std (MPa) | std rel. err | err/SE(std) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for row in report["rates"]:
        for pt in row["points"]:
            lines.append(f"| {row['rate_per_s']:g} | {pt['size_m'] * 1e6:.4g} | {pt['count']} | "
                         f"{pt['mean_pa'] / 1e6:.4g} | {pt['model_mean_pa'] / 1e6:.4g} | "
                         f"{pt['weighted_residual']:+.2f} | {pt['std_pa'] / 1e6:.3g} | "
                         f"{pt['predicted_std_pa'] / 1e6:.3g} | "
                         f"{pt['std_relative_error']:+.1%} | {pt['std_error_over_se']:+.1f} |")
    lines += ["", "| rate (1/s) | chi2 | dof | R^2 (mean) | RMS rel. err. mean | "
              "RMS rel. err. std (predicted) | std within 2 SE |", "|---|---|---|---|---|---|---|"]
    for row in report["rates"]:
        r2 = "n/a" if row["r_squared"] is None else f"{row['r_squared']:.4f}"
        lines.append(f"| {row['rate_per_s']:g} | {row['chi2']:.3g} | {row['dof']} | {r2} | "
                     f"{row['mean_rms_relative_error']:.2%} | "
                     f"{row['std_rms_relative_error']:.1%} | "
                     f"{row['std_within_2se_fraction']:.0%} |")
    lines.append("")
    lines.append(f"Overall RMS relative error of the predicted std: "
                 f"{report['std_prediction_rms_relative_error']:.1%}. SE(std) is the "
                 "normal-theory sampling error of a sample std, std/sqrt(2(n-1)).")
    if "maximum_likelihood" in report:
        ml = report["maximum_likelihood"]
        lines += ["", "## Maximum likelihood (all realizations)", "",
                  f"log-likelihood {ml['log_likelihood']:.6g}; {ml['bootstrap']} bootstrap "
                  f"resamples, {ml['confidence']:.0%} percentile intervals.", "",
                  "| rate (1/s) | parameter | value | interval | bootstrap rel. SD | status |",
                  "|---|---|---|---|---|---|"]
        for row in ml["rates"]:
            for n, p in row["parameters"].items():
                iv = p["interval"]
                ivs = "" if not iv or iv[0] is None else f"[{_fmt(n, iv[0])}, {_fmt(n, iv[1])}]"
                sd = p.get("log_sd")
                sds = "" if sd is None or p["status"] == "fixed" else f"{sd:.2g}"
                status = p["status"] + (f": {p['reason']}" if "reason" in p else "")
                lines.append(f"| {row['rate_per_s']:g} | {n} | {_fmt(n, p['value'])} | {ivs} | "
                             f"{sds} | {status} |")
        if "agreement" in ml:
            lines += ["", "| rate (1/s) | RMS rel. err. mean (ML) | RMS rel. err. std (ML) |",
                      "|---|---|---|"]
            for row in ml["agreement"]:
                lines.append(f"| {row['rate_per_s']:g} | {row['mean_rms_relative_error']:.2%} | "
                             f"{row['std_rms_relative_error']:.1%} |")
    data = report.get("data")
    if data:
        series = data.get("series")
        lines += ["", "## Data", "",
                  f"{data['specimens']} specimens ({data['censored']} did not break) at "
                  f"{len(data['rates_per_s'])} rate(s) "
                  f"{', '.join(f'{r:g}' for r in data['rates_per_s'])} /s and "
                  f"{len(data['sizes_m'])} size(s) "
                  f"{', '.join(f'{d * 1e6:.4g}' for d in data['sizes_m'])} um"
                  + (f"; series {', '.join(f'{k} ({v})' for k, v in series.items())}"
                     if series else "") + "."]
    if report.get("identifiability"):
        lines += ["", "## What the data do not determine", ""]
        lines += [f"- {n}" for n in report["identifiability"]]
    if report.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in report["notes"]]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Reading a model back (for predictions in the report and the FE export)
# --------------------------------------------------------------------------------------------
def rate_parameters(model: dict, rate: float) -> tuple[lk.RateParameters, float]:
    """Fibre parameters at ``rate`` from a ``ratescale-model/1`` dict, and l0s (m).

    Rate functions are interpolated piecewise-linearly in log10(rate), flat beyond the ends,
    as the model file defines them.
    """
    try:
        s = model["static_rve"]
        rfn = model["rate_functions"]
        table_rates = np.asarray(rfn["rate"], dtype=float)
        cols = {k: np.asarray(rfn[k], dtype=float) for k in ("l0", "f", "g", "p", "q")}
        static = lk.RateParameters(float(s["l0"]), float(s["m"]), float(s["p_gr"]),
                                   float(s["mu"]), float(s["delta"]))
    except (KeyError, TypeError, ValueError) as err:
        from ratescale.errors import ModelFileError

        raise ModelFileError(f"model is not a ratescale-model/1 document: {err}") from None
    lr = np.log10(table_rates)
    at = lambda k: float(np.interp(math.log10(rate), lr, cols[k]))  # noqa: E731
    p = lk.RateParameters(l0=at("l0"), m=static.m * at("f"), p_gr=static.p_gr * at("g"),
                          mu=static.mu * at("p"), delta=static.delta * at("q"))
    return p, static.l0
