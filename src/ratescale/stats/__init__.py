"""Statistics of strength: the grafted Gauss–Weibull RVE distribution and the rate-dependent
finite weakest-link model (spec ``equations.md`` §1 and §8.A)."""

from ratescale.stats import asymptotes
from ratescale.stats.grafted import GraftedGaussWeibull, scipy_class
from ratescale.stats.weakest_link import (
    ExtrapolationWarning,
    RateDependentWeakestLink,
    RateFunctions,
    RVEParameters,
    StaticRVE,
    WeakestLinkStrength,
)

__all__ = [
    "ExtrapolationWarning",
    "GraftedGaussWeibull",
    "RVEParameters",
    "RateDependentWeakestLink",
    "RateFunctions",
    "StaticRVE",
    "WeakestLinkStrength",
    "asymptotes",
    "scipy_class",
]
