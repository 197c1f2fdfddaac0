"""Grafted Gauss–Weibull distribution of the strength of one RVE (spec §1, Eqs. 2a, 2b).

Symbols (``docs/equations.md`` §1): ``m`` Weibull modulus of the tail, ``p_gr`` grafting
probability P_gr, ``mu``/``delta`` mean and std of the Gaussian core (μ_G, δ_G),
``sigma_gr`` graft point, ``s0`` scale of the tail, ``r_f`` normalisation of the core.

    P1(σ) = (σ/s0)^m                       (power tail, default)     0 ≤ σ ≤ σ_gr
          = 1 − exp[−(σ/s0)^m]             (``tail="weibull"``)
    P1(σ) = P_gr + r_f [Φ(z) − Φ(z_gr)],   z = (σ − μ)/δ             σ > σ_gr

σ_gr, s0 and r_f follow from P1(σ_gr) = P_gr, P1(∞) = 1 and continuity of the pdf at σ_gr.

Everything is computed in log space (``log P_gr`` is stored, not only ``P_gr``), because the
rate-dependent grafting probability of a bundle, Eq. (6), is often far below the smallest
double (e.g. (5e-4·0.1/100)^100 = 1e-630). As P_gr → 0 the graft point tends to 0 and the
distribution tends continuously to the Gaussian core truncated at σ = 0, i.e. the pure
Gaussian up to Φ(−μ/δ); there is no switch and no discontinuity (see
``docs/decisions/stats.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, special

from ratescale.errors import InputError

__all__ = ["GraftedBatch", "GraftedGaussWeibull", "scipy_class"]

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_TAILS = ("power", "weibull")


def _log1mexp(x):
    """log(1 − exp(x)) for x ≤ 0, accurate over the whole range (Mächler 2012)."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.where(x > -math.log(2.0), np.log(-np.expm1(x)), np.log1p(-np.exp(x)))


def _log_norm_sf(z: float) -> float:
    return float(special.log_ndtr(-z))


_GL12_X, _GL12_W = np.polynomial.legendre.leggauss(12)
_GL12_LOGW = np.log(_GL12_W)


def _log_norm_interval(a, h):
    """ln(Φ(a + h) − Φ(a)) for h ≥ 0, accurate also when h is small.

    The width h is an argument of its own (not b = a + h) because callers know it more
    accurately than a + h: (x − σ_gr)/δ keeps full precision where (x − μ)/δ does not.

    ``ndtr(b) − ndtr(a)`` loses digits in proportion to Φ(a)/(Φ(b) − Φ(a)); just above the
    graft point that ratio is large (e.g. 4e-3/1e-10). Where the interval is short on the
    scale of φ (h·max(1, |a|, |b|) < 1) the integral of φ is taken with 12-point
    Gauss–Legendre, exact to rounding for such a smooth integrand; elsewhere Φ(b)/Φ(a) > e and
    the difference of the tails (the smaller side, in logs) is well conditioned.
    """
    a, h = np.broadcast_arrays(np.asarray(a, float), np.asarray(h, float))
    shape = a.shape
    a, h = a.ravel(), h.ravel()
    b = a + h
    out = np.full(a.shape, -np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        short = (h > 0.0) & (h * np.maximum(1.0, np.maximum(np.abs(a), np.abs(b))) < 1.0)
        far = (h > 0.0) & ~short
        # Each branch only on its own elements: this sits in the inner loop of the moments.
        if short.any():
            hs = h[short]
            t = a[short, None] + (0.5 * hs)[:, None] * (1.0 + _GL12_X)
            out[short] = (np.log(0.5 * hs) - _LOG_SQRT_2PI
                          + special.logsumexp(_GL12_LOGW - 0.5 * t * t, axis=-1))
        lo = far & (b <= 0.0)
        if lo.any():
            la, lb = special.log_ndtr(a[lo]), special.log_ndtr(b[lo])
            out[lo] = lb + _log1mexp(np.minimum(la - lb, 0.0))
        up = far & (b > 0.0)
        if up.any():
            ua, ub = special.log_ndtr(-a[up]), special.log_ndtr(-b[up])
            out[up] = ua + _log1mexp(np.minimum(ub - ua, 0.0))
    return out.reshape(shape)


def _lower_gamma_series(a: float, x: float) -> float:
    """x^{−a} e^{x} γ(a, x) = Σ_k x^k / (a (a+1) ⋯ (a+k)), for a ≥ 1, x ≥ 0.

    All terms are positive and their ratio x/(a + k + 1) falls below 1/2 after ~2x terms, so
    the sum is accurate to rounding; x = −ln(1 − P_gr) is at most ~37 for P_gr < 1.
    """
    term = 1.0 / a
    total = term
    k = 0
    while term > 1e-17 * total:
        k += 1
        term *= x / (a + k)
        total += term
    return total


def _log_mills(z: float) -> float:
    """log of the inverse Mills ratio φ(z)/(1 − Φ(z))."""
    return -0.5 * z * z - _LOG_SQRT_2PI - _log_norm_sf(z)


def _log_tail_hazard_constant(m: float, log_p: float, delta: float, tail: str) -> float:
    """log c in the graft equation c/σ_gr = φ(z_gr)/(1 − Φ(z_gr)).

    Power tail: c = m P δ / (1 − P); 1−exp tail: c = m (−ln(1 − P)) δ.
    """
    p = math.exp(log_p)
    if tail == "power":
        return math.log(m) + log_p - math.log1p(-p) + math.log(delta)
    # −ln(1−P) = P (1 + P/2 + …): use the series where P itself would lose digits.
    log_h = log_p + p / 2.0 if log_p < -20.0 else math.log(-math.log1p(-p))
    return math.log(m) + log_h + math.log(delta)


def _solve_graft(m: float, log_p: float, mu: float, delta: float, tail: str):
    """Return (log σ_gr, z_gr, log s0, log r_f) for the given four parameters.

    The graft equation log c − log σ = log λ(z(σ)) is solved in u = log σ with brentq: its
    left side decreases from +∞ and the inverse Mills ratio λ increases, so the root is unique.
    """
    if log_p == -math.inf:
        # Exact limit P_gr → 0: empty tail, Gaussian core truncated at 0.
        z_gr = -mu / delta
        return -math.inf, z_gr, -math.inf, -_log_norm_sf(z_gr)
    log_c = _log_tail_hazard_constant(m, log_p, delta, tail)

    def h(u: float) -> float:
        return log_c - u - _log_mills((math.exp(u) - mu) / delta)

    try:
        u_hi = math.log(mu)
        k = 1.0
        while h(u_hi) > 0.0:  # root above μ: only for large m·P_gr·δ/μ
            u_hi = math.log(mu + k * delta)
            k *= 2.0
        # For z ≤ 0, λ(z) ≤ λ(0) < 1, so h(u) > 0 for every u < log c: a safe lower bracket.
        u_lo = min(log_c, u_hi) - 1.0
        while h(u_lo) <= 0.0:
            u_lo -= 10.0
        u = optimize.brentq(h, u_lo, u_hi, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                            maxiter=200)
    except (ArithmeticError, ValueError, RuntimeError) as err:
        # Parameters beyond the double range of the equation (e.g. μ ≈ 1e308): no bracket,
        # a NaN, an overflow or no convergence. One line naming the parameters.
        raise InputError(f"no graft point for m={m:.6g}, ln P_gr={log_p:.6g}, mu={mu:.6g}, "
                         f"delta={delta:.6g}: the graft equation cannot be solved in double "
                         f"precision ({type(err).__name__}: {err})") from None
    sigma_gr = math.exp(u)
    z_gr = (sigma_gr - mu) / delta
    if tail == "power":
        log_s0 = u - log_p / m
    else:
        p = math.exp(log_p)
        log_h = log_p + p / 2.0 if log_p < -20.0 else math.log(-math.log1p(-p))
        log_s0 = u - log_h / m
    log_r_f = math.log1p(-math.exp(log_p)) - _log_norm_sf(z_gr)
    return u, z_gr, log_s0, log_r_f


class LogQuantiles:
    """``ppf`` and ``isf`` from a class's ``_ppf_log(log q, log(1 − q))``.

    Both go through the pair of logarithms so that either tail keeps full relative accuracy.
    """

    def _ppf_log(self, log_q, log_p):  # pragma: no cover - supplied by the subclass
        raise NotImplementedError

    def ppf(self, q):
        """Quantile function: the stress with failure probability q in [0, 1]; Pa."""
        q = np.asarray(q, dtype=float)
        with np.errstate(divide="ignore"):
            out = self._ppf_log(np.log(q), np.log1p(-q))
        return np.where((q < 0) | (q > 1), np.nan, out)

    def isf(self, p):
        """Inverse survival function: the stress with survival probability p; Pa."""
        p = np.asarray(p, dtype=float)
        with np.errstate(divide="ignore"):
            out = self._ppf_log(np.log1p(-p), np.log(p))
        return np.where((p < 0) | (p > 1), np.nan, out)


@dataclass(frozen=True)
class GraftedGaussWeibull(LogQuantiles):
    """Grafted Gauss–Weibull distribution of RVE strength (Eqs. 2a, 2b).

    Parameters
    ----------
    m : float
        Weibull modulus of the lower tail (> 0).
    p_gr : float
        Grafting probability P_gr, in (0, 1). Use :meth:`from_log_p_gr` when P_gr is below
        the smallest double (high-rate bundles).
    mu, delta : float
        Mean and standard deviation of the Gaussian core, Pa (or any unit: the distribution
        scales with them). ``mu > 0``, ``delta > 0``.
    tail : {"power", "weibull"}
        ``"power"``: P1 = (σ/s0)^m (spec §8.A default); ``"weibull"``: 1 − exp[−(σ/s0)^m].

    Attributes
    ----------
    sigma_gr, s0, r_f : float
        Graft point (Pa), tail scale (Pa), core normalisation, solved from continuity of the
        pdf at σ_gr and P1(∞) = 1. ``s0`` is ``inf`` where it exceeds the largest double
        (m ≲ 1 with tiny P_gr); likewise ``r_f`` for a graft point far above μ (z_gr ≳ 37,
        large m·P_gr). ``log_s0`` and ``log_r_f`` are always exact and are what the methods
        use.
    log_p_gr : float
        Natural log of P_gr (may be ``-inf``, the Gaussian limit).
    z_gr : float
        Standardised graft point (σ_gr − μ)/δ.

    Notes
    -----
    Methods follow the scipy.stats vocabulary (``cdf``, ``sf``, ``logsf``, ``pdf``, ``ppf``,
    ``isf``, ``mean``, ``std``) and are vectorised over their argument; :meth:`to_scipy`
    returns a ``scipy.stats`` distribution object built with ``make_distribution``.
    """

    m: float
    p_gr: float
    mu: float
    delta: float
    tail: str = "power"
    log_p_gr: float = field(default=math.nan, repr=False)
    sigma_gr: float = field(init=False)
    s0: float = field(init=False)
    r_f: float = field(init=False)
    z_gr: float = field(init=False, repr=False)
    log_sigma_gr: float = field(init=False, repr=False)
    log_s0: float = field(init=False, repr=False)
    log_r_f: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("m", "mu", "delta"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise InputError(f"{name}={value!r} must be a number") from None
            if not math.isfinite(value) or value <= 0.0:
                raise InputError(f"{name}={value!r} must be positive and finite")
            set_(self, name, value)
        if self.tail not in _TAILS:
            raise InputError(f"tail={self.tail!r} is not allowed; allowed: 'power', 'weibull'")
        if math.isnan(self.log_p_gr):
            try:
                p = float(self.p_gr)
            except (TypeError, ValueError):
                raise InputError(f"p_gr={self.p_gr!r} must be a number in (0, 1)") from None
            if not (0.0 < p < 1.0):
                raise InputError(f"p_gr={self.p_gr!r} must lie in the open interval (0, 1)")
            log_p = math.log(p)
        else:
            log_p = float(self.log_p_gr)
            if not (log_p < 0.0) or math.isnan(log_p):
                raise InputError(f"log_p_gr={self.log_p_gr!r} must be < 0 (P_gr in [0, 1))")
            p = math.exp(log_p)
        set_(self, "p_gr", p)
        set_(self, "log_p_gr", log_p)
        u, z_gr, log_s0, log_r_f = _solve_graft(self.m, log_p, self.mu, self.delta, self.tail)
        set_(self, "log_sigma_gr", u)
        set_(self, "sigma_gr", math.exp(u))
        set_(self, "z_gr", z_gr)
        set_(self, "log_s0", log_s0)
        # For m ≲ 1 and tiny P_gr the scale s0 = σ_gr P_gr^{-1/m} exceeds the largest double;
        # every method works with log_s0, so the attribute is then honestly infinite.
        set_(self, "s0", math.exp(log_s0) if log_s0 < 709.0 else math.inf)
        set_(self, "log_r_f", log_r_f)
        set_(self, "r_f", math.exp(log_r_f) if log_r_f < 709.0 else math.inf)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_log_p_gr(cls, *, m: float, log_p_gr: float, mu: float, delta: float,
                      tail: str = "power") -> GraftedGaussWeibull:
        """Build from ln P_gr, for grafting probabilities that underflow (``-inf`` allowed)."""
        return cls(m=m, p_gr=math.nan, mu=mu, delta=delta, tail=tail, log_p_gr=log_p_gr)

    @classmethod
    def from_moments(cls, *, mean: float, cov: float, m: float, p_gr: float,
                     tail: str = "power") -> GraftedGaussWeibull:
        """Solve μ_G, δ_G so that the whole distribution has the given mean and CoV.

        Parameters
        ----------
        mean : float
            Target mean (Pa or dimensionless), > 0.
        cov : float
            Target coefficient of variation std/mean, > 0.
        m, p_gr, tail
            As in the constructor.

        Notes
        -----
        The family is closed under scaling (a·X has μ → aμ, δ → aδ), so the 2×2 system is
        solved once for mean 1 and the result scaled.
        """
        checked = {}
        for name, value in (("mean", mean), ("cov", cov)):
            try:
                v = float(value)  # numpy scalars too (np.int64, np.float32)
            except (TypeError, ValueError):
                raise InputError(f"{name}={value!r} must be a positive number") from None
            if isinstance(value, bool) or not (math.isfinite(v) and v > 0):
                raise InputError(f"{name}={value!r} must be positive and finite")
            checked[name] = v
        mean, cov = checked["mean"], checked["cov"]

        def resid(x):
            d = cls(m=m, p_gr=p_gr, mu=x[0], delta=x[1], tail=tail)
            return [d.mean() - 1.0, d.std() - cov]

        cls(m=m, p_gr=p_gr, mu=1.0, delta=cov, tail=tail)  # names a bad m, p_gr or tail
        failure = (f"no grafted Gauss–Weibull has mean={mean}, cov={cov} with m={m}, "
                   f"p_gr={p_gr}, tail={tail!r}")
        try:
            sol = optimize.root(resid, [1.0, cov], method="hybr", tol=1e-14)
        except InputError:
            # The iteration left μ, δ > 0: where a large tail mass m·P_gr caps the CoV.
            raise InputError(f"{failure}: the solve left the region mu, delta > 0 (a tail "
                             "with this m and p_gr limits the CoV)") from None
        # Judge by the residual, not sol.success: tol=1e-14 sits at the rounding floor, where
        # hybr may report "not making good progress" after reaching residuals of 1e-17.
        if max(abs(r) for r in resid(sol.x)) > 1e-11:
            raise InputError(f"{failure}: {sol.message}")
        return cls(m=m, p_gr=p_gr, mu=sol.x[0] * mean, delta=sol.x[1] * mean, tail=tail)

    # ------------------------------------------------------------------ log-probabilities
    def _z(self, x):
        return (x - self.mu) / self.delta

    def _tail_log_cdf_sf(self, x):
        """(log P1, log(1 − P1)) of the tail branch at x ≥ 0 (x may exceed σ_gr: masked later)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            log_t = self.m * (np.log(x) - self.log_s0)  # log (x/s0)^m
            if self.tail == "power":
                log_cdf = np.minimum(log_t, 0.0)
                log_sf = _log1mexp(log_cdf)
            else:
                log_sf = -np.exp(log_t)
                # ln(1 − e^{−t}) = ln t − t/2 + O(t²): keeps ln P1 finite where t underflows.
                log_cdf = np.where(log_t < -20.0, log_t - 0.5 * np.exp(log_t), _log1mexp(log_sf))
        return log_cdf, log_sf

    def _core_log_cdf_sf(self, x):
        z = self._z(x)
        log_sf = self.log_r_f + special.log_ndtr(-z)
        # P_gr + r_f (Φ(z) − Φ(z_gr)): a sum of positive terms, with the interval of Φ taken
        # without cancellation, so ln P1 keeps full relative accuracy just above σ_gr too.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            width = np.maximum(x - self.sigma_gr, 0.0) / self.delta
            log_int = _log_norm_interval(self.z_gr, width)
            log_cdf = np.logaddexp(self.log_p_gr, self.log_r_f + log_int)
        return log_cdf, log_sf

    def _log_cdf_sf(self, x):
        x = np.asarray(x, dtype=float)
        t_cdf, t_sf = self._tail_log_cdf_sf(np.maximum(x, 0.0))
        c_cdf, c_sf = self._core_log_cdf_sf(x)
        in_tail = x <= self.sigma_gr
        log_cdf = np.where(in_tail, t_cdf, c_cdf)
        log_sf = np.where(in_tail, t_sf, c_sf)
        neg = x <= 0.0
        log_cdf = np.where(neg, -np.inf, log_cdf)
        log_sf = np.where(neg, 0.0, log_sf)
        return log_cdf, log_sf

    def logcdf(self, x):
        """ln P1(x); x in Pa, any shape."""
        return self._log_cdf_sf(x)[0]

    def logsf(self, x):
        """ln(1 − P1(x)), accurate where P1 is tiny (the weakest-link exponent)."""
        return self._log_cdf_sf(x)[1]

    def cdf(self, x):
        """P1(x) (Eqs. 2a, 2b)."""
        return np.exp(self.logcdf(x))

    def sf(self, x):
        """1 − P1(x)."""
        return np.exp(self.logsf(x))

    def logpdf(self, x):
        """ln of the density dP1/dx, 1/Pa."""
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            log_t = self.m * (np.log(np.maximum(x, 0.0)) - self.log_s0)
            tail = np.log(self.m) + log_t - np.log(x)
            if self.tail == "weibull":
                tail = tail - np.exp(log_t)
            z = self._z(x)
            core = self.log_r_f - np.log(self.delta) - 0.5 * z * z - _LOG_SQRT_2PI
            out = np.where(x <= self.sigma_gr, tail, core)
        return np.where(x <= 0.0, -np.inf, out)

    def pdf(self, x):
        """Density dP1/dx, 1/Pa."""
        return np.exp(self.logpdf(x))

    # ------------------------------------------------------------------ quantiles
    def _ppf_log(self, log_q, log_p):
        """Quantile x with ln P1(x) = log_q and ln(1 − P1(x)) = log_p (both given accurately).

        Passing both logs keeps full relative accuracy in either tail: the lower tail and the
        lower half of the core use ``log_q``, the upper half of the core uses ``log_p``.
        """
        log_q = np.asarray(log_q, dtype=float)
        log_p = np.asarray(log_p, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.tail == "power":
                x_tail = np.exp(self.log_s0 + log_q / self.m)
            else:
                # −ln(1 − q): from ln q where q is tiny (ln(1 − q) rounds to −0 there).
                log_h = np.where(log_q < -20.0, log_q + 0.5 * np.exp(log_q), np.log(-log_p))
                x_tail = np.exp(self.log_s0 + log_h / self.m)
            # Lower half of the core: Φ(z) = Φ(z_gr) + (q − P_gr)/r_f, all in logs.
            log_excess = log_q + _log1mexp(np.minimum(self.log_p_gr - log_q, 0.0))
            log_phi = np.logaddexp(special.log_ndtr(self.z_gr), log_excess - self.log_r_f)
            # Solve for the width w = (x − σ_gr)/δ above the graft point: Newton on
            # ln(Φ(z_gr + w) − Φ(z_gr)) = ln t restores the digits that Φ(z_gr) + t loses
            # when t ≪ Φ(z_gr) (the function is concave in w, so the iteration is monotone),
            # and x = σ_gr + δ w keeps them where σ_gr ≪ μ.
            w = np.maximum(special.ndtri_exp(np.minimum(log_phi, 0.0)) - self.z_gr, 0.0)
            log_t = log_excess - self.log_r_f
            log_phi_gr = special.log_ndtr(self.z_gr)
            # Only where t < Φ(z_gr) are digits lost; elsewhere ndtri_exp is already exact.
            polish = np.broadcast_to((log_t < log_phi_gr) & np.isfinite(log_t)
                                     & (log_q < -math.log(2.0)), w.shape)
            if polish.any():
                w = np.array(w, dtype=float, copy=True)
                zg = np.broadcast_to(self.z_gr, w.shape)[polish]
                lt = np.broadcast_to(log_t, w.shape)[polish]
                wp = w[polish]
                for _ in range(4):
                    log_int = _log_norm_interval(zg, wp)
                    g = log_int - lt
                    zw = zg + wp
                    slope = np.exp(-0.5 * zw * zw - _LOG_SQRT_2PI - log_int)
                    step = np.where(np.isfinite(g) & (slope > 0), g / slope, 0.0)
                    wp = np.maximum(wp - step, 0.0)
                w[polish] = wp
            x_lo = self.sigma_gr + self.delta * np.where(log_t == -np.inf, 0.0, w)
            # Upper half: r_f (1 − Φ(z)) = 1 − q.
            z_hi = -special.ndtri_exp(np.minimum(log_p - self.log_r_f, 0.0))
            x_hi = self.mu + self.delta * z_hi
            x_core = np.maximum(np.where(log_q < -math.log(2.0), x_lo, x_hi), self.sigma_gr)
            out = np.where(log_q <= self.log_p_gr, x_tail, x_core)
        out = np.where(log_q == -np.inf, 0.0, out)
        return np.where(log_p == -np.inf, np.inf, out)

    def ppf_from_normal(self, z):
        """P1⁻¹(Φ(z)) for a standard normal variate z, without forming Φ(z).

        This is the isoprobabilistic transform of a Gaussian field (spec §8.D.6). Working with
        ln Φ(z) and ln Φ(−z) keeps full accuracy for |z| up to ~1e150 (Φ(−40) = 4e-350 is not a
        double, but its log is), where ``ppf(scipy.special.ndtr(z))`` returns 0 below z ≈ −38
        and loses relative accuracy already for z < −8 in the upper tail.
        """
        z = np.asarray(z, dtype=float)
        return self._ppf_log(special.log_ndtr(z), special.log_ndtr(-z))

    def sample(self, size=None, rng: np.random.Generator | None = None):
        """Independent draws by inversion of standard normal variates.

        Parameters
        ----------
        size : int or tuple of int
            Output shape.
        rng : numpy.random.Generator
            Required: every stochastic function takes an explicit generator.
        """
        if not isinstance(rng, np.random.Generator):
            raise InputError(f"rng={rng!r} must be a numpy.random.Generator")
        return self.ppf_from_normal(rng.standard_normal(size))

    # ------------------------------------------------------------------ moments
    def _partial_moments(self):
        """(E[X], E[X²]) in closed form: tail branch + Gaussian core above σ_gr."""
        m, s_gr = self.m, self.sigma_gr
        p = self.p_gr
        if self.tail == "power":
            t1 = m / (m + 1.0) * p * s_gr
            t2 = m / (m + 2.0) * p * s_gr * s_gr
        else:
            # E[X^k; X ≤ σ_gr] = s0^k γ(1 + k/m, x_g) with x_g = (σ_gr/s0)^m = −ln(1 − P_gr).
            # Written as σ_gr^k x_g e^{−x_g} S(1 + k/m, x_g) it needs neither s0 nor Γ(1 + k/m),
            # both of which overflow for small m (m = 0.004: Γ(251) ≈ 1e495).
            xg = -math.log1p(-p)
            pre = xg * math.exp(-xg)
            t1 = s_gr * pre * _lower_gamma_series(1.0 + 1.0 / m, xg)
            t2 = s_gr * s_gr * pre * _lower_gamma_series(1.0 + 2.0 / m, xg)
        zg = self.z_gr
        # r_f·(1 − Φ(z_gr)) and r_f·φ(z_gr) formed in logs: for a graft point far above μ
        # (large m·P_gr) r_f itself exceeds the double range while the products are ≤ 1.
        sf_g = math.exp(self.log_r_f + _log_norm_sf(zg))
        phi_g = math.exp(self.log_r_f - 0.5 * zg * zg - _LOG_SQRT_2PI)
        c1 = self.mu * sf_g + self.delta * phi_g
        c2 = (self.mu**2 + self.delta**2) * sf_g + self.delta * phi_g * (self.mu + s_gr)
        return t1 + c1, t2 + c2

    def mean(self) -> float:
        """Mean strength, Pa (closed form)."""
        return self._partial_moments()[0]

    def var(self) -> float:
        """Variance, Pa²."""
        e1, e2 = self._partial_moments()
        return max(e2 - e1 * e1, 0.0)

    def std(self) -> float:
        """Standard deviation, Pa."""
        return math.sqrt(self.var())

    def _raw1(self, x):
        return np.full(np.shape(x), self._partial_moments()[0])

    def _raw2(self, x):
        return np.full(np.shape(x), self._partial_moments()[1])

    def _var(self, x):
        return np.full(np.shape(x), self.var())

    def median(self) -> float:
        """Median, Pa."""
        return float(self.ppf(0.5))

    # ------------------------------------------------------------------ scipy interface
    def to_scipy(self):
        """This distribution as a ``scipy.stats`` random variable (``make_distribution``).

        The result has the new-infrastructure vocabulary (``pdf``, ``cdf``, ``logccdf``,
        ``icdf``, ``iccdf``, ``mean``, ``standard_deviation``, ``sample(shape, rng=...)``,
        arithmetic such as ``2 * X + 1``) with parameters ``m``, ``p_gr``, ``mu``, ``delta``
        and evaluates through this class's log-space methods. The class itself (one per tail
        form) is :func:`scipy_class`; it accepts array parameters.
        """
        if self.p_gr == 0.0:
            raise InputError("to_scipy() needs p_gr > 0 as a double; this one underflows")
        return scipy_class(self.tail)(m=self.m, p_gr=self.p_gr, mu=self.mu, delta=self.delta)


class GraftedBatch:
    """P grafted distributions with one tail form, evaluated together.

    Parameters are stored as arrays of shape (P, 1) so that the log-space methods of
    :class:`GraftedGaussWeibull` (borrowed below, not copied) broadcast against arguments of
    shape (P, K): row i of the argument is evaluated with distribution i. Used by the
    weakest-link model to compute whole size-effect curves in one pass.
    """

    _FIELDS = ("m", "log_p_gr", "mu", "delta", "sigma_gr", "z_gr", "log_s0", "log_r_f")

    def __init__(self, dists) -> None:
        dists = list(dists)
        tails = {d.tail for d in dists}
        if len(tails) != 1:
            raise InputError(f"a GraftedBatch needs one tail form, got {sorted(tails)}")
        self.tail = tails.pop()
        for name in self._FIELDS:
            setattr(self, name, np.array([getattr(d, name) for d in dists], float)[:, None])

    _z = GraftedGaussWeibull._z
    _tail_log_cdf_sf = GraftedGaussWeibull._tail_log_cdf_sf
    _core_log_cdf_sf = GraftedGaussWeibull._core_log_cdf_sf
    _log_cdf_sf = GraftedGaussWeibull._log_cdf_sf
    _ppf_log = GraftedGaussWeibull._ppf_log
    logcdf = GraftedGaussWeibull.logcdf
    logsf = GraftedGaussWeibull.logsf
    logpdf = GraftedGaussWeibull.logpdf
    pdf = GraftedGaussWeibull.pdf


_SCIPY_CLASSES: dict = {}


def scipy_class(tail: str = "power"):
    """The ``scipy.stats.make_distribution`` class of the grafted Gauss–Weibull family.

    Examples
    --------
    >>> GGW = scipy_class()
    >>> X = GGW(m=30.0, p_gr=5e-4, mu=1.0, delta=0.2)
    >>> float(X.cdf(0.3)) > 0
    True
    """
    if tail not in _TAILS:
        raise InputError(f"tail={tail!r} is not allowed; allowed: 'power', 'weibull'")
    if tail not in _SCIPY_CLASSES:
        from scipy import stats

        # scipy names the distribution (repr, str) after the adapter's class.
        name = "GraftedGaussWeibull" if tail == "power" else "GraftedGaussWeibullExpTail"
        adapter = type(name, (_ScipyAdapter,), {})(tail)
        _SCIPY_CLASSES[tail] = stats.make_distribution(adapter)
    return _SCIPY_CLASSES[tail]


class _ScipyAdapter:
    """The interface ``scipy.stats.make_distribution`` expects.

    Every method receives the parameters as arrays broadcast against its argument; the
    grafted constants need a scalar root solve, so each distinct parameter set is built once
    (cached) and evaluated on its share of the elements.
    """

    __make_distribution_version__ = "1.16.0"

    def __init__(self, tail: str) -> None:
        self._tail = tail
        self.parameters = {
            "m": {"endpoints": (0, math.inf), "typical": (5.0, 50.0)},
            "p_gr": {"endpoints": (0, 1), "typical": (1e-5, 1e-2)},
            "mu": {"endpoints": (0, math.inf), "typical": (0.5, 2.0)},
            "delta": {"endpoints": (0, math.inf), "typical": (0.05, 0.4)},
        }
        self.support = (0.0, math.inf)
        self._cache: dict = {}

    def _dist(self, key) -> GraftedGaussWeibull:
        d = self._cache.get(key)
        if d is None:
            d = GraftedGaussWeibull(m=key[0], p_gr=key[1], mu=key[2], delta=key[3],
                                    tail=self._tail)
            self._cache[key] = d
        return d

    def _apply(self, name, x, m, p_gr, mu, delta):
        x, m, p_gr, mu, delta = np.broadcast_arrays(*(np.asarray(a, float)
                                                    for a in (x, m, p_gr, mu, delta)))
        out = np.empty(x.shape)
        keys = np.stack([m.ravel(), p_gr.ravel(), mu.ravel(), delta.ravel()], axis=1)
        flat_x, flat_out = x.ravel(), out.reshape(-1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        for k, key in enumerate(uniq):
            sel = inverse.ravel() == k
            flat_out[sel] = getattr(self._dist(tuple(key)), name)(flat_x[sel])
        return out

    def pdf(self, x, *, m, p_gr, mu, delta):
        return self._apply("pdf", x, m, p_gr, mu, delta)

    def logpdf(self, x, *, m, p_gr, mu, delta):
        return self._apply("logpdf", x, m, p_gr, mu, delta)

    def cdf(self, x, *, m, p_gr, mu, delta):
        return self._apply("cdf", x, m, p_gr, mu, delta)

    def logcdf(self, x, *, m, p_gr, mu, delta):
        return self._apply("logcdf", x, m, p_gr, mu, delta)

    def ccdf(self, x, *, m, p_gr, mu, delta):
        return self._apply("sf", x, m, p_gr, mu, delta)

    def logccdf(self, x, *, m, p_gr, mu, delta):
        return self._apply("logsf", x, m, p_gr, mu, delta)

    def icdf(self, p, *, m, p_gr, mu, delta):
        return self._apply("ppf", p, m, p_gr, mu, delta)

    def iccdf(self, p, *, m, p_gr, mu, delta):
        return self._apply("isf", p, m, p_gr, mu, delta)

    def moment(self, order, kind="raw", *, m, p_gr, mu, delta):
        if order not in (1, 2) or kind not in ("raw", "central"):
            return None
        if kind == "central" and order == 1:
            return None
        name = "_raw1" if (kind, order) == ("raw", 1) else ("_raw2" if kind == "raw" else "_var")
        return self._apply(name, np.zeros(np.shape(m)), m, p_gr, mu, delta)

    def sample(self, shape, *, m, p_gr, mu, delta, rng):
        z = rng.standard_normal(shape)
        return self._apply("ppf_from_normal", z, m, p_gr, mu, delta)
