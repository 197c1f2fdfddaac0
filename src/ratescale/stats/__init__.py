"""Statistics of strength: the grafted Gauss–Weibull RVE distribution and the rate-dependent
finite weakest-link model (``docs/equations.md`` §1 and §8.A)."""

from ratescale.stats import asymptotes
from ratescale.stats.grafted import GraftedGaussWeibull, scipy_class
from ratescale.stats.model_file import (
    example_model,
    example_model_path,
    load_model,
    model_from_dict,
    model_to_dict,
    save_model,
)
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
    "example_model",
    "example_model_path",
    "load_model",
    "model_from_dict",
    "model_to_dict",
    "save_model",
    "scipy_class",
]
