"""Statistics of strength: the grafted Gauss–Weibull RVE distribution and the rate-dependent
finite weakest-link model (spec ``equations.md`` §1 and §8.A)."""

from ratescale.stats.grafted import GraftedGaussWeibull, scipy_class

__all__ = ["GraftedGaussWeibull", "scipy_class"]
