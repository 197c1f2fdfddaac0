"""Rate-dependent finite weakest-link model (spec §1 and §8.A, Eqs. 1, 3–10).

Symbols (``docs/equations.md`` §1): D specimen size, L its length (L = D unless given),
A = D·L, ε̇ strain rate, l0(ε̇) RVE size, l0s static RVE size, n = A/l0² number of RVEs,
n_b equivalent number of static RVEs in one RVE (fibres of the plastic bundle),
N_f = ⌈n_b⌉, f, g, p, q the rate functions of the Weibull modulus, grafting probability,
Gaussian mean and Gaussian std.

    n_b  = max{1, min(l0², A)/l0s²}                               (3), §8.A.3
    m    = N m0 f,   P_gr = (P_gr0 g / N)^N                       (5), (6); N = N_f or n_b
    μ_G  = μ_G0 p,   δ_G = δ_G0 q √(N_f − 1 + (n_b + 1 − N_f)²) / n_b      (7), (8)
    ln(1 − P_f) = max(n, 1) ln(1 − P1)                            (1)
    mean = ∫ (1 − P_f) dσ,  var = 2∫ σ (1 − P_f) dσ − mean²       (9), (10)

P1 is the grafted Gauss–Weibull distribution of :mod:`ratescale.stats.grafted` with the
rate- and size-dependent parameters (m, P_gr, μ_G, δ_G). Everything is in log-survival space,
so P_f = 1e-12 keeps full relative accuracy and sampling is exact by inversion.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy import special

from ratescale.errors import InputError
from ratescale.stats.grafted import GraftedBatch, GraftedGaussWeibull, LogQuantiles, _log1mexp

__all__ = [
    "ExtrapolationWarning",
    "RVEParameters",
    "RateDependentWeakestLink",
    "RateFunctions",
    "StaticRVE",
    "WeakestLinkStrength",
]

BUNDLE_COUNTS = ("ceil", "continuous")

# Gauss–Legendre rule used on every panel of the moment quadrature (see _moments).
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
# Panel ends as probabilities of the chain distribution: dense in both tails so that each
# panel holds a smooth, moderately varying piece of 1 − P_f. The sub-1e-14 part below the
# first point contributes ≤ 1e-14 · σ_lo to the mean and is dropped.
_BREAK_CDF = np.array([1e-14, 1e-11, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 0.04, 0.1, 0.2, 0.35, 0.5])
_BREAK_SF = np.array([0.35, 0.2, 0.1, 0.04, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-11, 1e-14, 1e-18])


class ExtrapolationWarning(RuntimeWarning):
    """A strain rate outside the rate table: the rate functions are held flat."""


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}={value!r} must be a positive number") from None
    if not math.isfinite(v) or v <= 0.0:
        raise InputError(f"{name}={value!r} must be positive and finite")
    return v


@dataclass(frozen=True)
class StaticRVE:
    """Static (quasi-static) RVE: its size and grafted Gauss–Weibull parameters (Eq. 2).

    Parameters
    ----------
    l0 : float
        Static RVE size l0s, m.
    m : float
        Weibull modulus m0 of the tail, > 0.
    p_gr : float
        Grafting probability P_gr0, in (0, 1).
    mu, delta : float
        Mean and std of the Gaussian core, μ_G0 and δ_G0, Pa (> 0).
    """

    l0: float
    m: float
    p_gr: float
    mu: float
    delta: float

    def __post_init__(self) -> None:
        for name in ("l0", "m", "mu", "delta"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        try:
            p = float(self.p_gr)
        except (TypeError, ValueError):
            raise InputError(f"p_gr={self.p_gr!r} must be a number in (0, 1)") from None
        if not 0.0 < p < 1.0:
            raise InputError(f"p_gr={self.p_gr!r} must lie in the open interval (0, 1)")
        object.__setattr__(self, "p_gr", p)


@dataclass(frozen=True)
class RateFunctions:
    """Tables of l0(ε̇), f, g, p, q over strain rate (Eqs. 5–8).

    Values between table rates are interpolated piecewise-linearly in log10(ε̇); beyond the
    ends they are held at the end values with an :class:`ExtrapolationWarning`.

    Parameters
    ----------
    rate : array_like, shape (k,)
        Strictly increasing strain rates, 1/s (> 0).
    l0 : array_like, shape (k,)
        RVE size at each rate, m (> 0).
    f, g, p, q : array_like, shape (k,)
        Rate functions of m, P_gr, μ_G and δ_G (> 0; f = g = p = q = 1 at the static rate).
    """

    rate: np.ndarray
    l0: np.ndarray
    f: np.ndarray
    g: np.ndarray
    p: np.ndarray
    q: np.ndarray

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("rate", "l0", "f", "g", "p", "q"):
            raw = getattr(self, name)
            try:
                a = np.array(raw, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise InputError(f"rate_functions.{name}={raw!r} must be a list of numbers") \
                    from None
            if a.size == 0:
                raise InputError(f"rate_functions.{name} is empty; give one value per rate")
            bad = ~np.isfinite(a) | (a <= 0)
            if bad.any():
                raise InputError(f"rate_functions.{name}[{int(np.argmax(bad))}]="
                                 f"{float(a[bad][0])!r} must be positive and finite")
            a.setflags(write=False)
            arrays[name] = a
        k = arrays["rate"].size
        for name, a in arrays.items():
            if a.size != k:
                raise InputError(f"rate_functions.{name} has {a.size} values but rate has {k}")
        d = np.diff(arrays["rate"])
        if np.any(d <= 0):
            i = int(np.argmax(d <= 0))
            raise InputError(
                f"rate_functions.rate must be strictly increasing: rate[{i}]="
                f"{float(arrays['rate'][i])!r} is followed by "
                f"rate[{i + 1}]={float(arrays['rate'][i + 1])!r}")
        for name, a in arrays.items():
            object.__setattr__(self, name, a)

    @classmethod
    def constant(cls, l0: float) -> RateFunctions:
        """Rate-independent functions (f = g = p = q = 1, l0 fixed) valid at every rate."""
        return cls(rate=[1.0], l0=[l0], f=[1.0], g=[1.0], p=[1.0], q=[1.0])

    def at(self, rate) -> dict[str, np.ndarray]:
        """Interpolated l0, f, g, p, q at the given rate(s), 1/s; arrays of rate's shape."""
        r = np.asarray(rate, dtype=float)
        if np.any(~np.isfinite(r) | (r <= 0)):
            bad = float(r[~np.isfinite(r) | (r <= 0)].ravel()[0])
            raise InputError(f"strain rate {bad!r} must be positive and finite (1/s)")
        lr = np.log10(r)
        table = np.log10(self.rate)
        if self.rate.size > 1 and (np.any(lr < table[0]) or np.any(lr > table[-1])):
            outside = r[(lr < table[0]) | (lr > table[-1])].ravel()
            warnings.warn(
                f"strain rate {outside[0]:g}/s lies outside the rate table "
                f"[{self.rate[0]:g}, {self.rate[-1]:g}]/s; the rate functions are held at "
                "their end values", ExtrapolationWarning, stacklevel=3)
        if self.rate.size == 1:
            return {n: np.broadcast_to(getattr(self, n)[0], r.shape).copy()
                    for n in ("l0", "f", "g", "p", "q")}
        return {n: np.interp(lr, table, getattr(self, n)) for n in ("l0", "f", "g", "p", "q")}


@dataclass(frozen=True)
class RVEParameters:
    """Rate- and size-dependent parameters of one RVE (Eqs. 3, 5–8), arrays of one shape.

    Attributes
    ----------
    l0 : RVE size l0(ε̇), m.
    n : number of RVEs A/l0² (may be < 1; the chain exponent is max(n, 1)).
    n_b : equivalent number of static RVEs in one RVE (≥ 1).
    n_f : number of fibres ⌈n_b⌉.
    m, log_p_gr, mu, delta : grafted parameters of the RVE (ln P_gr; μ_G and δ_G in Pa).
    """

    l0: np.ndarray
    n: np.ndarray
    n_b: np.ndarray
    n_f: np.ndarray
    m: np.ndarray
    log_p_gr: np.ndarray
    mu: np.ndarray
    delta: np.ndarray


@lru_cache(maxsize=4096)
def _grafted(m: float, log_p_gr: float, mu: float, delta: float, tail: str):
    # The graft root solve is the only non-vectorised step; curves repeat parameter sets
    # (every size with A ≥ l0² shares one RVE), so cache them.
    return GraftedGaussWeibull.from_log_p_gr(m=m, log_p_gr=log_p_gr, mu=mu, delta=delta,
                                             tail=tail)


def _chain_rve_logs(log_q, log_p, k):
    """ln P1 and ln(1 − P1) of one RVE for chain probabilities (ln P_f, ln(1 − P_f)).

    1 − P_f = (1 − P1)^k  ⇒  ln(1 − P1) = ln(1 − P_f)/k. Where P_f is tiny its log is the
    accurate input: 1 − (1 − q)^{1/k} = (q/k)(1 + (k − 1) q/(2k) + …).
    """
    log_sf1 = log_p / k
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        small = log_q + np.log1p((k - 1) / (2 * k) * np.exp(log_q)) - np.log(k)
        log_cdf1 = np.where(log_q < -30.0, small, _log1mexp(np.minimum(log_sf1, 0.0)))
    return log_cdf1, log_sf1


def _moments(batch: GraftedBatch, k: np.ndarray):
    """Mean and std of the chains (Eqs. 9, 10) for P RVE distributions at once.

    Parameters
    ----------
    batch : GraftedBatch of P RVE distributions.
    k : array, shape (P,) — chain exponents max(n, 1).

    Notes
    -----
    Gauss–Legendre panels between chain quantiles (and at σ_gr, where 1 − P_f has a kink in
    its second derivative). Moments are taken about c = ppf(1e-14) so the variance does not
    come out of a difference of large numbers: E[X − c] = ∫_c (1 − P_f) − ∫^c P_f and
    E[(X − c)²] = 2∫_c (x − c)(1 − P_f) + 2∫^c (c − x) P_f, with the ∫^c terms ≤ 1e-14 c.
    """
    k = k[:, None]
    cdf_breaks = _BREAK_CDF
    m_min = float(np.min(batch.m))
    if m_min < 1.0:
        # In the power tail x ∝ q^{1/m}: probabilities a factor 10 apart are a factor 10^{1/m}
        # apart in x, and across such a panel the x^m singularity at 0 spoils GL16 (m = 0.1:
        # 3e-5 error in the std). Steps of 10^m in probability keep every tail panel within a
        # factor 10 in x (GL16 error ~1e-9 of the panel's share). Only for m < 1; capped at
        # 1000 breaks (full refinement down to m = 0.015) so memory stays bounded.
        decades = math.log10(_BREAK_CDF[-1] / _BREAK_CDF[0])
        count = min(int(math.ceil(decades / m_min)) + 1, 1000)
        cdf_breaks = np.union1d(_BREAK_CDF, np.geomspace(_BREAK_CDF[0], _BREAK_CDF[-1], count))
    lq = np.concatenate([np.log(cdf_breaks), np.log1p(-_BREAK_SF)])[None, :]
    lp = np.concatenate([np.log1p(-cdf_breaks), np.log(_BREAK_SF)])[None, :]
    lc1, ls1 = _chain_rve_logs(lq, lp, k)
    breaks = batch._ppf_log(lc1, ls1)  # (P, B), increasing along axis 1
    c = breaks[:, :1]
    gr = np.clip(batch.sigma_gr, c, breaks[:, -1:])
    breaks = np.sort(np.concatenate([breaks, gr], axis=1), axis=1)
    a, b = breaks[:, :-1], breaks[:, 1:]
    half = 0.5 * (b - a)
    x = (0.5 * (a + b))[..., None] + half[..., None] * _GL_NODES  # (P, panels, 16)
    w = half[..., None] * _GL_WEIGHTS
    shape = x.shape
    sf = np.exp(k[:, :, None] * batch.logsf(x.reshape(shape[0], -1)).reshape(shape))
    y = x - c[..., None]
    e1 = np.sum(w * sf, axis=(1, 2))
    e2 = 2.0 * np.sum(w * y * sf, axis=(1, 2))
    mean = c[:, 0] + e1
    var = np.maximum(e2 - e1 * e1, 0.0)
    return mean, np.sqrt(var)


@dataclass(frozen=True)
class WeakestLinkStrength(LogQuantiles):
    """Distribution of the nominal strength of one specimen at one rate (Eq. 1).

    1 − P_f(σ) = [1 − P1(σ)]^k with k = max(n, 1) and P1 the grafted RVE distribution
    :attr:`rve`. Methods are vectorised over their argument; stresses in Pa.

    Attributes
    ----------
    rve : GraftedGaussWeibull — strength distribution of one RVE at this rate and size.
    size, length, rate : float — D (m), L (m), ε̇ (1/s).
    l0, n, n_b : float — RVE size (m), number of RVEs, equivalent static RVEs per RVE.
    n_f : int — fibres in the bundle, ⌈n_b⌉.
    """

    rve: GraftedGaussWeibull
    size: float
    length: float
    rate: float
    l0: float
    n: float
    n_b: float
    n_f: int

    # parameters of the RVE distribution, with the names of the specification
    @property
    def m(self) -> float:
        """Weibull modulus of the RVE tail, Eq. (5)."""
        return self.rve.m

    @property
    def p_gr(self) -> float:
        """Grafting probability of the RVE, Eq. (6) (0.0 when it underflows; see log_p_gr)."""
        return self.rve.p_gr

    @property
    def log_p_gr(self) -> float:
        """ln P_gr of the RVE (finite even where P_gr underflows)."""
        return self.rve.log_p_gr

    @property
    def mu(self) -> float:
        """Mean of the Gaussian core, Eq. (7), Pa."""
        return self.rve.mu

    @property
    def delta(self) -> float:
        """Std of the Gaussian core, Eq. (8), Pa."""
        return self.rve.delta

    @property
    def exponent(self) -> float:
        """Chain exponent max(n, 1)."""
        return max(self.n, 1.0)

    def logsf(self, x):
        """ln(1 − P_f(x)) = max(n, 1) ln(1 − P1(x))."""
        return self.exponent * self.rve.logsf(x)

    def sf(self, x):
        """1 − P_f(x)."""
        return np.exp(self.logsf(x))

    def logcdf(self, x):
        """ln P_f(x), accurate for tiny P_f."""
        return _log1mexp(np.minimum(self.logsf(x), 0.0))

    def cdf(self, x):
        """Failure probability P_f(x), Eq. (1)."""
        return -np.expm1(self.logsf(x))

    def logpdf(self, x):
        """ln of dP_f/dx, 1/Pa."""
        k = self.exponent
        with np.errstate(divide="ignore", invalid="ignore"):
            return math.log(k) + self.rve.logpdf(x) + (k - 1.0) * self.rve.logsf(x)

    def pdf(self, x):
        """Density dP_f/dx, 1/Pa."""
        return np.exp(self.logpdf(x))

    def _ppf_log(self, log_q, log_p):
        lc1, ls1 = _chain_rve_logs(np.asarray(log_q, float), np.asarray(log_p, float),
                                   self.exponent)
        return self.rve._ppf_log(lc1, ls1)

    def ppf_from_normal(self, z):
        """P_f⁻¹(Φ(z)) for standard normal variates z, accurate in both deep tails."""
        z = np.asarray(z, dtype=float)
        return self._ppf_log(special.log_ndtr(z), special.log_ndtr(-z))

    def sample(self, size=None, rng: np.random.Generator | None = None):
        """Exact draws by inversion; ``rng`` is a required numpy.random.Generator."""
        if not isinstance(rng, np.random.Generator):
            raise InputError(f"rng={rng!r} must be a numpy.random.Generator")
        return self.ppf_from_normal(rng.standard_normal(size))

    @cached_property
    def _mean_std(self) -> tuple[float, float]:
        # cached_property writes to the instance __dict__, which a frozen dataclass allows.
        mean, std = _moments(GraftedBatch([self.rve]), np.array([self.exponent]))
        return float(mean[0]), float(std[0])

    def mean(self) -> float:
        """Mean strength, Eq. (9), Pa."""
        return self._mean_std[0]

    def std(self) -> float:
        """Standard deviation of strength, Eq. (10), Pa."""
        return self._mean_std[1]

    def var(self) -> float:
        """Variance of strength, Pa²."""
        return self.std() ** 2

    def median(self) -> float:
        """Median strength, Pa."""
        return float(self.ppf(0.5))


@dataclass(frozen=True)
class RateDependentWeakestLink:
    """The rate-dependent finite weakest-link model of a calibrated material.

    Parameters
    ----------
    static_rve : StaticRVE
        l0s and (m0, P_gr0, μ_G0, δ_G0).
    rate_functions : RateFunctions
        Tables of l0, f, g, p, q over strain rate.
    bundle_count : {"ceil", "continuous"}
        N in Eqs. (5)–(6): ⌈n_b⌉ (spec §8.A.4 default) or the continuous n_b.
    tail : {"power", "weibull"}
        Tail form of the grafted RVE distribution.

    Examples
    --------
    >>> model = RateDependentWeakestLink(
    ...     static_rve=StaticRVE(l0=2e-5, m=30, p_gr=5e-4, mu=1.3e8, delta=2.6e7),
    ...     rate_functions=RateFunctions.constant(2e-5))
    >>> s = model.strength(size=1e-4, rate=1.0)
    >>> round(s.n)
    25
    """

    static_rve: StaticRVE
    rate_functions: RateFunctions
    bundle_count: str = "ceil"
    tail: str = "power"

    def __post_init__(self) -> None:
        if not isinstance(self.static_rve, StaticRVE):
            raise InputError("static_rve must be a StaticRVE")
        if not isinstance(self.rate_functions, RateFunctions):
            raise InputError("rate_functions must be a RateFunctions")
        if self.bundle_count not in BUNDLE_COUNTS:
            raise InputError(f"bundle_count={self.bundle_count!r} is not allowed; "
                             f"allowed: {', '.join(map(repr, BUNDLE_COUNTS))}")
        if self.tail not in ("power", "weibull"):
            raise InputError(f"tail={self.tail!r} is not allowed; allowed: 'power', 'weibull'")
        bad = self.static_rve.p_gr * self.rate_functions.g >= 1.0
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"rate_functions.g[{i}]={float(self.rate_functions.g[i])!r} makes "
                             f"P_gr0·g = {self.static_rve.p_gr * self.rate_functions.g[i]:g}; "
                             "allowed: P_gr0·g < 1")

    # ------------------------------------------------------------------ parameters
    def rve_parameters(self, size, rate, length=None) -> RVEParameters:
        """RVE parameters (Eqs. 3, 5–8) for sizes D (m) and rates ε̇ (1/s), broadcast."""
        size = np.asarray(size, dtype=float)
        if np.any(~np.isfinite(size) | (size <= 0)):
            bad = float(size[~np.isfinite(size) | (size <= 0)].ravel()[0])
            raise InputError(f"size {bad!r} must be a positive finite length (m)")
        if length is None:
            length = size
        length = np.asarray(length, dtype=float)
        if np.any(~np.isfinite(length) | (length <= 0)):
            raise InputError(f"length {length!r} must be a positive finite length (m)")
        rf = self.rate_functions.at(rate)
        size, length, *vals = np.broadcast_arrays(size, length, *(rf[k] for k in
                                                                    ("l0", "f", "g", "p", "q")))
        l0, f, g, p, q = vals
        s = self.static_rve
        area = size * length
        n = area / l0**2
        if not np.all(np.isfinite(n)):
            # A = D·L or A/l0² beyond the largest double: no chain the model can represent.
            i = int(np.flatnonzero(~np.isfinite(n))[0])
            limit = math.sqrt(np.finfo(float).max) * float(l0.flat[i])
            raise InputError(f"size {float(size.flat[i])!r} m: the number of RVEs A/l0² "
                             f"(l0 = {float(l0.flat[i]):.4g} m) exceeds the largest double; "
                             f"the model represents square specimens up to about "
                             f"{limit:.3g} m at this rate")
        n_b = np.maximum(1.0, np.minimum(l0**2, area) / s.l0**2)
        # Rounding of min(l0², A)/l0s² must not add a fibre (4.000000000001 → 4, not 5).
        n_f = np.ceil(n_b * (1.0 - 4 * np.finfo(float).eps))
        big_n = n_f if self.bundle_count == "ceil" else n_b
        m = big_n * s.m * f
        log_p_gr = big_n * (math.log(s.p_gr) + np.log(g) - np.log(big_n))
        mu = s.mu * p
        frac = n_b + 1.0 - n_f
        delta = s.delta * q * np.sqrt(n_f - 1.0 + frac**2) / n_b
        return RVEParameters(l0=l0, n=n, n_b=n_b, n_f=n_f, m=m, log_p_gr=log_p_gr, mu=mu,
                             delta=delta)

    def _rves(self, par: RVEParameters):
        return [_grafted(float(m), float(lp), float(mu), float(d), self.tail)
                for m, lp, mu, d in zip(par.m.ravel(), par.log_p_gr.ravel(), par.mu.ravel(),
                                        par.delta.ravel())]

    def strength(self, size, rate, length=None) -> WeakestLinkStrength:
        """Strength distribution of a specimen of size D (m) at strain rate ε̇ (1/s).

        Parameters
        ----------
        size : float
            Specimen size D, m.
        rate : float
            Strain rate, 1/s.
        length : float, optional
            Specimen length L, m (A = D·L); defaults to D (square specimens, spec §7).
        """
        if np.ndim(size) or np.ndim(rate):
            raise InputError("strength() takes one size and one rate; use mean_std() for curves")
        par = self.rve_parameters(size, rate, length)
        rve = self._rves(par)[0]
        return WeakestLinkStrength(
            rve=rve, size=float(size), length=float(size if length is None else length),
            rate=float(rate), l0=float(par.l0), n=float(par.n), n_b=float(par.n_b),
            n_f=int(par.n_f))

    def mean_std(self, sizes, rate, length=None):
        """Mean and std of strength (Eqs. 9, 10) over arrays of sizes and rates (broadcast).

        Returns
        -------
        mean, std : ndarray, Pa, of the broadcast shape of ``sizes`` and ``rate``.
        """
        par = self.rve_parameters(sizes, rate, length)
        shape = par.n.shape
        batch = GraftedBatch(self._rves(par))
        mean, std = _moments(batch, np.maximum(par.n.ravel(), 1.0))
        return mean.reshape(shape), std.reshape(shape)

    def quantile(self, sizes, rate, pf: float, length=None):
        """Stress with failure probability ``pf`` (a design strength), Pa, over arrays of sizes
        and rates (broadcast); the same numbers as ``strength(D, rate).ppf(pf)``."""
        pf = float(pf)
        if not 0.0 < pf < 1.0:
            raise InputError(f"pf={pf!r} must lie in the open interval (0, 1)")
        par = self.rve_parameters(sizes, rate, length)
        k = np.maximum(par.n.ravel(), 1.0)[:, None]
        lc1, ls1 = _chain_rve_logs(np.full(k.shape, math.log(pf)),
                                   np.full(k.shape, math.log1p(-pf)), k)
        return GraftedBatch(self._rves(par))._ppf_log(lc1, ls1)[:, 0].reshape(par.n.shape)

    def mean(self, sizes, rate, length=None):
        """Mean strength (Eq. 9), Pa, vectorised over sizes and rates."""
        return self.mean_std(sizes, rate, length)[0]

    def std(self, sizes, rate, length=None):
        """Standard deviation of strength (Eq. 10), Pa, vectorised over sizes and rates."""
        return self.mean_std(sizes, rate, length)[1]
