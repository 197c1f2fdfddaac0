"""The rate-dependent finite weakest-link model with smooth rate functions, three structures.

The joint calibration (:mod:`ratescale.stats.joint_fit`) fits one parameter vector to every
rate at once; this module turns that vector into strength distributions. The rate functions
are smooth monotone functions of x = log10(rate), anchored at the data's lowest (static) rate
x_s, where they are 1 (l0 = l0s):

    hinge(x; c, w) = w [softplus((x - c)/w) - softplus((x_s - c)/w)]      (0 at x_s, slope -> 1)
    ln p = a_p hinge(x; c_p, w),  a_p >= 0     (the core mean never falls with rate)
    ln q = a_q hinge(x; c_q, w),  a_q any sign (monotone either way)
    ln f = a_f hinge(x; c_f, w),  ln g = a_g hinge(x; c_g, w)   (tail, optional; else 1)

``a`` is the asymptotic slope in ln-units per decade, ``c`` the corner (decade), ``w`` = 0.5
decade its width. The fibre (static RVE) at a rate has m = m0 f, P_gr = P_gr0 g,
mu_G = mu0 p, delta_G = delta0 q (spec §8.A.4).

Structures (``variant``):

``"paper"``
    Eqs. (1), (3)-(8): a chain of n = A/l0^2 RVEs, each a plastic bundle of
    n_b = max(1, min(l0^2, A)/l0s^2) independent static RVEs, with
    ln l0 = ln l0s + a_l hinge(x; c_l, w), a_l >= 0 (l0 non-decreasing, the paper's Fig. 8).
``"field"``
    As ``"paper"``, but the fibres of a bundle share the random field h of
    :mod:`ratescale.meso.fields`: the bundle's core std is its own (independent) part, Eq. (8),
    plus the field-mean part,
    delta_b^2 = [delta0 q sqrt(N_f - 1 + (n_b + 1 - N_f)^2) / n_b]^2
                + (kappa cov_h mu_G)^2 V(A_b),   A_b = max(min(l0^2, A), l0s^2),
    V(A) the variance of the mean of the unit field over the square A
    (:mod:`ratescale.stats.field_average`, exact for the Gaussian correlation with l_a).
    kappa is the sensitivity of the strength to a uniform change of h (1: the strength scales
    with h, as the facet law does, Eqs. 20-21).
``"chains"``
    The nesting reversed: a specimen is a plastic bundle (Eq. 4) of n_p = A / D_c^2 finite
    weakest-link chains of static RVEs (Eq. 1 with n = D_c^2/l0s^2 links), each of side
    D_c = max((D^-r + l_d^-r)^(-1/r), min(D, l0s)) (r = ``transition`` = 2, a smooth minimum;
    ``None``: the hard clip(D, l0s, l_d)), with a chain length that falls with rate,
    ln l_d = ln l_d4 - b_d ln(10) (x - 4), 0 <= b_d <= 1 (l_d4: l_d at 1e4/s; b_d <= 1: the
    chain cannot shrink faster than the time to failure, ~ sigma_N/(E rate)). Well below l_d a
    specimen is the paper's static chain with the rate's fibre; far above it the mean is that
    of a chain of side l_d and the scatter averages out. Variance (``chain_field``, default):
    Var = Var_c / n_p + (kappa cov_h mu_c)^2 V_f: the chains' own scatter, independent
    between chains, plus the field part, which does not average out (for every size, so the
    small specimens get the field's scatter too). ``field_average`` says what V_f is:
    ``"crack_band"`` (the default): where a chain fails one crack forms, and it averages the
    field over its band, D_c x w with w = min(l0s, D_c) (one link wide), the n_p chains' bands
    independent, never less than the mean over the whole specimen,
    V_f = max(v(D/l_a)^2, v(D_c/l_a) v(w/l_a) / n_p)
    (:func:`ratescale.stats.field_average.crack_band_variance`; no extra parameter: its std
    falls as D^-1/2 where the specimen is one chain, the low rates, and as D^-1 where it is
    many small ones, the high rates); ``"specimen"``: V_f = V(A) = v(D/l_a)^2, the field mean
    over the whole specimen (what a model file without the key means). ``chain_field=False``: the field part is taken out of the chain's
    variance (over the chain's square) and V_f added back only where n_p > 1. The distribution is the chain's, scaled to the independent part
    and convolved with a Gaussian for the rest, S = mu_c + alpha (C - mu_c) + beta G,
    alpha = s_ind n_p^(-1/6) / s_c (which keeps the skewness of a mean of n_p chains,
    gamma_c / sqrt(n_p)), beta^2 = s_ind^2 (1 - n_p^(-1/3)) + field part, s_ind^2 = Var_c/n_p.
    This structure is NOT the paper's: the simulated means at 1e3-1e4/s fall with size at
    small sizes and level off at large ones while the std falls as 1/D, the opposite nesting
    of Eqs. (1) and (3). With ``core_functions=()`` (its default) p = q = 1: the whole rate
    effect, the rise of the mean strength included, is the shortening of the chains.

SI units (m, Pa, 1/s). No I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import special

from ratescale.stats import likelihood as lk
from ratescale.stats.field_average import crack_band_variance, square_variance

VARIANTS = ("paper", "field", "chains")
#: What the field part of a "chains" specimen averages (its ``field_average``): "crack_band"
#: the bands of the chains' cracks (default), "specimen" the whole specimen (a model file
#: without the key).
FIELD_AVERAGES = ("crack_band", "specimen")
#: Tail treatments: "fixed" (m0, P_gr0 at the priors, f = g = 1), "m0" (m0 fitted, P_gr0 at
#: its prior), "static" (m0, P_gr0 fitted, f = g = 1), "rate" (also f, g as hinges).
TAILS = ("fixed", "m0", "static", "rate")
#: Reference rate (1/s) of the chain length l_d4 of the "chains" structure.
LD_REFERENCE_RATE = 1e4
_SIMPSON_POINTS = 401
_GH_NODES, _GH_WEIGHTS = np.polynomial.hermite_e.hermegauss(40)
_GH_WEIGHTS = _GH_WEIGHTS / _GH_WEIGHTS.sum()
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(96)
_GL_U = 0.5 * (_GL_NODES + 1.0)
_GL_W = 0.5 * _GL_WEIGHTS


def hinge(x, corner: float, width: float, x_ref: float):
    """Smooth hinge in decades: 0 at ``x_ref``, slope 0 well below ``corner``, 1 above."""
    x = np.asarray(x, float)
    return width * (np.logaddexp(0.0, (x - corner) / width)
                    - np.logaddexp(0.0, (x_ref - corner) / width))


@dataclass(frozen=True)
class Structure:
    """What the parameter vector means: the structure, the tail, the field and the names."""

    variant: str = "chains"
    tail: str = "fixed"
    prior_m0: float = 30.0
    prior_p_gr0: float = 1e-3
    kappa: float | None = None          # None: fitted (one constant); a number: held
    correlation_length: float = 24e-6
    field_cov: float = 0.2
    hinge_width: float = 0.5
    bundle_count: str = "ceil"
    transition: float | None = 2.0      # chains: None = hard clip(D, l0s, l_d); r = smooth min
    chain_field: bool = True            # chains: the field-mean part added to every specimen
    max_ld_slope: float = 1.0           # chains: b_d <= this (l_d falls at most as 1/rate)
    field_average: str = "crack_band"   # chains: the field part over the cracks' bands
                                        # ("crack_band") or the whole specimen ("specimen")
    core_functions: tuple | None = None  # core rate functions that vary (others 1); None:
                                         # none for "chains", ("p", "q") for the others

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"variant={self.variant!r}: allowed {VARIANTS}")
        if self.tail not in TAILS:
            raise ValueError(f"tail={self.tail!r}: allowed {TAILS}")
        if self.field_average not in FIELD_AVERAGES:
            raise ValueError(f"field_average={self.field_average!r}: allowed {FIELD_AVERAGES}")
        if self.core_functions is None:
            object.__setattr__(self, "core_functions",
                               () if self.variant == "chains" else ("p", "q"))
        if not set(self.core_functions) <= {"p", "q"}:
            raise ValueError(f"core_functions={self.core_functions!r}: a subset of ('p', 'q')")

    @property
    def names(self) -> tuple:
        """Names of the parameter vector, in order."""
        out = ["ln_l0s", "ln_mu0", "ln_delta0"]
        if self.tail != "fixed":
            out += ["ln_m0"] if self.tail == "m0" else ["ln_m0", "ln_p_gr0"]
        if self.variant == "chains":
            out += ["ln_ld4", "b_d"]
        else:
            out += ["a_l", "c_l"]
        for name in self.core_functions:
            out += ["a_" + name, "c_" + name]
        if self.tail == "rate":
            out += ["a_f", "c_f", "a_g", "c_g"]
        if self.kappa is None:
            out += ["ln_kappa"]
        return tuple(out)

    def bounds(self, x_ref: float, x_max: float, d_min: float, d_max: float, level: float):
        """(lo, hi) of each parameter, arrays in the order of :attr:`names`."""
        corner = (x_ref - 1.0, x_max + 1.0)
        table = {"ln_l0s": (math.log(0.02 * d_min), math.log(2.0 * d_max)),
                 "ln_mu0": (math.log(0.3 * level), math.log(5.0 * level)),
                 "ln_delta0": (math.log(1e-3 * level), math.log(2.0 * level)),
                 "ln_m0": (math.log(2.0), math.log(500.0)),
                 "ln_p_gr0": (math.log(1e-9), math.log(0.2)),
                 "ln_ld4": (math.log(0.05 * d_min), math.log(1.0)),
                 "b_d": (0.0, float(self.max_ld_slope)),
                 "a_l": (0.0, 8.0), "c_l": corner,
                 "a_p": (0.0, 3.0), "c_p": corner,
                 "a_q": (-4.0, 4.0), "c_q": corner,
                 "a_f": (-3.0, 3.0), "c_f": corner,
                 "a_g": (-8.0, 8.0), "c_g": corner,
                 "ln_kappa": (math.log(0.05), math.log(5.0))}
        lo = np.array([table[n][0] for n in self.names])
        hi = np.array([table[n][1] for n in self.names])
        return lo, hi


@dataclass(frozen=True)
class JointModel:
    """A calibrated (or trial) model: structure, parameter vector, reference rate."""

    structure: Structure
    x: np.ndarray
    x_ref: float                       # log10 of the static (lowest) rate of the data
    values: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "x", np.asarray(self.x, float).copy())
        object.__setattr__(self, "values", dict(zip(self.structure.names, self.x)))

    # ---------------------------------------------------------------- parameters per rate
    @property
    def l0s(self) -> float:
        return math.exp(self.values["ln_l0s"])

    @property
    def kappa(self) -> float:
        s = self.structure
        return s.kappa if s.kappa is not None else math.exp(self.values["ln_kappa"])

    def _h(self, x, name):
        v = self.values
        return v["a_" + name] * hinge(x, v["c_" + name], self.structure.hinge_width, self.x_ref)

    def fibre(self, rate: float) -> lk.RateParameters:
        """Fibre parameters at ``rate``; the ``l0`` slot holds l0 (paper, field) or l_d
        (chains)."""
        s, v = self.structure, self.values
        x = math.log10(rate)
        m0 = s.prior_m0 if s.tail == "fixed" else math.exp(v["ln_m0"])
        pg0 = s.prior_p_gr0 if s.tail in ("fixed", "m0") else math.exp(v["ln_p_gr0"])
        ln_f = ln_g = 0.0
        if s.tail == "rate":
            ln_f, ln_g = float(self._h(x, "f")), float(self._h(x, "g"))
        ln_p = float(self._h(x, "p")) if "a_p" in v else 0.0
        ln_q = float(self._h(x, "q")) if "a_q" in v else 0.0
        mu = math.exp(v["ln_mu0"] + ln_p)
        delta = math.exp(v["ln_delta0"] + ln_q)
        if s.variant == "chains":
            length = math.exp(v["ln_ld4"] - v["b_d"] * math.log(10.0)
                              * (x - math.log10(LD_REFERENCE_RATE)))
        else:
            length = math.exp(v["ln_l0s"] + float(self._h(x, "l")))
        p_gr = min(pg0 * math.exp(ln_g), 0.5)
        return lk.RateParameters(l0=length, m=m0 * math.exp(ln_f), p_gr=p_gr, mu=mu,
                                 delta=delta)

    def rate_functions(self, rates) -> dict:
        """l0 (or l_d), f, g, p, q at ``rates`` (the model-file quantities, for reports)."""
        s0 = self.fibre(10.0 ** self.x_ref)
        out = {"rate": [], "length": [], "f": [], "g": [], "p": [], "q": []}
        for r in np.atleast_1d(rates):
            fp = self.fibre(float(r))
            out["rate"].append(float(r))
            out["length"].append(fp.l0)
            out["f"].append(fp.m / s0.m)
            out["g"].append(fp.p_gr / s0.p_gr)
            out["p"].append(fp.mu / s0.mu)
            out["q"].append(fp.delta / s0.delta)
        return out

    # ---------------------------------------------------------------- distributions
    def cell(self, sizes, rate: float) -> "CellDistribution":
        """The strength distributions at ``sizes`` (m) and one rate."""
        sizes = np.atleast_1d(np.asarray(sizes, float))
        s = self.structure
        fp = self.fibre(rate)
        l0s = self.l0s
        vfield = lambda side: square_variance(side, s.correlation_length)  # noqa: E731
        kc = self.kappa * s.field_cov
        if s.variant in ("paper", "field"):
            sp = lk.specimen_parameters(sizes, fp, l0s, s.bundle_count)
            if s.variant == "field":
                side_b = np.sqrt(np.maximum(np.minimum(fp.l0 ** 2, sizes ** 2), l0s ** 2))
                delta = np.sqrt(sp.delta ** 2 + (kc * fp.mu) ** 2 * vfield(side_b))
                sp = _with_delta(sp, delta)
            return CellDistribution(sizes=sizes, chain=sp)
        if s.transition is None:
            side_c = np.clip(sizes, l0s, max(fp.l0, l0s))
        else:
            r = float(s.transition)
            side_c = np.maximum((sizes ** -r + fp.l0 ** -r) ** (-1.0 / r),
                                np.minimum(sizes, l0s))
        chain_rp = lk.RateParameters(l0s, fp.m, fp.p_gr, fp.mu, fp.delta)
        sp = lk.specimen_parameters(side_c, chain_rp, l0s, s.bundle_count)
        mu_c, s_c = lk.specimen_moments(sp, _SIMPSON_POINTS)
        n_p = np.maximum((sizes / side_c) ** 2, 1.0)
        if s.field_average == "crack_band":
            v_f = crack_band_variance(sizes, side_c, np.minimum(l0s, side_c),
                                      s.correlation_length)
        else:
            v_f = vfield(sizes)
        fld = (kc * mu_c) ** 2 * v_f
        if s.chain_field:
            # the chains' own scatter, conditional on the specimen's field mean, averages
            # over the n_p chains; the field mean's part does not
            ind = s_c ** 2 / n_p
            many = np.ones(sizes.shape, bool)
        else:
            fld_c = np.minimum((kc * mu_c) ** 2 * vfield(side_c), s_c ** 2)
            ind = (s_c ** 2 - fld_c) / n_p
            many = n_p > 1.0 + 1e-12
        a = n_p ** (-1.0 / 6.0)
        alpha = np.where(many, np.sqrt(ind) * a / s_c, 1.0)
        beta = np.where(many, np.sqrt(np.maximum(ind * (1.0 - a * a) + fld, 0.0)), 0.0)
        return CellDistribution(sizes=sizes, chain=sp, chain_mean=mu_c, chain_std=s_c,
                                alpha=alpha, beta=beta)

    def moments(self, sizes, rate: float) -> tuple[np.ndarray, np.ndarray]:
        return self.cell(sizes, rate).moments()


def _with_delta(sp: lk.SpecimenParameters, delta: np.ndarray) -> lk.SpecimenParameters:
    sigma_gr, log_rf, gaussian = lk.graft_point(sp.m, sp.log_p_gr, sp.mu, delta)
    return lk.SpecimenParameters(n=sp.n, n_b=sp.n_b, m=sp.m, log_p_gr=sp.log_p_gr, mu=sp.mu,
                                 delta=delta, sigma_gr=sigma_gr, log_rf=log_rf,
                                 gaussian=gaussian)


def _column(sp: lk.SpecimenParameters, idx=None) -> lk.SpecimenParameters:
    """The (k,) parameters as (k, 1) columns (or row ``idx`` as (1,))."""
    if idx is None:
        return lk.SpecimenParameters(*(getattr(sp, f)[:, None] for f in sp.__dataclass_fields__))
    return lk.SpecimenParameters(*(getattr(sp, f)[idx:idx + 1] for f in sp.__dataclass_fields__))


@dataclass(frozen=True)
class CellDistribution:
    """Strength distributions at several sizes of one rate.

    ``chain`` are the grafted chain parameters per size; for the "chains" structure the
    specimen is S = mu_c + alpha (C - mu_c) + beta G with C the chain's strength and G a
    standard normal (alpha = 1, beta = 0 where the specimen is one chain, and always for
    "paper" and "field").
    """

    sizes: np.ndarray
    chain: lk.SpecimenParameters
    chain_mean: np.ndarray | None = None
    chain_std: np.ndarray | None = None
    alpha: np.ndarray | None = None
    beta: np.ndarray | None = None

    def _mixed(self) -> np.ndarray:
        if self.beta is None:
            return np.zeros(self.sizes.shape, bool)
        return self.beta > 0

    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        if self.chain_mean is None:
            return lk.specimen_moments(self.chain, _SIMPSON_POINTS)
        var = (self.alpha * self.chain_std) ** 2 + self.beta ** 2
        return self.chain_mean.copy(), np.sqrt(var)

    # -- one size j --------------------------------------------------------------------
    def _chain_j(self, j):
        return _column(self.chain, j)

    def _mixture_j(self, j: int):
        """(μ_C, σ_C, α, β) of size j, the chain's moments and the mixture's weights."""
        return (float(self.chain_mean[j]), float(self.chain_std[j]), float(self.alpha[j]),
                float(self.beta[j]))

    def log_pdf(self, j: int, s: np.ndarray) -> np.ndarray:
        """log density (1/Pa) of size j at strengths ``s``."""
        s = np.asarray(s, float)
        spj = self._chain_j(j)
        if not self._mixed()[j]:
            return lk.log_pdf(s, spj)
        mu, sc, a, b = self._mixture_j(j)
        if a * sc >= b:
            # integrate over G: f_S(s) = E_G[f_C(mu + (s - mu - b G)/a) / a]
            c = mu + (s[:, None] - mu - b * _GH_NODES[None, :]) / a
            lp = lk.log_pdf(c, spj) - math.log(a)
            return special.logsumexp(lp, b=_GH_WEIGHTS[None, :], axis=1)
        # integrate over the chain's quantiles: f_S(s) = E_C[phi((s - mu - a (C - mu))/b)/b]
        c = lk.ppf_from_log_sf(np.log1p(-_GL_U), spj)
        z = (s[:, None] - mu - a * (c[None, :] - mu)) / b
        lp = -0.5 * z * z - 0.5 * math.log(2.0 * math.pi) - math.log(b)
        return special.logsumexp(lp, b=_GL_W[None, :], axis=1)

    def log_sf(self, j: int, s: np.ndarray) -> np.ndarray:
        """log survival probability of size j at strengths ``s``."""
        s = np.asarray(s, float)
        spj = self._chain_j(j)
        if not self._mixed()[j]:
            return lk.log_sf(s, spj)
        mu, sc, a, b = self._mixture_j(j)
        if a * sc >= b:
            c = mu + (s[:, None] - mu - b * _GH_NODES[None, :]) / a
            return special.logsumexp(lk.log_sf(c, spj), b=_GH_WEIGHTS[None, :], axis=1)
        c = lk.ppf_from_log_sf(np.log1p(-_GL_U), spj)
        z = (s[:, None] - mu - a * (c[None, :] - mu)) / b
        return special.logsumexp(special.log_ndtr(-z), b=_GL_W[None, :], axis=1)

    def quantile(self, j: int, pf: float) -> float:
        """The strength at failure probability ``pf`` of size j."""
        return float(self.quantiles_from_log_sf(j, np.array([math.log1p(-pf)]))[0])

    def quantiles_from_log_sf(self, j: int, log_sf: np.ndarray) -> np.ndarray:
        """The strengths of size j at the survival log-probabilities ``log_sf`` (an array:
        log1p(-P_f) for the lower tail, log(q) for the upper one, both without cancellation);
        exact inversion of the chain where size j is one chain, else a bisection of
        :meth:`log_sf` to 1e-10 relative, all targets at once."""
        target = np.asarray(log_sf, float).ravel()
        spj = self._chain_j(j)
        if not self._mixed()[j]:
            return np.asarray(lk.ppf_from_log_sf(target, spj), float).reshape(target.shape)
        mean, std = self.moments()
        lo = np.full(target.shape, max(float(mean[j] - 40 * std[j]), 1e-9 * float(mean[j])))
        hi = np.full(target.shape, float(mean[j] + 40 * std[j]))
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            above = self.log_sf(j, mid) > target
            lo = np.where(above, mid, lo)
            hi = np.where(above, hi, mid)
            if np.all(hi - lo < 1e-10 * mid):
                break
        return 0.5 * (lo + hi)

    def sample(self, j: int, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` strengths of size j: the chain by exact inversion, plus beta G."""
        c = lk.ppf_from_log_sf(-rng.standard_exponential(count), self._chain_j(j))
        if not self._mixed()[j]:
            return c
        mu, _, a, b = self._mixture_j(j)
        return mu + a * (c - mu) + b * rng.standard_normal(count)

    def log_likelihood(self, broken: list, censored: list) -> float:
        """Sum of log pdf (broken) and log sf (censored) over the sizes; lists per size of
        ascending strengths."""
        if not self._mixed().any():
            return lk.summed_log_likelihood(self.chain, broken, censored)
        total = 0.0
        for j in range(self.sizes.size):
            if broken[j].size:
                total += float(self.log_pdf(j, broken[j]).sum())
            if censored[j].size:
                total += float(self.log_sf(j, censored[j]).sum())
        return total
