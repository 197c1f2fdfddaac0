"""Asymptotes of the rate-dependent finite weakest-link model (spec §1, Eqs. 26, 27).

* Eq. (26), large specimens at low rate (n ≫ 1, strength in the Weibull tail): with
  P_f = 1 − exp[−(D L/l0²)(σ/s0)^m] the strength is Weibull with scale s0 (l0²/A)^{1/m}:

      mean = s0 (l0²/A)^{1/m} Γ(1 + 1/m),
      std  = s0 (l0²/A)^{1/m} [Γ(1 + 2/m) − Γ²(1 + 1/m)]^{1/2}        (A = D², (l0/D)^{2/m})

* Eq. (27), specimens smaller than the RVE at high rate (n < 1, n_b = (D/l0s)² ≫ 1):
  std ≈ δ_G0 q(ε̇) / √n_b = δ_G0 q(ε̇) l0s / D, a D^{-1} law much steeper than D^{-2/m}.

All functions are vectorised over ``size``; lengths in m, stresses in Pa.
"""

from __future__ import annotations

import numpy as np
from scipy import special

__all__ = ["high_rate_std", "weibull_mean", "weibull_std"]


def _scale(size, l0, s0, m, length):
    size = np.asarray(size, dtype=float)
    area = size * (size if length is None else np.asarray(length, dtype=float))
    return s0 * np.exp(np.log(l0 * l0 / area) / m)


def weibull_mean(size, *, l0: float, s0: float, m: float, length=None):
    """Mean of the Weibull asymptote (companion of Eq. 26), Pa.

    Parameters
    ----------
    size : array_like
        Specimen size D, m.
    l0, s0, m : float
        RVE size (m), tail scale (Pa) and Weibull modulus of the RVE at the rate considered.
    length : array_like, optional
        Specimen length L, m (A = D·L); defaults to D.
    """
    return _scale(size, l0, s0, m, length) * special.gamma(1.0 + 1.0 / m)


def weibull_std(size, *, l0: float, s0: float, m: float, length=None):
    """Standard deviation of the Weibull asymptote, Eq. (26), Pa.

    The bracket Γ(1+2/m) − Γ²(1+1/m) is evaluated with ``gammaln`` differences because for
    large m it is a difference of two numbers close to 1 (m = 300: 1.8e-5).
    """
    m = float(m)
    g1 = special.gammaln(1.0 + 1.0 / m)
    g2 = special.gammaln(1.0 + 2.0 / m)
    bracket = np.exp(2.0 * g1) * np.expm1(g2 - 2.0 * g1)
    return _scale(size, l0, s0, m, length) * np.sqrt(bracket)


def high_rate_std(size, *, l0s: float, delta0: float, q: float = 1.0):
    """High-rate power law of the standard deviation, Eq. (27), Pa.

    Parameters
    ----------
    size : array_like
        Specimen size D, m (smaller than the RVE: n < 1, and larger than l0s: n_b > 1).
    l0s : float
        Static RVE size, m.
    delta0 : float
        Static std of the Gaussian core δ_G0, Pa.
    q : float
        Rate function q(ε̇) of the Gaussian std at the rate considered.
    """
    return delta0 * q * l0s / np.asarray(size, dtype=float)
