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

__all__ = ["ParameterDraws", "PredictionIntervals", "prediction_intervals", "ModelFormError",
           "JointUncertainty", "PARAM_LOG_VAR_CAP"]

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
    about: str | None = None

    @property
    def description(self) -> str:
        """Where the intervals come from, for a caption: "from 20 bootstrap draws of the fit"
        or the joint calibration's own sentence."""
        return self.about or f"from {self.count} {self.method} draws of the fit"


def _predictions(model, sizes, rates, pfs):
    mean, std = model.mean_std(sizes, rates)
    return [mean, std] + [model.quantile(sizes, rates, p) for p in pfs]


def prediction_intervals(model: RateDependentWeakestLink, draws: ParameterDraws, sizes, rates,
                         pfs=()) -> PredictionIntervals:
    """Intervals of mean, std and the ``pfs`` quantiles of ``model`` (see the module doc).

    ``sizes`` (m) and ``rates`` (1/s) broadcast against each other, as in
    :meth:`RateDependentWeakestLink.mean_std`.
    """
    if isinstance(draws, JointUncertainty):
        return draws.intervals(model.joint, sizes, rates, pfs)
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
    if "structure" in doc:      # the joint calibration's record (JointUncertainty)
        return JointUncertainty.from_dict(doc["uncertainty"], source)
    return ParameterDraws.from_dict(doc["uncertainty"], source)


# --------------------------------------------------------------------------------------------
# The joint ("chains") calibration: delta method plus the model-form error measured out of
# sample (ratescale.stats.joint_fit computes both; this is what a model file keeps of them)
# --------------------------------------------------------------------------------------------
#: Largest parameter variance of a predicted log mean, log std or log quantile: a direction
#: the data leave flat (a floored eigenvalue of the fit's curvature) would give an unbounded
#: variance; capped at a factor e either way (the identifiability threshold of ratescale fit).
PARAM_LOG_VAR_CAP = 1.0
JOINT_METHOD = "delta method + out-of-sample model-form error"


def _floats(node, name: str, source: str, shape=None, positive=False, nonnegative=False):
    try:
        a = np.array(node, dtype=float)
    except (TypeError, ValueError):
        raise ModelFileError(f"{source}: uncertainty.{name} is missing or not a list of "
                             "numbers") from None
    if a.dtype == object or (shape is not None and a.shape != shape) or \
            not np.all(np.isfinite(a)) or (positive and np.any(a <= 0)) or \
            (nonnegative and np.any(a < 0)):
        want = " positive" if positive else (" non-negative" if nonnegative else "")
        raise ModelFileError(f"{source}: uncertainty.{name} must hold finite{want} numbers"
                             + (f" of shape {shape}" if shape is not None else "")
                             + f", got shape {a.shape}")
    return a


@dataclass(frozen=True)
class ModelFormError:
    """Out-of-sample log-errors of the mean and std at a left-out size, per rate, and the
    band variances (sampling variance removed) per unit of extrapolation distance
    (:func:`ratescale.stats.joint_fit.model_form_error` measures them)."""

    rates: np.ndarray
    left_out_size: float
    distance: float                  # doublings from the remaining largest size
    mean_log_error: np.ndarray       # ln(pred/obs) per rate
    std_log_error: np.ndarray
    mean_var: np.ndarray             # band variance per rate (at the left-out distance)
    std_var: np.ndarray
    seconds: float = 0.0

    def at(self, rate: float, distance: float) -> tuple[float, float]:
        """(variance of ln mean, of ln std) at ``rate`` and an extrapolation ``distance`` in
        doublings beyond the largest training size: the band of the nearest rate (in log),
        scaled by (distance / left-out distance)^2; 0 for interpolation (distance <= 0)."""
        if distance <= 0 or self.distance <= 0:
            return 0.0, 0.0
        x = np.log10(self.rates)
        i = int(np.argmin(np.abs(x - np.log10(rate))))
        s = (distance / self.distance) ** 2
        return float(self.mean_var[i] * s), float(self.std_var[i] * s)

    def to_dict(self) -> dict:
        return {"left_out_size_m": float(self.left_out_size),
                "distance_doublings": float(self.distance),
                "rates_per_s": [float(v) for v in self.rates],
                "mean_log_error": [float(v) for v in self.mean_log_error],
                "std_log_error": [float(v) for v in self.std_log_error],
                "mean_variance": [float(v) for v in self.mean_var],
                "std_variance": [float(v) for v in self.std_var]}

    @classmethod
    def from_dict(cls, doc, source: str = "model") -> "ModelFormError":
        if not isinstance(doc, dict):
            raise ModelFileError(f"{source}: uncertainty.model_form must be an object or null")
        rates = _floats(doc.get("rates_per_s"), "model_form.rates_per_s", source,
                        positive=True)
        if rates.ndim != 1 or rates.size == 0:
            raise ModelFileError(f"{source}: uncertainty.model_form.rates_per_s must be a "
                                 "non-empty list")
        k = (rates.size,)
        return cls(rates=rates,
                   left_out_size=float(_floats(doc.get("left_out_size_m"),
                                               "model_form.left_out_size_m", source, (),
                                               positive=True)),
                   distance=float(_floats(doc.get("distance_doublings"),
                                          "model_form.distance_doublings", source, (),
                                          positive=True)),
                   mean_log_error=_floats(doc.get("mean_log_error"),
                                          "model_form.mean_log_error", source, k),
                   std_log_error=_floats(doc.get("std_log_error"), "model_form.std_log_error",
                                         source, k),
                   mean_var=_floats(doc.get("mean_variance"), "model_form.mean_variance",
                                    source, k, nonnegative=True),
                   std_var=_floats(doc.get("std_variance"), "model_form.std_variance", source,
                                   k, nonnegative=True))


@dataclass(frozen=True)
class JointCells:
    """Predictions at several sizes of one rate with their intervals ((S, 2) [low, high], Pa)
    and the variance budget of each (log scale)."""

    sizes: np.ndarray
    rate: float
    mean: np.ndarray
    std: np.ndarray
    quantiles: dict
    mean_interval: np.ndarray
    std_interval: np.ndarray
    quantile_intervals: dict
    budgets: list


@dataclass(frozen=True)
class JointUncertainty:
    """What the prediction intervals of a joint ("chains") calibration need, as its model
    file keeps it (the ``uncertainty`` record of a file with a ``structure`` record).

    In log space a prediction's variance is the sum of

    1. the parameter part: the delta method with the fit's covariance (``names`` order),
       capped at :data:`PARAM_LOG_VAR_CAP`;
    2. the model-form part measured out of sample (:class:`ModelFormError`): zero up to the
       largest calibrated size, growing as the square of the distance beyond it in doublings;
       for a quantile q of mean m and std s the mean's and the std's parts added as standard
       deviations (q = m + k s, both errors in the worst common direction):
       sd = (m/q) sd_m + (|q - m|/q) sd_s;
    3. with ``counts`` (a cell of n specimens, the held-out check) the sampling error of the
       cell's statistic: (s/m)^2/n for the mean, 1/(2(n - 1)) for the std,
       P(1 - P)/(n f(q)^2 q^2) for the empirical quantile.

    The interval is exp(+-z sqrt(variance)) times the prediction, z the normal quantile of
    ``confidence``. None outside the calibrated rates (the chain length's power law is not
    determined there).
    """

    names: tuple
    covariance: np.ndarray
    confidence: float
    data_sizes: np.ndarray
    data_rates: np.ndarray
    model_form: ModelFormError | None = None
    method: str = JOINT_METHOD
    count: int = 0

    @property
    def about(self) -> str:
        return ("from the fit's parameter covariance (delta method) and the model-form error "
                "measured out of sample" if self.model_form is not None else
                "from the fit's parameter covariance (delta method) only: the model-form error "
                "was not measured (it needs three calibrated sizes)")

    @classmethod
    def from_fit(cls, fit, model_form: ModelFormError | None = None) -> "JointUncertainty":
        """Of a :class:`ratescale.stats.joint_fit.JointFit` and its model-form error."""
        sizes = fit.data.all_sizes
        cov = np.where(np.isfinite(fit.covariance), fit.covariance, 0.0)
        return cls(names=tuple(fit.names), covariance=cov,
                   confidence=float(fit.options.confidence),
                   data_sizes=np.array([sizes[0], sizes[-1]], float),
                   data_rates=np.array([fit.data.rates[0], fit.data.rates[-1]], float),
                   model_form=model_form)

    def to_dict(self) -> dict:
        return {"method": self.method, "confidence": self.confidence,
                "about": self.about + "; a prediction's interval is exp(+-z sqrt(v)) times it, "
                         "v the sum of the parameter and model-form variances of its log "
                         "(docs/model-format.md); none outside the data's rates",
                "data": {"rates_per_s": [float(v) for v in self.data_rates],
                         "sizes_m": [float(v) for v in self.data_sizes]},
                "parameters": list(self.names),
                "covariance": [[float(v) for v in row] for row in self.covariance],
                "model_form": None if self.model_form is None else self.model_form.to_dict()}

    @classmethod
    def from_dict(cls, doc, source: str = "model") -> "JointUncertainty":
        """Read the record; :class:`ModelFileError` naming the key where it is malformed."""
        if not isinstance(doc, dict):
            raise ModelFileError(f"{source}: uncertainty must be an object")
        allowed = ("method", "confidence", "about", "data", "parameters", "covariance",
                   "model_form")
        unknown = sorted(set(doc) - set(allowed))
        if unknown:
            raise ModelFileError(f"{source}: unknown key uncertainty.{unknown[0]}; allowed: "
                                 f"{', '.join(allowed)}")
        if doc.get("method") != JOINT_METHOD:
            raise ModelFileError(f"{source}: uncertainty.method={doc.get('method')!r}: a "
                                 f"structure model's record has {JOINT_METHOD!r}")
        names = doc.get("parameters")
        if not isinstance(names, list) or not names or \
                not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise ModelFileError(f"{source}: uncertainty.parameters must be a list of distinct "
                                 "parameter names")
        k = len(names)
        cov = _floats(doc.get("covariance"), "covariance", source, (k, k))
        if not np.allclose(cov, cov.T, rtol=1e-9, atol=0.0) or np.any(np.diag(cov) < 0):
            raise ModelFileError(f"{source}: uncertainty.covariance must be symmetric with a "
                                 "non-negative diagonal")
        conf = doc.get("confidence")
        if isinstance(conf, bool) or not isinstance(conf, (int, float)) or not 0 < conf < 1:
            raise ModelFileError(f"{source}: uncertainty.confidence={conf!r} must lie in (0, 1)")
        data = doc.get("data") if isinstance(doc.get("data"), dict) else {}
        mf = doc.get("model_form")
        return cls(names=tuple(names), covariance=cov, confidence=float(conf),
                   data_sizes=_floats(data.get("sizes_m"), "data.sizes_m", source, (2,),
                                      positive=True),
                   data_rates=_floats(data.get("rates_per_s"), "data.rates_per_s", source,
                                      (2,), positive=True),
                   model_form=None if mf is None else ModelFormError.from_dict(mf, source))

    # ---------------------------------------------------------------- predictions
    def _covariance_for(self, names) -> np.ndarray:
        try:
            idx = [self.names.index(n) for n in names]
        except ValueError:
            raise ModelFileError("the uncertainty record's parameters "
                                 f"({', '.join(self.names)}) are not the model's "
                                 f"({', '.join(names)})") from None
        if len(idx) != len(self.names):
            raise ModelFileError("the uncertainty record has parameters the model has not")
        return self.covariance[np.ix_(idx, idx)]

    def cells(self, joint, sizes, rate: float, pfs=(), counts=None) -> JointCells:
        """Mean, std and the ``pfs`` quantiles at ``sizes`` (m) and one ``rate`` of the
        :class:`~ratescale.stats.joint_model.JointModel` ``joint``, with their intervals
        (see the class docstring); ``counts``: specimens per cell (the prediction interval
        of a cell's statistic), None: of the distribution's own."""
        from ratescale.stats.joint_model import JointModel

        sizes = np.atleast_1d(np.asarray(sizes, float))
        pfs = [float(p) for p in pfs]
        rate = float(rate)
        cov = self._covariance_for(joint.structure.names)
        x = joint.x
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            cd = joint.cell(sizes, rate)
            mean, std = cd.moments()
            q = {p: np.array([cd.quantile(j, p) for j in range(sizes.size)]) for p in pfs}
            lpdf = {}        # log density at each quantile (for a cell's sampling part)
            for p in pfs:
                lpdf[p] = np.array([cd.log_pdf(j, q[p][j:j + 1])[0]
                                    for j in range(sizes.size)])
            grads = {k: np.zeros((sizes.size, x.size)) for k in ["mean", "std"] + pfs}
            for j in np.flatnonzero(np.diag(cov) > 0):
                h = 1e-4 * max(1.0, abs(float(x[j])))
                out = []
                for sgn in (1.0, -1.0):
                    xx = x.copy()
                    xx[j] += sgn * h
                    c2 = JointModel(joint.structure, xx, joint.x_ref).cell(sizes, rate)
                    m2, s2 = c2.moments()
                    # the quantiles of the perturbed model themselves (a bisection each where
                    # a specimen is many chains): the far tail of the mixed distribution is a
                    # quadrature whose density there is too coarse for the implicit function
                    out.append((np.log(m2), np.log(s2),
                                {p: np.log([c2.quantile(i, p) for i in range(sizes.size)])
                                 for p in pfs}))
                grads["mean"][:, j] = (out[0][0] - out[1][0]) / (2 * h)
                grads["std"][:, j] = (out[0][1] - out[1][1]) / (2 * h)
                for p in pfs:
                    grads[p][:, j] = (out[0][2][p] - out[1][2][p]) / (2 * h)
        var_raw = {k: np.maximum(np.einsum("ij,jk,ik->i", g, cov, g), 0.0)
                   for k, g in grads.items()}
        var_par = {k: np.minimum(v, PARAM_LOG_VAR_CAP) for k, v in var_raw.items()}
        d_max = float(self.data_sizes[1])
        distance = np.maximum(np.log2(sizes / d_max), 0.0)
        vm = np.zeros(sizes.size)
        vs = np.zeros(sizes.size)
        if self.model_form is not None:
            for i, dist in enumerate(distance):
                vm[i], vs[i] = self.model_form.at(rate, float(dist))
        var_mod = {"mean": vm, "std": vs}
        for p in pfs:
            var_mod[p] = (mean / q[p] * np.sqrt(vm) + np.abs(q[p] - mean) / q[p] * np.sqrt(vs)) ** 2
        zero = np.zeros(sizes.size)
        if counts is None:
            var_smp = {k: zero for k in var_par}
        else:
            n = np.broadcast_to(np.asarray(counts, float), sizes.shape)
            var_smp = {"mean": (std / mean) ** 2 / n, "std": 1.0 / (2.0 * (n - 1.0))}
            for p in pfs:
                var_smp[p] = p * (1 - p) / n * np.exp(-2.0 * lpdf[p]) / q[p] ** 2
        z = stats.norm.ppf(0.5 + 0.5 * self.confidence)

        def band(centre, key):
            half = z * np.sqrt(var_par[key] + var_mod[key] + var_smp[key])
            return np.stack([centre * np.exp(-half), centre * np.exp(half)], axis=-1)

        budgets = []
        for i in range(sizes.size):
            keys = ["mean", "std"] + pfs
            budgets.append({
                "param": [float(var_par[k][i]) for k in keys[:2]],
                "param_capped": bool(any(var_raw[k][i] > var_par[k][i] for k in keys)),
                "sampling": [float(var_smp[k][i]) for k in keys[:2]],
                "model_form": [float(var_mod[k][i]) for k in keys[:2]],
                "quantiles": {f"{p:g}": {"param": float(var_par[p][i]),
                                         "model_form": float(var_mod[p][i]),
                                         "sampling": float(var_smp[p][i])} for p in pfs},
                "distance_doublings": float(distance[i])})
        return JointCells(sizes=sizes, rate=rate, mean=mean, std=std, quantiles=q,
                          mean_interval=band(mean, "mean"), std_interval=band(std, "std"),
                          quantile_intervals={p: band(q[p], p) for p in pfs},
                          budgets=budgets)

    def intervals(self, joint, sizes, rates, pfs=()) -> PredictionIntervals:
        """:class:`PredictionIntervals` over the broadcast grid of ``sizes`` (m) and
        ``rates`` (1/s), as :func:`prediction_intervals` gives the paper model's."""
        d, r = np.broadcast_arrays(np.asarray(sizes, float), np.asarray(rates, float))
        pfs = [float(p) for p in pfs]
        nan = np.full(d.shape + (2,), np.nan)
        mean, std = nan.copy(), nan.copy()
        quant = {p: nan.copy() for p in pfs}
        lo_r, hi_r = self.data_rates
        supported = (r >= lo_r * (1 - 1e-9)) & (r <= hi_r * (1 + 1e-9))
        for rate in np.unique(r[supported]):
            at = supported & (r == rate)
            c = self.cells(joint, d[at], float(rate), pfs)
            mean[at], std[at] = c.mean_interval, c.std_interval
            for p in pfs:
                quant[p][at] = c.quantile_intervals[p]
        reason = None
        if not supported.all():
            reason = (f"no interval outside the strain rates of the calibration data "
                      f"({lo_r:g}-{hi_r:g}/s): the data do not determine the rate dependence "
                      "there")
        return PredictionIntervals(confidence=self.confidence, method=self.method, count=0,
                                   mean=mean, std=std, quantiles=quant,
                                   supported=np.array(supported), reason=reason,
                                   about=self.about)
