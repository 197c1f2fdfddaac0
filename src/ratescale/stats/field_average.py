"""Variance of the mean of the Gaussian-correlated strength field over a rectangle.

The facet-strength field h(x) of :mod:`ratescale.meso.fields` (spec §4, Eq. 22) has the
Gaussian-space correlation rho(dx) = exp(-|dx|^2 / l_a^2) over (x1, x2). A fibre bundle (Eq. 4)
averages the strengths of its fibres; where the fibres are smaller than l_a they are not
independent, and the variance of their average is that of the field's mean over the bundle's
area, not (fibre variance) / (number of fibres). This module gives that variance in closed form.

Derivation (square-integrable, separable correlation). For the mean hbar_R of a unit-variance
stationary field over the rectangle R = [0, a] x [0, b],

    Var hbar_R = (1 / (a b)^2) * int_R int_R rho(x - y) dx dy.

Because rho(dx) = exp(-dx1^2/l^2) exp(-dx2^2/l^2) factors, the quadruple integral is the
product of two double integrals over the sides, Var hbar_R = v(a/l) v(b/l), with

    v(t) = (1/L^2) int_0^L int_0^L exp(-(x - y)^2 / l^2) dx dy,   t = L / l
         = (2/L^2) int_0^L (L - u) exp(-u^2 / l^2) du
         = (2/L^2) [ L (sqrt(pi) l / 2) erf(L/l) - (l^2 / 2)(1 - exp(-L^2/l^2)) ]
         = [ sqrt(pi) t erf(t) + exp(-t^2) - 1 ] / t^2.

Limits: v(t) = 1 - t^2/6 + t^4/30 - t^6/168 + ... for t -> 0 (a point: variance 1), and
v(t) = sqrt(pi)/t - 1/t^2 + O(exp(-t^2)) for t -> inf. So for a square of side D >> l_a,
Var hbar = pi l_a^2 / D^2 (1 - 1/(sqrt(pi) D/l_a))^2: its standard deviation falls as l_a / D,
the D^-1 law of the simulated high-rate strengths. The "equivalent number of independent
fibres" of a square of side D is 1 / Var hbar, about D^2 / (pi l_a^2) for a large one: a
bundle of static RVEs of size l0s is as variable as one of independent fibres only if
l0s = sqrt(pi) l_a (42.5 um for l_a = 24 um).

The field h itself is F_GW^-1(Phi(h_hat)) of the Gaussian h_hat; its marginal is nearly Gaussian
(CoV 0.2, the Weibull tail below P = 5e-4), so its mean over R has, to first order, standard
deviation cov_h * sqrt(Var hbar_R) (:func:`field_mean_cov`). The EOLE truncation of the
generator removes about 1 % of the point variance (``fields.point_variance_error``); it is not
included here.

The field part of a specimen made of n_p weakest-link chains of side D_c
(:func:`crack_band_variance`, the "crack_band" field of the chains structure): a chain fails
where one crack forms, and that crack averages the field over its band, one link wide, not
over the chain's area. The variance of the field mean over a D_c x w band (w = min(l0s, D_c))
is v(D_c/l_a) v(w/l_a); the n_p chains' bands are independent, so their average has
v(D_c/l_a) v(w/l_a) / n_p; and the specimen's strength cannot average the field over more than
the specimen, so the variance is never below that of the whole-specimen mean:

    V_band(D; D_c, w) = max(v(D/l_a)^2, v(D_c/l_a) v(w/l_a) / n_p),   n_p = max((D/D_c)^2, 1).

One chain (D_c = D): v(D/l_a) v(w/l_a) >= v(D/l_a)^2 (v decreases, w <= D), the band's
variance; with D >> l_a, w fixed, it falls as D^-1 (std as D^-1/2, a weakest-link-like size
effect of the scatter). Many chains at fixed D_c, w: the band term falls as 1/n_p, i.e. D^-2,
the same law as the whole-specimen term (pi l_a^2 / D^2), which bounds it from below.

SI units (m). No I/O.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import integrate, special

__all__ = ["side_variance", "rectangle_variance", "square_variance", "field_mean_cov",
           "crack_band_variance", "rectangle_variance_numeric"]

#: Below this t = L/l_a the series of v(t) is used (cancellation in the closed form).
_SERIES_T = 1e-2
_SQRT_PI = math.sqrt(math.pi)


def side_variance(t) -> np.ndarray:
    """v(t): variance of the mean of a unit-variance field with correlation exp(-(dx/l)^2)
    over a segment of length L = t l (see the module docstring), for t >= 0 (array-like)."""
    t = np.asarray(t, dtype=float)
    if np.any(~(t >= 0)):
        raise ValueError("side_variance needs t = L / l_a >= 0")
    small = t < _SERIES_T
    ts = np.where(small, 1.0, t)                       # avoid 0/0 in the unused branch
    closed = (_SQRT_PI * ts * special.erf(ts) + np.expm1(-ts * ts)) / (ts * ts)
    t2 = t * t
    series = 1.0 - t2 / 6.0 + t2 * t2 / 30.0 - t2 * t2 * t2 / 168.0
    return np.where(small, series, closed)


def rectangle_variance(a, b, correlation_length: float) -> np.ndarray:
    """Var of the field mean over an a x b rectangle (m), unit point variance: v(a/l) v(b/l)."""
    la = float(correlation_length)
    if not la > 0:
        raise ValueError("correlation_length must be positive")
    return side_variance(np.asarray(a, float) / la) * side_variance(np.asarray(b, float) / la)


def square_variance(side, correlation_length: float) -> np.ndarray:
    """Var of the field mean over a square of the given side (m): v(side / l_a)^2."""
    return side_variance(np.asarray(side, float) / float(correlation_length)) ** 2


def crack_band_variance(size, chain_side, band_width, correlation_length: float) -> np.ndarray:
    """Var of the field part of a specimen of side ``size`` made of chains of side
    ``chain_side`` whose cracks average the field over ``chain_side`` x ``band_width`` bands,
    independent between the n_p = max((size/chain_side)^2, 1) chains, never below the
    whole-specimen mean's (module docstring): max(v(D/l)^2, v(D_c/l) v(w/l) / n_p). Unit
    point variance; arrays broadcast; m."""
    la = float(correlation_length)
    if not la > 0:
        raise ValueError("correlation_length must be positive")
    size, side_c, width = np.broadcast_arrays(np.asarray(size, float),
                                              np.asarray(chain_side, float),
                                              np.asarray(band_width, float))
    n_p = np.maximum((size / side_c) ** 2, 1.0)
    band = side_variance(side_c / la) * side_variance(width / la) / n_p
    return np.maximum(side_variance(size / la) ** 2, band)


def field_mean_cov(side, correlation_length: float = 24e-6, cov: float = 0.2) -> np.ndarray:
    """Coefficient of variation of the mean of h over a square of the given side (m), to first
    order in the (nearly Gaussian) marginal: cov * sqrt(v(side/l_a)^2)."""
    return float(cov) * side_variance(np.asarray(side, float) / float(correlation_length))


def rectangle_variance_numeric(a: float, b: float, correlation_length: float) -> float:
    """The same variance by adaptive quadrature of the defining double integrals (one per
    side, which the separable correlation allows), without the closed form: a test oracle."""
    la = float(correlation_length)

    def side(length: float) -> float:
        val, _ = integrate.dblquad(lambda y, x: math.exp(-((x - y) / la) ** 2), 0.0, length,
                                   0.0, length, epsabs=1e-14, epsrel=1e-11)
        return val / length ** 2

    return side(float(a)) * side(float(b))
