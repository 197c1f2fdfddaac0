"""Vectorised evaluation of the rate-dependent finite weakest-link model at ONE strain rate.

This is the numerical kernel of the calibration (:mod:`ratescale.stats.calibrate`): the fit
evaluates the mean size-effect curve (Eq. 9) a few thousand times and the log-likelihood of
every realization many thousand times, so everything here works on whole arrays of specimen
sizes at once, without per-size root finding or adaptive quadrature. It implements the
equations of ``docs/equations.md`` §1 / §8.A exactly (power-law tail, ``ceil`` bundle count by
default); :mod:`ratescale.stats.weakest_link` is the reference implementation for users, and a
test checks that both agree.

Symbols (declared once, as in the spec):

* ``l0`` -- RVE size at this rate (m); ``l0s`` -- static RVE size (m);
* fibre parameters at this rate: ``m`` = m0 f, ``p_gr`` = P_gr0 g, ``mu`` = mu_G0 p (Pa),
  ``delta`` = delta_G0 q (Pa);
* per specimen of size D (area A = D**2): n = A / l0**2 (Eq. 1), n_b (Eq. 3), N_f = ceil(n_b),
  and the bundle's grafted parameters of Eqs. (5)-(8).

The specimen survival is computed in log space, ``log S = max(n, 1) * log(1 - P_1)`` with
``1 - P_1 = 1 - P_gr (sigma/sigma_gr)**m`` below the graft point and ``r_f * Phi(-z)`` above
it, so that probabilities far in either tail stay accurate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

#: Below this grafting probability the tail is dropped and P_1 is the pure Gaussian (spec §8.A.1).
P_GR_GAUSSIAN = 1e-12
#: Graft points further than this many core standard deviations below the core mean: Gaussian.
Z_GR_GAUSSIAN = -8.0
_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)


@dataclass(frozen=True)
class RateParameters:
    """Fibre (static-RVE) parameters at one strain rate, as the fit estimates them.

    Attributes
    ----------
    l0 : float
        RVE size at this rate (m); a very large value means "every specimen is smaller".
    m : float
        Weibull modulus of one fibre, m0 * f (-).
    p_gr : float
        Grafting probability of one fibre, P_gr0 * g (-), in (0, 1).
    mu, delta : float
        Mean and standard deviation of the Gaussian core of one fibre, mu0 * p and
        delta0 * q (Pa).
    """

    l0: float
    m: float
    p_gr: float
    mu: float
    delta: float


@dataclass(frozen=True)
class SpecimenParameters:
    """Grafted parameters of the specimen strength distribution, one entry per size.

    All attributes are float arrays of shape (k,) for k sizes. ``n`` is the number of RVEs
    (Eq. 1), ``n_b`` the number of static RVEs per RVE (Eq. 3), ``m``, ``log_p_gr``, ``mu``
    (Pa), ``delta`` (Pa) the bundle's grafted parameters (Eqs. 5-8), ``sigma_gr`` (Pa) the graft
    point, ``log_rf`` the log normalisation, ``gaussian`` True where the tail is dropped.
    """

    n: np.ndarray
    n_b: np.ndarray
    m: np.ndarray
    log_p_gr: np.ndarray
    mu: np.ndarray
    delta: np.ndarray
    sigma_gr: np.ndarray
    log_rf: np.ndarray
    gaussian: np.ndarray

    @property
    def links(self) -> np.ndarray:
        """Exponent of the weakest-link chain, max(n, 1) (Eq. 1), shape (k,)."""
        return np.maximum(self.n, 1.0)


def _log_mills(z: np.ndarray) -> np.ndarray:
    """log of the inverse Mills ratio phi(z) / (1 - Phi(z)), stable for all z."""
    return -0.5 * z * z - _LOG_SQRT_2PI - special.log_ndtr(-z)


def graft_point(m, log_p_gr, mu, delta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve pdf continuity of the grafted distribution for the graft point, vectorised.

    Solves ``m P_gr delta / ((1 - P_gr) sigma_gr) = phi(z) / (1 - Phi(z))`` with
    ``z = (sigma_gr - mu) / delta`` (spec §1, power-law tail). The left side decreases and the
    right side increases in sigma_gr, so the root is unique; it is found by safeguarded Newton
    iteration on ``u = log(sigma_gr / delta)`` to a step below 1e-12.

    Parameters
    ----------
    m, log_p_gr, mu, delta : array_like, broadcastable
        Weibull modulus, log grafting probability, core mean and std (Pa).

    Returns
    -------
    sigma_gr : ndarray
        Graft point (Pa); NaN where the distribution is treated as pure Gaussian.
    log_rf : ndarray
        log r_f, with r_f = (1 - P_gr) / (1 - Phi(z_gr)); 0 where Gaussian.
    gaussian : ndarray of bool
        Where P_gr < 1e-12 or z_gr < -8: the tail is dropped (spec §8.A.1).
    """
    m, log_p_gr, mu, delta = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                   for x in (m, log_p_gr, mu, delta)))
    if m.size <= _SCALAR_GRAFT:
        try:
            return _graft_point_floats(m, log_p_gr, mu, delta)
        except (ValueError, OverflowError):     # a domain error of math: numpy's answer
            pass
    p_gr = np.exp(log_p_gr)
    a = mu / delta
    log_c = np.log(m) + log_p_gr - np.log1p(-p_gr)
    # g(u) = log lambda(z) + u - log c with sigma_gr/delta = e^u, z = e^u - a; g increases in
    # u with g'(u) = e^u (lambda(z) - z) + 1 > 0. Safeguarded Newton: a Newton step that leaves
    # the current bracket is replaced by bisection, so convergence is guaranteed.
    lo = np.log(a) - 60.0
    hi = np.log(a + 40.0)
    u = np.log(np.maximum(a - 1.0, 1e-3 * a))      # sigma_gr one core std below the mean
    skip = log_p_gr < np.log(P_GR_GAUSSIAN)       # Gaussian anyway: no need to converge
    for _ in range(60):
        z = np.exp(u) - a
        log_lam = _log_mills(z)
        g = log_lam + u - log_c
        up = g > 0
        hi = np.where(up, u, hi)
        lo = np.where(up, lo, u)
        step = g / (np.exp(u) * (np.exp(log_lam) - z) + 1.0)
        u_new = u - step
        # A Newton step below the tolerance is taken even where it leaves the open bracket:
        # at the root to rounding, u itself is a bracket end, and bisecting would move away.
        tiny = np.abs(step) < 1e-12 * np.maximum(1.0, np.abs(u))
        u_new = np.where(tiny | ((u_new > lo) & (u_new < hi)), u_new, 0.5 * (lo + hi))
        done = skip | (np.abs(u_new - u) < 1e-12 * np.maximum(1.0, np.abs(u)))
        u = u_new
        if done.all():
            break
    z_gr = np.exp(u) - a
    gaussian = (log_p_gr < np.log(P_GR_GAUSSIAN)) | (z_gr < Z_GR_GAUSSIAN)
    sigma_gr = np.where(gaussian, np.nan, delta * np.exp(u))
    log_rf = np.where(gaussian, 0.0, np.log1p(-p_gr) - special.log_ndtr(-z_gr))
    return sigma_gr, log_rf, gaussian


#: Up to this many parameter sets, :func:`graft_point` iterates on Python floats: for the few
#: sizes of a fit the per-call overhead of the array operations is most of the time.
_SCALAR_GRAFT = 16
_LOG_P_GR_GAUSSIAN = float(np.log(P_GR_GAUSSIAN))


def _graft_point_floats(m, log_p_gr, mu, delta):
    """:func:`graft_point` element by element in Python floats: the same safeguarded Newton
    iteration and stopping rule, each distinct parameter set solved once, about 4x faster
    for the four or five sizes of a fit. Each element stops at its own convergence (in the
    vectorised loop a converged element iterates on, by steps at rounding level, until the
    last one converges), so the two agree to rounding, not bit for bit; ``math`` raises where
    numpy would return inf or NaN (then the vectorised loop)."""
    shape = m.shape
    solved: dict = {}
    out_sg, out_rf, out_g = [], [], []
    for key in zip(m.ravel().tolist(), log_p_gr.ravel().tolist(), mu.ravel().tolist(),
                   delta.ravel().tolist()):
        if key not in solved:
            solved[key] = _graft_one(*key)
        sg, rf, gauss = solved[key]
        out_sg.append(sg)
        out_rf.append(rf)
        out_g.append(gauss)
    return (np.array(out_sg).reshape(shape), np.array(out_rf).reshape(shape),
            np.array(out_g, dtype=bool).reshape(shape))


def _graft_one(m: float, log_p_gr: float, mu: float, delta: float):
    p_gr = math.exp(log_p_gr)
    a = mu / delta
    log_c = math.log(m) + log_p_gr - math.log1p(-p_gr)
    lo = math.log(a) - 60.0
    hi = math.log(a + 40.0)
    u = math.log(max(a - 1.0, 1e-3 * a))
    skip = log_p_gr < _LOG_P_GR_GAUSSIAN
    for _ in range(0 if skip else 60):
        e = math.exp(u)
        z = e - a
        log_lam = -0.5 * z * z - _LOG_SQRT_2PI - float(special.log_ndtr(-z))
        g = log_lam + u - log_c
        if g > 0:
            hi = u
        else:
            lo = u
        step = g / (e * (math.exp(log_lam) - z) + 1.0)
        if abs(step) < 1e-12 * max(1.0, abs(u)):    # converged (see graft_point)
            u -= step
            break
        u_new = u - step
        if not lo < u_new < hi:
            u_new = 0.5 * (lo + hi)
        done = abs(u_new - u) < 1e-12 * max(1.0, abs(u))
        u = u_new
        if done:
            break
    z_gr = math.exp(u) - a
    if skip or z_gr < Z_GR_GAUSSIAN:
        return math.nan, 0.0, True
    return delta * math.exp(u), math.log1p(-p_gr) - float(special.log_ndtr(-z_gr)), False


def specimen_parameters(sizes, rp: RateParameters, l0s: float,
                        bundle_count: str = "ceil") -> SpecimenParameters:
    """Eqs. (1), (3), (5)-(8): the specimen's grafted parameters for each size.

    Parameters
    ----------
    sizes : array_like, shape (k,)
        Specimen sizes D (m); the loaded area is A = D**2 (square specimens).
    rp : RateParameters
        Fibre parameters at this rate.
    l0s : float
        Static RVE size (m).
    bundle_count : {"ceil", "continuous"}
        N_f = ceil(n_b) (spec default) or N_f = n_b in Eqs. (5) and (6).
    """
    area = np.asarray(sizes, dtype=float) ** 2
    n = area / rp.l0**2
    n_b = np.maximum(1.0, np.minimum(rp.l0**2, area) / l0s**2)
    # A tolerance keeps n_b = 1 + rounding from jumping to two fibres.
    n_ceil = np.ceil(n_b - 1e-9)
    n_f = n_ceil if bundle_count == "ceil" else n_b
    m = n_f * rp.m
    log_p_gr = n_f * (np.log(rp.p_gr) - np.log(n_f))
    mu = np.full_like(n, rp.mu)
    delta = rp.delta * np.sqrt(n_ceil - 1.0 + (n_b + 1.0 - n_ceil) ** 2) / n_b
    sigma_gr, log_rf, gaussian = graft_point(m, log_p_gr, mu, delta)
    return SpecimenParameters(n=n, n_b=n_b, m=m, log_p_gr=log_p_gr, mu=mu, delta=delta,
                              sigma_gr=sigma_gr, log_rf=log_rf, gaussian=gaussian)


def log_sf_rve(stress, sp: SpecimenParameters) -> np.ndarray:
    """log(1 - P_1(stress)) of one RVE; ``stress`` broadcasts against the (k,) parameters."""
    s = np.asarray(stress, dtype=float)
    z = (s - sp.mu) / sp.delta
    core = sp.log_rf + special.log_ndtr(-z)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s > 0, s / sp.sigma_gr, 0.0)
        tail = np.log1p(-np.exp(sp.log_p_gr + sp.m * np.log(ratio)))
    in_tail = (~sp.gaussian) & (s <= sp.sigma_gr)
    return np.where(in_tail, tail, core)


def log_sf(stress, sp: SpecimenParameters) -> np.ndarray:
    """log survival probability log(1 - P_f) of the specimen (Eq. 1), broadcasting."""
    return sp.links * log_sf_rve(stress, sp)


def log_pdf(stress, sp: SpecimenParameters) -> np.ndarray:
    """log density of the specimen strength (1/Pa); -inf for stress <= 0."""
    s = np.asarray(stress, dtype=float)
    z = (s - sp.mu) / sp.delta
    log_p1_core = sp.log_rf - 0.5 * z * z - _LOG_SQRT_2PI - np.log(sp.delta)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_s = np.log(np.where(s > 0, s, np.nan))
        log_p1_tail = (np.log(sp.m) + sp.log_p_gr + (sp.m - 1.0) * log_s
                       - sp.m * np.log(sp.sigma_gr))
    in_tail = (~sp.gaussian) & (s <= sp.sigma_gr)
    log_p1 = np.where(in_tail, log_p1_tail, log_p1_core)
    links = sp.links
    out = np.log(links) + (links - 1.0) * log_sf_rve(s, sp) + log_p1
    return np.where(s > 0, out, -np.inf)


def summed_log_likelihood(sp: SpecimenParameters, broken, censored) -> float:
    """Sum over specimens of ``log_pdf`` (broken) and ``log_sf`` (censored), size by size.

    The same closed forms as :func:`log_pdf` and :func:`log_sf`, evaluated on whole cells:
    ``broken[j]`` and ``censored[j]`` are the strengths (Pa, positive, **sorted ascending**)
    of the specimens of size j (parameters ``sp[j]``) that broke and that did not. Sorted,
    the tail branch (s <= sigma_gr) is a prefix found by bisection, so each specimen is taken
    through its own branch only (no masks, no gathers of the per-size parameters), and
    the per-size constants are summed once per cell instead of once per specimen. Equal to
    the per-specimen sum to rounding; non-finite (like that sum) where a specimen has
    probability 0.
    """
    total = 0.0
    log_links = np.log(sp.links)
    for j in range(len(broken)):
        b, c = broken[j], censored[j]
        if not (b.size or c.size):
            continue
        links = float(sp.links[j])
        m, lpg, mu, d = float(sp.m[j]), float(sp.log_p_gr[j]), float(sp.mu[j]), float(sp.delta[j])
        log_rf = float(sp.log_rf[j])
        gaussian = bool(sp.gaussian[j])
        sg = float(sp.sigma_gr[j])
        kb = 0 if gaussian else int(np.searchsorted(b, sg, side="right"))
        kc = 0 if gaussian else int(np.searchsorted(c, sg, side="right"))
        if b.size:
            n = b.size
            # sum of log(1 - P_1) (the chain's survival exponent) and of log p_1
            ls = lp1 = 0.0
            if kb:
                bt = b[:kb]
                ls += float(np.log1p(-np.exp(lpg + m * np.log(bt / sg))).sum())
                lp1 += kb * (np.log(m) + lpg - m * np.log(sg)) + (m - 1.0) * float(
                    np.log(bt).sum())
            if kb < n:
                log_phi, w2 = _core_sums(b[kb:], mu, d)
                ls += (n - kb) * log_rf + log_phi
                lp1 += (n - kb) * (log_rf - _LOG_SQRT_2PI - np.log(d)) - 0.5 * w2
            total += n * float(log_links[j]) + (links - 1.0) * ls + lp1
        if c.size:
            ls = 0.0
            if kc:
                ls += float(np.log1p(-np.exp(lpg + m * np.log(c[:kc] / sg))).sum())
            if kc < c.size:
                ls += (c.size - kc) * log_rf + _core_sums(c[kc:], mu, d, False)[0]
            total += links * ls
    return total


#: Where w = (mu - s)/delta >= -5 (nearly every specimen), log Phi(w) is summed as
#: log(ndtr(w)), half the cost of log_ndtr; the rest through log_ndtr, which stays accurate
#: where ndtr(w) underflows (w < -38).
_W_SPLIT = -5.0


def _core_sums(s, mu: float, d: float, squares: bool = True) -> tuple[float, float]:
    """(sum of log Phi(w), sum of w**2) with w = (mu - s)/d = -z over ascending strengths s.

    For w >= -5 ``log(ndtr(w))`` is as accurate as ``log_ndtr(w)`` in absolute terms
    (error <= 6e-17 per specimen against 40-digit values; its relative error is large only
    where log Phi(w) itself is below 1e-16, for w > 8, so it is rounding in any sum); the few
    specimens above mu + 5 delta (w < -5, a descending suffix) go through ``log_ndtr``.
    """
    w = (mu - s) / d
    k = int(np.searchsorted(s, mu - _W_SPLIT * d, side="right"))
    log_phi = float(np.log(special.ndtr(w[:k])).sum())
    if k < w.size:
        log_phi += float(special.log_ndtr(w[k:]).sum())
    return log_phi, (float(np.dot(w, w)) if squares else 0.0)


def ppf_from_log_sf(log_survival, sp: SpecimenParameters) -> np.ndarray:
    """Stress at which the specimen's log survival equals ``log_survival`` (exact inversion).

    ``log_survival`` (<= 0) broadcasts against the (k,) parameters. Working from the log
    survival keeps both tails accurate: the median is ``log(0.5)``, the 1e-6 quantile
    ``log1p(-1e-6)``.
    """
    ell = np.asarray(log_survival, dtype=float) / sp.links
    p1 = -np.expm1(ell)                       # P_1 of one RVE
    with np.errstate(divide="ignore", invalid="ignore"):
        tail = sp.sigma_gr * np.exp((np.log(p1) - sp.log_p_gr) / sp.m)
    core = sp.mu - sp.delta * special.ndtri_exp(ell - sp.log_rf)
    in_tail = (~sp.gaussian) & (np.log(p1) <= sp.log_p_gr)
    return np.where(in_tail, tail, core)


def moments(sizes, rp: RateParameters, l0s: float, bundle_count: str = "ceil",
            points: int = 801) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of the specimen strength (Eqs. 9, 10) for each size.

    The density is integrated with Simpson's rule on a per-size grid between the 1e-13 and
    1 - 1e-13 quantiles (exact, from :func:`ppf_from_log_sf`), so that the grid follows the
    distribution however far the weakest-link chain shifts it; the probability outside is
    below 2e-13. A test checks the result against adaptive quadrature to 1e-7.

    Returns
    -------
    mean, std : ndarray, shape (k,)
        In Pa.
    """
    sizes = np.atleast_1d(np.asarray(sizes, dtype=float))
    return specimen_moments(specimen_parameters(sizes, rp, l0s, bundle_count), points)


def specimen_moments(sp: SpecimenParameters, points: int = 801) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std (Pa) of the specimen distributions ``sp`` ((k,) parameters), by the
    Simpson rule of :func:`moments`."""
    lo = ppf_from_log_sf(np.log1p(-1e-13), sp)
    hi = ppf_from_log_sf(np.log(1e-13), sp)
    t = np.linspace(0.0, 1.0, points)
    grid = lo[:, None] + (hi - lo)[:, None] * t[None, :]          # (k, points)
    col = lambda a: a[:, None]  # noqa: E731 - broadcast (k,) parameters against the grid
    spc = SpecimenParameters(*(col(getattr(sp, f)) for f in sp.__dataclass_fields__))
    pdf = np.exp(log_pdf(grid, spc))
    w = np.ones(points)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    w *= (t[1] - t[0]) / 3.0
    h = hi - lo
    mass = (pdf * w).sum(axis=1) * h
    mean = (pdf * grid * w).sum(axis=1) * h / mass
    var = (pdf * (grid - mean[:, None]) ** 2 * w).sum(axis=1) * h / mass
    return mean, np.sqrt(var)


def sample(sizes, rp: RateParameters, l0s: float, count: int, rng: np.random.Generator,
           bundle_count: str = "ceil") -> np.ndarray:
    """Exact samples of the specimen strength by inversion, shape (k, count), in Pa."""
    sizes = np.atleast_1d(np.asarray(sizes, dtype=float))
    sp = specimen_parameters(sizes, rp, l0s, bundle_count)
    spc = SpecimenParameters(*(getattr(sp, f)[:, None] for f in sp.__dataclass_fields__))
    # log(U) with U uniform on (0, 1): -Exp(1) is exact and never 0.
    ell = -rng.standard_exponential((sizes.size, count))
    return ppf_from_log_sf(ell, spc)
