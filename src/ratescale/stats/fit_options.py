"""The choices of a calibration: :class:`FitOptions`, shared by both fits and the report.

See ``docs/decisions/calibration.md`` for why each default is what it is.
"""

from __future__ import annotations

from dataclasses import dataclass

from ratescale.errors import InputError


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
