"""What a calibration produced: the fit at each rate, the maximum-likelihood fit, the result.

:class:`RateFit` is the paper's mean-curve fit at one strain rate
(:mod:`ratescale.stats.mean_curve_fit`), :class:`MLFit` the maximum-likelihood fit over
every specimen (:mod:`ratescale.stats.ml_fit`) and :class:`FitResult` both, with the options,
the notes and what the data do not determine. Its report is built by
:mod:`ratescale.stats.fit_report`, its model and model file by
:mod:`ratescale.stats.fitted_model`. SI units (m, Pa, 1/s). No file I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ratescale.errors import InputError
from ratescale.stats import fit_report, fitted_model
from ratescale.stats import likelihood as lk
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.parameter_space import SLOTS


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

    def parameter_sets(self, source: str) -> list:
        """The fibre parameters per rate of ``source``: "mean" (the paper's mean-curve fit)
        or "ml" (maximum likelihood; :class:`InputError` where it was not run)."""
        if source == "mean":
            return [rf.params for rf in self.rate_fits]
        if source == "ml":
            if self.ml is None:
                raise InputError("source='ml' needs the maximum-likelihood fit; it was not run "
                                 "(maximum_likelihood=False / --no-ml)")
            return list(self.ml.params)
        raise InputError(f"source={source!r}: allowed 'mean' (the paper's mean-curve fit) or "
                         "'ml' (maximum likelihood)")

    def parameter_source(self, source: str = "auto") -> str:
        """Resolve ``"auto"``: the ML parameters where specimens are censored (the mean-curve
        fit can only count them at a lower bound), the paper's mean-curve ones otherwise."""
        if source == "auto":
            return "ml" if self.ml is not None and self.data.get("censored", 0) else "mean"
        return source

    def ml_moments(self, i: int, sizes) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std of σ_N [Pa] at ``sizes`` [m] of the maximum-likelihood parameters of
        rate ``i`` (the static l0 of the ML fit as l0s)."""
        return lk.moments(sizes, self.ml.params[i], self.ml.params[0].l0,
                          self.options.bundle_count)

    def model(self, source: str = "auto"):
        """The calibrated :class:`~ratescale.stats.weakest_link.RateDependentWeakestLink`
        (``source`` as :meth:`parameter_source`)."""
        return fitted_model.model_from_fit(self, source)

    def model_dict(self, source: str = "auto") -> dict:
        """The calibrated model in the ``ratescale-model/1`` format, with a ``fit`` record.

        ``source="mean"``: the parameters of the paper's mean-curve fit; ``source="ml"``:
        those of the maximum-likelihood fit; ``"auto"`` (default): see
        :meth:`parameter_source`. The ``fit`` record holds both, the ``uncertainty`` record
        (where the ML fit ran) the parameter draws of the prediction intervals.
        """
        return fitted_model.model_document(self, source)

    def report_dict(self) -> dict:
        """Parameters, their uncertainty and status, residuals, R^2, std agreement (JSON-able)."""
        return fit_report.report_dict(self)

    def report_markdown(self) -> str:
        """A human-readable fit report (Markdown tables)."""
        return fit_report.markdown_from_report(self.report_dict())
