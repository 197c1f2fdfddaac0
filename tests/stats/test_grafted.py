"""Grafted Gauss–Weibull distribution (spec §1, Eqs. 2a, 2b).

Oracles: the spec's parameter table, closed-form identities (round trips, pdf = dF/dx,
∫pdf = 1), an independent 50-digit evaluation with mpmath of Eqs. (2a, 2b) from the four
input parameters, scipy's generic machinery, and a Kolmogorov–Smirnov bound for sampling.
"""

import math

import mpmath
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from scipy import integrate, special
from scipy import stats as sps

from ratescale.errors import InputError
from ratescale.stats import GraftedGaussWeibull, scipy_class

pytestmark = pytest.mark.filterwarnings("error")

CASES = [
    dict(m=30.0, p_gr=5e-4, mu=0.998862, delta=0.201666, tail="power"),
    dict(m=30.0, p_gr=5e-4, mu=0.998862, delta=0.201666, tail="weibull"),
    dict(m=8.0, p_gr=0.05, mu=130e6, delta=26e6, tail="power"),
    dict(m=12.0, p_gr=0.3, mu=1.0, delta=0.15, tail="weibull"),
    dict(m=60.0, p_gr=1e-9, mu=2.0, delta=0.2, tail="power"),
]


@pytest.fixture(params=range(len(CASES)), ids=lambda i: f"case{i}")
def dist(request):
    return GraftedGaussWeibull(**CASES[request.param])


@pytest.mark.parametrize(
    "tail, mu, delta, sigma_gr, s0, r_f",
    [("power", 0.998862, 0.201666, 0.426261, 0.549174, 1.001764),
     ("weibull", 0.998862, 0.201665, 0.426247, 0.549151, 1.001764)])
def test_reproduces_spec_table(tail, mu, delta, sigma_gr, s0, r_f):
    d = GraftedGaussWeibull.from_moments(mean=1.0, cov=0.2, m=30, p_gr=5e-4, tail=tail)
    got = (d.mu, d.delta, d.sigma_gr, d.s0, d.r_f)
    # The table is printed to six decimals: agreement within half a unit of the last digit.
    np.testing.assert_allclose(got, (mu, delta, sigma_gr, s0, r_f), rtol=0, atol=1e-5)
    assert d.mean() == pytest.approx(1.0, rel=1e-12)
    assert d.std() == pytest.approx(0.2, rel=1e-12)


def test_graft_conditions_hold(dist):
    """P1(σ_gr) = P_gr from both sides, pdf continuous at σ_gr, P1(∞) = 1 via r_f."""
    s = dist.sigma_gr
    left, right = np.nextafter(s, 0), np.nextafter(s, np.inf)
    assert dist.cdf(left) == pytest.approx(dist.p_gr, rel=1e-12)
    assert dist.cdf(right) == pytest.approx(dist.p_gr, rel=1e-12)
    assert dist.pdf(left) == pytest.approx(dist.pdf(right), rel=1e-10)
    z_gr = (s - dist.mu) / dist.delta
    assert dist.r_f * sps.norm.sf(z_gr) == pytest.approx(1 - dist.p_gr, rel=1e-13)
    assert float(dist.cdf(dist.mu + 40 * dist.delta)) == 1.0


def test_round_trips(dist):
    q = np.concatenate([np.logspace(-15, -1, 40), np.linspace(0.1, 0.9, 17),
                        1 - np.logspace(-1, -12, 30)])
    np.testing.assert_allclose(dist.cdf(dist.ppf(q)), q, rtol=1e-11)
    p = np.logspace(-15, -0.01, 60)
    np.testing.assert_allclose(dist.sf(dist.isf(p)), p, rtol=1e-11)
    x = dist.ppf(np.linspace(0.01, 0.99, 25))
    np.testing.assert_allclose(dist.ppf(dist.cdf(x)), x, rtol=1e-11)


def test_pdf_is_derivative_of_cdf(dist):
    x = dist.ppf(np.concatenate([np.logspace(-8, -1, 15), np.linspace(0.1, 0.99, 15)]))
    x = x[np.abs(x - dist.sigma_gr) > 1e-4 * dist.sigma_gr]  # the kink of pdf'
    h = 1e-5 * x
    numeric = (dist.cdf(x + h) - dist.cdf(x - h)) / (2 * h)
    np.testing.assert_allclose(dist.pdf(x), numeric, rtol=1e-6)
    np.testing.assert_allclose(dist.logpdf(x), np.log(dist.pdf(x)), rtol=1e-13)


def test_pdf_integrates_to_one_and_moments(dist):
    hi = dist.mu + 15 * dist.delta
    tail, _ = integrate.quad(dist.pdf, 0, dist.sigma_gr, epsabs=0, epsrel=1e-13, limit=200)
    core, _ = integrate.quad(dist.pdf, dist.sigma_gr, hi, epsabs=0, epsrel=1e-13, limit=200)
    assert tail == pytest.approx(dist.p_gr, rel=1e-9)
    assert tail + core == pytest.approx(1.0, abs=1e-12)
    e1 = sum(integrate.quad(lambda x: x * dist.pdf(x), a, b, epsabs=0, epsrel=1e-13,
                            limit=200)[0] for a, b in ((0, dist.sigma_gr), (dist.sigma_gr, hi)))
    e2 = sum(integrate.quad(lambda x: x * x * dist.pdf(x), a, b, epsabs=0, epsrel=1e-13,
                            limit=200)[0] for a, b in ((0, dist.sigma_gr), (dist.sigma_gr, hi)))
    assert dist.mean() == pytest.approx(e1, rel=1e-11)
    assert dist.var() == pytest.approx(e2 - e1 * e1, rel=1e-9)


def test_logsf_matches_log_of_one_minus_cdf(dist):
    x = dist.ppf(np.linspace(1e-3, 0.999, 50))
    np.testing.assert_allclose(dist.logsf(x), np.log1p(-dist.cdf(x)), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dist.logcdf(x), np.log(dist.cdf(x)), rtol=1e-12)


def _mp_cdf_sf(d, x):
    """Eqs. (2a, 2b) at 50 digits from the solved constants (independent code path)."""
    mpmath.mp.dps = 50
    x = mpmath.mpf(x)
    s0, m = mpmath.mpf(d.s0), mpmath.mpf(d.m)
    if x <= d.sigma_gr:
        t = (x / s0) ** m
        cdf = t if d.tail == "power" else -mpmath.expm1(-t)
        return cdf, 1 - cdf
    z = (x - d.mu) / mpmath.mpf(d.delta)
    z_gr = (mpmath.mpf(d.sigma_gr) - d.mu) / mpmath.mpf(d.delta)
    r_f = (1 - mpmath.mpf(d.p_gr)) / mpmath.ncdf(-z_gr)
    sf = r_f * mpmath.ncdf(-z)
    return 1 - sf, sf


def test_deep_tail_relative_accuracy(dist):
    """Relative error ≤ 1e-8 of cdf and sf for probabilities down to 1e-12."""
    probs = np.logspace(-12, -1, 23)
    for x in dist.ppf(probs):
        ref_cdf, _ = _mp_cdf_sf(dist, x)
        assert float(dist.cdf(x)) == pytest.approx(float(ref_cdf), rel=1e-8)
    for x in dist.isf(probs):
        _, ref_sf = _mp_cdf_sf(dist, x)
        assert float(dist.sf(x)) == pytest.approx(float(ref_sf), rel=1e-8)


def test_ppf_from_normal_deep_tails(dist):
    deep = np.logspace(np.log10(8), np.log10(60), 12)
    z = np.unique(np.round(np.concatenate([-deep, np.linspace(-8, 8, 17), deep]), 9))
    x = dist.ppf_from_normal(z)
    assert np.all(np.isfinite(x)) and np.all(np.diff(x) > 0)
    lo = z < 0
    np.testing.assert_allclose(dist.logcdf(x[lo]), special.log_ndtr(z[lo]), rtol=1e-10)
    np.testing.assert_allclose(dist.logsf(x[~lo]), special.log_ndtr(-z[~lo]), rtol=1e-10)
    mid = np.abs(z) < 5
    np.testing.assert_allclose(x[mid], dist.ppf(special.ndtr(z[mid])), rtol=1e-10)


def test_sampling_matches_cdf(dist):
    sample = dist.sample(20000, rng=np.random.default_rng(20261212))
    ks = sps.kstest(sample, dist.cdf)
    # Fixed seed; the critical value of the KS statistic at α = 1e-3 is 1.95/√n.
    assert ks.statistic < 1.95 / math.sqrt(sample.size)


def test_from_moments_scales():
    a = GraftedGaussWeibull.from_moments(mean=1.0, cov=0.15, m=20, p_gr=1e-3)
    b = GraftedGaussWeibull.from_moments(mean=120e6, cov=0.15, m=20, p_gr=1e-3)
    assert b.mean() == pytest.approx(120e6, rel=1e-12)
    assert b.std() == pytest.approx(18e6, rel=1e-11)
    assert b.sigma_gr == pytest.approx(120e6 * a.sigma_gr, rel=1e-12)
    assert b.r_f == pytest.approx(a.r_f, rel=1e-12)


@pytest.mark.parametrize("log_p", [math.log(1e-300), -1e4, -math.inf])
def test_graceful_gaussian_limit(log_p):
    """Tiny P_gr (high rates): no NaN, no warning, and the Gaussian core is recovered."""
    mu, delta = 1.0, 0.1
    d = GraftedGaussWeibull.from_log_p_gr(m=3000.0, log_p_gr=log_p, mu=mu, delta=delta)
    x = np.linspace(0.0, 2.0, 401)
    gauss = sps.norm(mu, delta)
    assert np.all(np.isfinite(d.logsf(x[:-1]))) and np.all(np.isfinite(d.pdf(x)))
    np.testing.assert_allclose(d.cdf(x), gauss.cdf(x), atol=1e-12)
    up = x > mu
    np.testing.assert_allclose(d.sf(x[up]), gauss.sf(x[up]), rtol=1e-12)
    assert d.mean() == pytest.approx(mu, rel=1e-14)
    assert d.std() == pytest.approx(delta, rel=1e-12)
    z = np.array([-60.0, -9.0, 0.0, 9.0, 60.0])
    assert np.all(np.isfinite(d.ppf_from_normal(z)))


def test_limit_is_continuous_in_p_gr():
    """The Gaussian limit is approached continuously (no switch at a threshold)."""
    x = np.linspace(0.2, 0.6, 41)
    ref = GraftedGaussWeibull.from_log_p_gr(m=30.0, log_p_gr=-math.inf, mu=1.0, delta=0.2)
    for p in (1e-6, 1e-9, 1e-12, 1e-15, 1e-18):
        d = GraftedGaussWeibull(m=30.0, p_gr=p, mu=1.0, delta=0.2)
        err = np.max(np.abs(d.cdf(x) - ref.cdf(x)))
        # The distance shrinks linearly in P_gr (σ_gr ∝ P_gr as P_gr → 0).
        assert err < 100 * p


def test_scipy_interface():
    d = GraftedGaussWeibull(**CASES[2])
    X = d.to_scipy()
    assert repr(X).startswith("GraftedGaussWeibull(")  # scipy names it after the adapter
    x = d.ppf(np.linspace(0.001, 0.999, 11))
    np.testing.assert_allclose(X.cdf(x), d.cdf(x), rtol=1e-14)
    np.testing.assert_allclose(X.logccdf(x), d.logsf(x), rtol=1e-14)
    np.testing.assert_allclose(X.icdf([0.01, 0.5]), d.ppf([0.01, 0.5]), rtol=1e-14)
    assert X.mean() == pytest.approx(d.mean(), rel=1e-14)
    assert X.standard_deviation() == pytest.approx(d.std(), rel=1e-12)
    # scipy's generic machinery on top of our methods (median through its own inversion).
    assert X.median() == pytest.approx(float(d.ppf(0.5)), rel=1e-12)
    draws = X.sample(5, rng=np.random.default_rng(3))
    assert draws.shape == (5,) and np.all(draws > 0)
    assert (2 * X).mean() == pytest.approx(2 * d.mean(), rel=1e-14)
    Y = scipy_class("power")(m=np.array([20.0, 30.0]), p_gr=5e-4, mu=1.0, delta=0.2)
    assert Y.mean().shape == (2,)
    assert Y.mean()[1] == pytest.approx(GraftedGaussWeibull(30.0, 5e-4, 1.0, 0.2).mean())


@pytest.mark.parametrize("kwargs, word", [
    (dict(m=0.0, p_gr=1e-3, mu=1.0, delta=0.1), "m=0.0"),
    (dict(m=-3, p_gr=1e-3, mu=1.0, delta=0.1), "m=-3"),
    (dict(m=10, p_gr=0.0, mu=1.0, delta=0.1), "p_gr=0.0"),
    (dict(m=10, p_gr=1.0, mu=1.0, delta=0.1), "p_gr=1.0"),
    (dict(m=10, p_gr=1e-3, mu=1.0, delta=0.0), "delta=0.0"),
    (dict(m=10, p_gr=1e-3, mu=-1.0, delta=0.1), "mu=-1.0"),
    (dict(m=10, p_gr=1e-3, mu=1.0, delta=0.1, tail="exp"), "tail='exp'"),
])
def test_bad_parameters_name_the_value(kwargs, word):
    with pytest.raises(InputError, match=word.replace("(", r"\(")):
        GraftedGaussWeibull(**kwargs)


def test_sample_requires_generator():
    d = GraftedGaussWeibull(**CASES[0])
    with pytest.raises(InputError, match="Generator"):
        d.sample(3, rng=None)


@settings(max_examples=60, deadline=None)
@given(m=st.floats(1.5, 500.0), log10_p=st.floats(-200.0, -0.5), cov=st.floats(0.02, 0.45),
       tail=st.sampled_from(["power", "weibull"]))
def test_property_graft_and_round_trip(m, log10_p, cov, tail):
    """Over a wide parameter box: the graft equations hold and ppf inverts cdf."""
    d = GraftedGaussWeibull.from_log_p_gr(m=m, log_p_gr=log10_p * math.log(10), mu=1.0,
                                          delta=cov, tail=tail)
    assert 0.0 < d.sigma_gr and np.isfinite(d.s0) and d.r_f >= 1.0 - d.p_gr
    if d.p_gr > 1e-300:
        left, right = np.nextafter(d.sigma_gr, 0), np.nextafter(d.sigma_gr, np.inf)
        assert d.pdf(left) == pytest.approx(d.pdf(right), rel=1e-8)
        assert d.cdf(left) == pytest.approx(d.p_gr, rel=1e-9)
    q = np.array([1e-10, 1e-4, 0.2, 0.5, 0.8, 1 - 1e-6])
    np.testing.assert_allclose(d.cdf(d.ppf(q)), q, rtol=1e-9)
    assert np.all(np.diff(d.ppf(q)) > 0)


@pytest.mark.parametrize("tail", ["power", "weibull"])
@pytest.mark.parametrize("m, p_gr, delta", [(0.004, 1e-3, 0.2), (0.5, 1e-300, 0.2),
                                            (0.05, 0.3, 0.2), (485.0, 0.75, 1.0)])
def test_constants_beyond_double_range(m, p_gr, delta, tail):
    """m ≪ 1: s0 = σ_gr P_gr^{-1/m} may exceed 1.8e308 and Γ(1 + 1/m) overflows; large m·P_gr
    puts σ_gr ≈ μ + 38δ, where r_f = (1 − P_gr)/(1 − Φ(z_gr)) overflows. No error, no warning
    (filterwarnings=error), and the moments still equal ∫ sf and ∫ 2x sf."""
    d = GraftedGaussWeibull(m=m, p_gr=p_gr, mu=1.0, delta=delta, tail=tail)
    assert (d.s0 == math.inf) == (d.log_s0 > 709)
    assert (d.r_f == math.inf) == (d.log_r_f > 709)
    q = np.array([1e-12, 1e-6, 1e-3, 0.2, 0.5, 0.9])
    # Tail quantiles σ_gr (q/P_gr)^{1/m} below the smallest double (m = 0.004: 1e-2250) are 0.
    q = q[(d.ppf(q) > 0.0) | (q >= p_gr)]
    np.testing.assert_allclose(d.cdf(d.ppf(q)), q, rtol=1e-10)
    hi = max(d.mu, d.sigma_gr) + 15 * d.delta
    pts = (d.sigma_gr, hi)
    e1 = sum(integrate.quad(d.sf, a, b, epsabs=0, epsrel=1e-12, limit=200)[0]
             for a, b in ((0, pts[0]), pts))
    e2 = sum(integrate.quad(lambda x: 2 * x * d.sf(x), a, b, epsabs=0, epsrel=1e-12,
                            limit=200)[0] for a, b in ((0, pts[0]), pts))
    assert d.mean() == pytest.approx(e1, rel=1e-10)
    assert d.var() == pytest.approx(e2 - e1 * e1, rel=1e-8)


@pytest.mark.parametrize("tail", ["power", "weibull"])
@pytest.mark.parametrize("m", [5.0, 30.0, 100.0])
@pytest.mark.parametrize("p_gr", [1e-6, 5e-4, 0.01])
@pytest.mark.parametrize("cov", [0.05, 0.2, 0.3])
def test_from_moments_over_a_parameter_grid(cov, p_gr, m, tail):
    """The solve succeeds wherever the residual does: it must not hinge on hybr's flag."""
    d = GraftedGaussWeibull.from_moments(mean=2.0, cov=cov, m=m, p_gr=p_gr, tail=tail)
    assert d.mean() == pytest.approx(2.0, rel=1e-11)
    assert d.std() == pytest.approx(2.0 * cov, rel=1e-10)


def test_from_moments_takes_numpy_scalars_and_rejects_bad_targets():
    a = GraftedGaussWeibull.from_moments(mean=np.int64(2), cov=np.float32(0.25), m=30,
                                         p_gr=5e-4)
    assert a.mean() == pytest.approx(2.0, rel=1e-11)
    assert a.std() == pytest.approx(2.0 * float(np.float32(0.25)), rel=1e-10)
    for kwargs, word in ((dict(mean=-1.0), "mean=-1.0"), (dict(cov=0.0), "cov=0.0"),
                         (dict(mean="big"), "mean='big'"), (dict(cov=math.nan), "cov=nan")):
        with pytest.raises(InputError, match=word):
            GraftedGaussWeibull.from_moments(**{"mean": 1.0, "cov": 0.2, **kwargs}, m=30,
                                             p_gr=5e-4)


def test_from_moments_infeasible_names_the_request():
    """m = 100, P_gr = 0.05 caps the CoV near 0.13 (a scan over μ, δ); asking 0.2 must fail
    with the user's values in the message, not an internal iterate such as mu=-0.37."""
    with pytest.raises(InputError, match=r"no grafted Gauss–Weibull has mean=1.0, cov=0.2 "
                                         r"with m=100.0, p_gr=0.05"):
        GraftedGaussWeibull.from_moments(mean=1.0, cov=0.2, m=100.0, p_gr=0.05)
    with pytest.raises(InputError, match="p_gr=1.5"):
        GraftedGaussWeibull.from_moments(mean=1.0, cov=0.2, m=10.0, p_gr=1.5)
