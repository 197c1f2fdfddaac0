"""Prediction intervals from the uncertainty of a calibration.

A calibration with the maximum-likelihood fit leaves a set of parameter draws (bootstrap
replicates or observed-information draws, :mod:`ratescale.stats.ml_fit`) in the model file,
under the top-level key ``uncertainty`` (``docs/model-format.md``). A prediction's interval
is the spread of the same prediction over the draws, as ratios to the ML estimate's, applied
to the model's own prediction, so that it belongs to the model file's parameters whether they
came from the mean-curve or the ML fit. With r_b = log(prediction(draw_b) / prediction(ML))::

    interval = prediction(model) * exp([min(q_a(r), -t s), max(q_1-a(r), t s)])

q the percentiles of the r_b (a = (1 - confidence)/2), s their standard deviation and t the
Student quantile for B - 1 degrees of freedom: the wider of the percentile interval (which
keeps an asymmetric spread) and the normal one in log space (percentiles of B = 20 draws
cover less than their nominal level). Outside the strain rates of the
data the rate functions are not determined at all: there the interval is NaN and
:attr:`PredictionIntervals.reason` says why. No file I/O.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ratescale.errors import InputError, ModelFileError
from ratescale.stats.weakest_link import (
    ExtrapolationWarning,
    RateDependentWeakestLink,
    RateFunctions,
    StaticRVE,
)

__all__ = ["ParameterDraws", "PredictionIntervals", "prediction_intervals"]

_STATIC = ("l0", "m", "p_gr", "mu", "delta")
_RATE = ("l0", "f", "g", "p", "q")


@dataclass(frozen=True)
class ParameterDraws:
    """Parameter draws of a calibration, in model-file quantities.

    Attributes
    ----------
    method : str
        "bootstrap" or "observed information".
    confidence : float
        Level of the intervals.
    rates : ndarray, shape (R,)
        Rates of the rate-function table (1/s).
    centre : ndarray, shape (R, 5)
        The ML estimate: row 0 the static set (l0s, m0, P_gr0, mu0, delta0; m, Pa), rows
        above (l0, f, g, p, q) at each rate.
    draws : ndarray, shape (B, R, 5)
        The draws, laid out like ``centre``.
    data_rates, data_sizes : ndarray, shape (2,)
        Lowest and highest strain rate (1/s) and size (m) of the data.
    varied : dict
        "name@rate" -> [low, high] of each fixed parameter drawn over a plausible range.
    """

    method: str
    confidence: float
    rates: np.ndarray
    centre: np.ndarray
    draws: np.ndarray
    data_rates: np.ndarray
    data_sizes: np.ndarray
    bundle_count: str = "ceil"
    tail: str = "power"
    varied: dict = field(default_factory=dict)

    @classmethod
    def from_fit(cls, result) -> "ParameterDraws":
        """The draws of a :class:`ratescale.stats.fit_result.FitResult` with its ML fit."""
        ml = result.ml
        s = ml.params[0]
        centre = np.array([[p.l0, s.m, s.p_gr, s.mu, s.delta] if i == 0 else
                           [p.l0, p.m / s.m, p.p_gr / s.p_gr, p.mu / s.mu, p.delta / s.delta]
                           for i, p in enumerate(ml.params)])
        # The rates and sizes the fit used (cells dropped by skip_incomplete do not count).
        sizes = np.concatenate([rf.sizes for rf in result.rate_fits])
        return cls(method=ml.method, confidence=ml.confidence, rates=np.asarray(ml.rates),
                   centre=centre, draws=np.asarray(ml.draws),
                   data_rates=np.array([ml.rates.min(), ml.rates.max()], dtype=float),
                   data_sizes=np.array([sizes.min(), sizes.max()], dtype=float),
                   bundle_count=result.options.bundle_count, tail="power",
                   varied=dict(ml.varied))

    def model(self, values) -> RateDependentWeakestLink:
        """The model of one parameter set laid out like :attr:`centre`."""
        v = np.asarray(values, float)
        ones = [1.0]
        return RateDependentWeakestLink(
            StaticRVE(*v[0]),
            RateFunctions(rate=self.rates, l0=v[:, 0],
                          **{n: ones + list(v[1:, k]) for k, n in enumerate(_RATE) if k}),
            bundle_count=self.bundle_count, tail=self.tail)

    def to_dict(self) -> dict:
        """The ``uncertainty`` record of the model file (JSON-able)."""
        def table(v):          # (..., R, 5) -> the two model-file sections
            rf = v.copy()
            rf[..., 0, 1:] = 1.0      # f = g = p = q = 1 at the static rate
            return {"static_rve": {n: v[..., 0, k].tolist() for k, n in enumerate(_STATIC)},
                    "rate_functions": {n: rf[..., :, k].tolist() for k, n in enumerate(_RATE)}}

        return {"method": self.method, "confidence": self.confidence,
                "count": int(self.draws.shape[0]),
                "about": "parameter draws of the calibration; a prediction's interval is its "
                         "spread over the draws as ratios to the ML estimate's (centre), "
                         "applied to the model's own prediction; none outside the data's rates",
                "data": {"rates_per_s": self.data_rates.tolist(),
                         "sizes_m": self.data_sizes.tolist()},
                "rate": self.rates.tolist(), "centre": table(self.centre),
                "draws": table(self.draws), "varied": self.varied,
                "options": {"bundle_count": self.bundle_count, "tail": self.tail}}

    @classmethod
    def from_dict(cls, doc: dict, source: str = "model") -> "ParameterDraws":
        """Read the ``uncertainty`` record; :class:`ModelFileError` naming the key if bad."""
        def arr(path, shape):
            node = doc
            try:
                for key in path.split("."):
                    node = node[key]
                a = np.array(node, dtype=float)
            except (KeyError, TypeError, ValueError):
                raise ModelFileError(f"{source}: uncertainty.{path} is missing or not a list "
                                     "of numbers") from None
            if a.shape != shape or not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ModelFileError(f"{source}: uncertainty.{path} must hold positive numbers "
                                     f"of shape {shape}, got shape {a.shape}")
            return a

        if not isinstance(doc, dict):
            raise ModelFileError(f"{source}: uncertainty must be an object")
        rates = arr("rate", (len(doc.get("rate") or ()),))
        count = int(doc.get("count", 0) or 0)
        if rates.size == 0 or count < 1:
            raise ModelFileError(f"{source}: uncertainty needs rate and count >= 1")

        def values(name, lead):
            st = np.stack([arr(f"{name}.static_rve.{n}", lead) for n in _STATIC], axis=-1)
            rf = np.stack([arr(f"{name}.rate_functions.{n}", lead + (rates.size,))
                           for n in _RATE], axis=-1)
            rf[..., 0, :] = st
            return rf

        opts = doc.get("options") or {}
        return cls(method=str(doc.get("method", "")), confidence=float(doc.get("confidence")),
                   rates=rates, centre=values("centre", ()), draws=values("draws", (count,)),
                   data_rates=arr("data.rates_per_s", (2,)), data_sizes=arr("data.sizes_m", (2,)),
                   bundle_count=opts.get("bundle_count", "ceil"), tail=opts.get("tail", "power"),
                   varied=dict(doc.get("varied") or {}))


@dataclass(frozen=True)
class PredictionIntervals:
    """Confidence intervals of predictions over a grid of (size, rate).

    ``mean``, ``std`` and ``quantiles[pf]`` are arrays of the grid's shape + (2,) holding
    [low, high] in Pa, NaN where ``supported`` is False (a rate outside the data's rates,
    ``reason``). ``count`` is the number of draws used.
    """

    confidence: float
    method: str
    count: int
    mean: np.ndarray
    std: np.ndarray
    quantiles: dict
    supported: np.ndarray
    reason: str | None


def _predictions(model, sizes, rates, pfs):
    mean, std = model.mean_std(sizes, rates)
    return [mean, std] + [model.quantile(sizes, rates, p) for p in pfs]


def prediction_intervals(model: RateDependentWeakestLink, draws: ParameterDraws, sizes, rates,
                         pfs=()) -> PredictionIntervals:
    """Intervals of mean, std and the ``pfs`` quantiles of ``model`` (see the module doc).

    ``sizes`` (m) and ``rates`` (1/s) broadcast against each other, as in
    :meth:`RateDependentWeakestLink.mean_std`.
    """
    sizes = np.asarray(sizes, float)
    rates = np.asarray(rates, float)
    pfs = [float(p) for p in pfs]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        point = _predictions(model, sizes, rates, pfs)
        centre = _predictions(draws.model(draws.centre), sizes, rates, pfs)
        ratios = []
        for v in draws.draws:
            try:
                ratios.append(np.array(_predictions(draws.model(v), sizes, rates, pfs)))
            except InputError:      # a draw outside what the model allows: left out
                continue
    if not ratios:
        raise InputError("no usable parameter draw in the model file's uncertainty record")
    log_r = np.log(np.array(ratios) / np.array(centre)[None])        # (B, 2 + P, ...)
    a = 0.5 * (1.0 - draws.confidence)
    lo, hi = np.nanquantile(log_r, [a, 1.0 - a], axis=0)
    if len(ratios) > 1:
        # The normal interval in log space, +-t s (s: the draws' std, t: Student's quantile
        # for B - 1 degrees of freedom), where it is wider: percentiles of a few draws
        # (B = 20) undercover, while the percentiles keep an asymmetric spread.
        t_s = stats.t.ppf(1.0 - a, len(ratios) - 1) * np.nanstd(log_r, axis=0, ddof=1)
        lo, hi = np.fmin(lo, -t_s), np.fmax(hi, t_s)
    bounds = np.exp(np.stack([lo, hi], axis=-1)) * np.array(point)[..., None]
    lo_r, hi_r = draws.data_rates
    supported = np.broadcast_to((rates >= lo_r * (1 - 1e-9)) & (rates <= hi_r * (1 + 1e-9)),
                                bounds.shape[1:-1])
    bounds = np.where(supported[None, ..., None], bounds, np.nan)
    reason = None
    if not supported.all():
        reason = (f"no interval outside the strain rates of the calibration data "
                  f"({lo_r:g}-{hi_r:g}/s): the data do not determine the rate dependence there")
    return PredictionIntervals(confidence=draws.confidence, method=draws.method,
                               count=len(ratios), mean=bounds[0], std=bounds[1],
                               quantiles={p: bounds[2 + k] for k, p in enumerate(pfs)},
                               supported=np.array(supported), reason=reason)


def draws_of(doc: dict, source: str = "model") -> ParameterDraws | None:
    """The draws of a model document, or None where it has no ``uncertainty`` record."""
    if "uncertainty" not in doc:
        return None
    return ParameterDraws.from_dict(doc["uncertainty"], source)
