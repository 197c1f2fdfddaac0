"""Rate-dependent finite weakest-link model (spec §1, §8.A; Eqs. 1, 3–10, 26, 27).

Oracles: hand evaluation of Eqs. (3, 5–8); the chain identity 1 − P_f = (1 − P1)^k at 50
digits (mpmath); adaptive quadrature (scipy.integrate.quad) for Eqs. (9, 10);
``scipy.stats.order_statistic`` for integer chains; a Monte-Carlo of the model's own
definition (fibres → weighted bundle, Eq. 4 → minimum over links); the asymptotes (26, 27).
"""

import math

import mpmath
import numpy as np
import pytest
from scipy import integrate, stats

from ratescale.errors import InputError
from ratescale.stats import (
    ExtrapolationWarning,
    GraftedGaussWeibull,
    RateDependentWeakestLink,
    RateFunctions,
    StaticRVE,
    asymptotes,
)

pytestmark = pytest.mark.filterwarnings("error")

ISSUE_RATES = dict(rate=[1, 1e4, 1e5], l0=[2e-5, 3e-5, 1e3], f=[1, 1.2, 1.5], g=[1, 0.5, 0.1],
                   p=[1, 1.3, 1.8], q=[1, 0.95, 0.9])
STATIC = StaticRVE(l0=2e-5, m=30, p_gr=5e-4, mu=1.3e8, delta=2.6e7)


@pytest.fixture(scope="module")
def model():
    return RateDependentWeakestLink(static_rve=STATIC, rate_functions=RateFunctions(**ISSUE_RATES))


# ---------------------------------------------------------------- rate tables
def test_rate_tables_interpolate_linearly_in_log10_rate():
    rf = RateFunctions(**ISSUE_RATES)
    at = rf.at(np.array([1.0, 100.0, 1e4, 10**4.5, 1e5]))
    np.testing.assert_allclose(at["f"], [1.0, 1.1, 1.2, 1.35, 1.5], rtol=1e-14)
    np.testing.assert_allclose(at["l0"][2], 3e-5, rtol=1e-14)
    np.testing.assert_allclose(at["q"][3], 0.925, rtol=1e-14)


@pytest.mark.parametrize("rate", [0.1, 1e6])
def test_rate_tables_flat_beyond_ends_with_warning(rate):
    rf = RateFunctions(**ISSUE_RATES)
    with pytest.warns(ExtrapolationWarning, match="outside the rate table"):
        at = rf.at(rate)
    end = 0 if rate < 1 else -1
    assert float(at["p"]) == ISSUE_RATES["p"][end]


@pytest.mark.parametrize("change, word", [
    (dict(rate=[1, 1e4, 1e4]), r"strictly increasing: rate\[1\]=10000.0"),
    (dict(rate=[1, 1e5, 1e4]), "strictly increasing"),
    (dict(f=[1, 1.2]), "f has 2 values but rate has 3"),
    (dict(q=[1, -0.5, 0.9]), r"q\[1\]=-0.5 must be positive"),
    (dict(l0=[2e-5, 0.0, 1e3]), r"l0\[1\]=0.0"),
    (dict(g=["a", 1, 1]), "g="),
])
def test_bad_rate_tables_name_the_value(change, word):
    with pytest.raises(InputError, match=word):
        RateFunctions(**{**ISSUE_RATES, **change})


@pytest.mark.parametrize("kwargs, word", [
    (dict(l0=-1e-5), "l0=-1e-05"), (dict(m=0), "m=0"), (dict(p_gr=1.5), "p_gr=1.5"),
    (dict(p_gr=0.0), "p_gr=0.0"), (dict(delta=0), "delta=0"), (dict(mu=float("nan")), "mu=nan"),
])
def test_bad_static_rve(kwargs, word):
    base = dict(l0=2e-5, m=30, p_gr=5e-4, mu=1.3e8, delta=2.6e7)
    with pytest.raises(InputError, match=word):
        StaticRVE(**{**base, **kwargs})


def test_bad_model_options_and_inputs(model):
    rf = RateFunctions(**ISSUE_RATES)
    with pytest.raises(InputError, match="bundle_count='round'"):
        RateDependentWeakestLink(static_rve=STATIC, rate_functions=rf, bundle_count="round")
    with pytest.raises(InputError, match=r"g\[0\]=5000.0"):
        RateDependentWeakestLink(static_rve=STATIC, rate_functions=RateFunctions(
            **{**ISSUE_RATES, "g": [5000, 1, 1]}))
    with pytest.raises(InputError, match="size -0.001"):
        model.strength(-1e-3, 1.0)
    with pytest.raises(InputError, match="strain rate 0.0"):
        model.strength(1e-3, 0.0)
    with pytest.raises(InputError, match="size 0.0"):
        model.mean_std(np.array([1e-4, 0.0]), 1.0)


# ---------------------------------------------------------------- Eqs. (3), (5)-(8)
def test_rve_parameters_by_hand(model):
    # ε̇ = 1e4: l0 = 3e-5, f 1.2, g 0.5, p 1.3, q 0.95. D = 1 mm: A > l0², n_b = (3/2)² = 2.25.
    s = model.strength(size=1e-3, rate=1e4)
    assert s.n == pytest.approx(1e-6 / 9e-10, rel=1e-13)
    assert s.n_b == pytest.approx(2.25, rel=1e-13) and s.n_f == 3
    assert s.m == pytest.approx(3 * 30 * 1.2, rel=1e-13)
    assert s.log_p_gr == pytest.approx(3 * math.log(5e-4 * 0.5 / 3), rel=1e-13)
    assert s.mu == pytest.approx(1.3e8 * 1.3, rel=1e-13)
    assert s.delta == pytest.approx(2.6e7 * 0.95 * math.sqrt(2 + 0.25**2) / 2.25, rel=1e-13)
    # D = 25 µm < l0: n_b = A/l0s² = 1.5625; n < 1 so the chain is one RVE (P_f = P1).
    t = model.strength(size=2.5e-5, rate=1e4)
    assert t.n_b == pytest.approx(1.5625, rel=1e-13) and t.n_f == 2 and t.n < 1
    x = t.ppf([1e-6, 0.3, 0.9])
    np.testing.assert_allclose(t.cdf(x), t.rve.cdf(x), rtol=1e-13)
    # Continuous switch: N = n_b in Eqs. (5), (6); Eq. (8) keeps ⌈n_b⌉.
    cont = RateDependentWeakestLink(static_rve=STATIC, rate_functions=model.rate_functions,
                                    bundle_count="continuous").strength(size=1e-3, rate=1e4)
    assert cont.m == pytest.approx(2.25 * 30 * 1.2, rel=1e-13)
    assert cont.log_p_gr == pytest.approx(2.25 * math.log(5e-4 * 0.5 / 2.25), rel=1e-13)
    assert cont.delta == pytest.approx(s.delta, rel=1e-13)


def test_static_rve_small_specimen_is_clamped_to_one_fibre(model):
    s = model.strength(size=1e-5, rate=1.0)  # D < l0s: n_b = max(1, ·) = 1, n < 1
    assert s.n_b == 1.0 and s.n_f == 1 and s.n == pytest.approx(0.25)
    assert (s.m, s.p_gr, s.mu, s.delta) == pytest.approx((30, 5e-4, 1.3e8, 2.6e7), rel=1e-13)


def test_integer_bundle_does_not_gain_a_fibre_from_rounding():
    rf = RateFunctions(rate=[1.0], l0=[1.0], f=[1.0], g=[1.0], p=[1.0], q=[1.0])
    m = RateDependentWeakestLink(static_rve=StaticRVE(l0=0.1, m=10, p_gr=1e-3, mu=1, delta=.1),
                                 rate_functions=rf)
    s = m.strength(size=0.2, rate=1.0)  # n_b = (0.2/0.1)² = 4 up to rounding
    assert s.n_f == 4


# ---------------------------------------------------------------- Eq. (1)
CHAIN_CASES = [(5e-5, 1.0), (1e-3, 1.0), (1.0, 1.0), (5e-5, 1e4), (2e-3, 1e4), (5e-5, 1e5),
               (1e-2, 1e5)]


@pytest.mark.parametrize("size, rate", CHAIN_CASES)
def test_chain_deep_tail_matches_50_digit_evaluation(model, size, rate):
    s = model.strength(size=size, rate=rate)
    mpmath.mp.dps = 50
    k = mpmath.mpf(s.exponent)
    for q in (1e-12, 1e-9, 1e-6, 1e-3, 0.5):
        x = float(s.ppf(q))
        p1 = mpmath.mpf(float(s.rve.cdf(x)))  # P1 itself is tested in test_grafted.py
        ref = 1 - (1 - p1) ** k
        assert float(s.cdf(x)) == pytest.approx(float(ref), rel=1e-8)
        assert float(s.cdf(x)) == pytest.approx(q, rel=1e-9)


@pytest.mark.parametrize("size, rate", CHAIN_CASES)
def test_chain_round_trips_and_density(model, size, rate):
    s = model.strength(size=size, rate=rate)
    q = np.concatenate([np.logspace(-14, -1, 14), np.linspace(0.1, 0.9, 9)])
    np.testing.assert_allclose(s.cdf(s.ppf(q)), q, rtol=1e-10)
    np.testing.assert_allclose(s.sf(s.isf(q)), q, rtol=1e-10)
    x = s.ppf(np.linspace(0.02, 0.98, 13))
    h = 1e-4 * s.std()
    np.testing.assert_allclose(s.pdf(x), (s.cdf(x + h) - s.cdf(x - h)) / (2 * h), rtol=1e-5)
    z = np.array([-30.0, -10.0, -1.0, 0.0, 1.0, 10.0])
    np.testing.assert_allclose(s.logcdf(s.ppf_from_normal(z)), stats.norm.logcdf(z), rtol=1e-9)


# ---------------------------------------------------------------- Eqs. (9), (10)
def _quad_moments(s):
    pts = sorted(set(float(v) for v in s.ppf([1e-12, 1e-6, 1e-3, 0.1, 0.5, 0.9, 0.999, 1 - 1e-6]))
                 | {s.rve.sigma_gr})
    hi = float(s.isf(1e-18))
    pts = [p for p in pts if 0 < p < hi]
    e1 = integrate.quad(s.sf, 0.0, hi, points=pts, epsabs=0, epsrel=1e-11, limit=500)[0]
    c = float(s.median())  # second moment about the median: no cancellation
    e2 = integrate.quad(lambda x: 2 * (x - c) * (s.sf(x) if x > c else -s.cdf(x)), 0.0, hi,
                        points=sorted(pts + [c]), epsabs=0, epsrel=1e-11, limit=500)[0]
    return e1, math.sqrt(e2 - (e1 - c) ** 2)


@pytest.mark.parametrize("size, rate", CHAIN_CASES + [(1e-4, 3e4), (7e-5, 5e3)])
def test_mean_std_match_adaptive_quadrature(model, size, rate):
    s = model.strength(size=size, rate=rate)
    mean, std = _quad_moments(s)
    assert s.mean() == pytest.approx(mean, rel=1e-9)  # the required accuracy: ≤ 1e-6
    assert s.std() == pytest.approx(std, rel=1e-8)


def test_vectorised_curve_equals_pointwise(model):
    sizes = np.geomspace(1e-5, 1e-1, 9)
    for rate in (1.0, 2e3, 1e4, 1e5):
        mean, std = model.mean_std(sizes, rate)
        for D, m_, s_ in zip(sizes, mean, std):
            s = model.strength(D, rate)
            assert m_ == pytest.approx(s.mean(), rel=1e-13)
            assert s_ == pytest.approx(s.std(), rel=1e-12)
    grid_mean, _ = model.mean_std(sizes[:, None], np.array([1.0, 1e4])[None, :])
    assert grid_mean.shape == (9, 2)
    np.testing.assert_allclose(grid_mean[:, 1], model.mean(sizes, 1e4), rtol=1e-13)


@pytest.mark.parametrize("pf", [1e-9, 1e-6, 0.5])
def test_vectorised_quantile_inverts_the_chain_cdf(model, pf):
    """quantile(D, rate, pf) on a grid: cdf(quantile) = pf (ppf inverts to ~1e-11) and the
    same number as the one-specimen ppf."""
    sizes = np.geomspace(1e-5, 1e-1, 7)
    rates = np.array([1.0, 2e3, 1e5])
    q = model.quantile(sizes[:, None], rates[None, :], pf)
    assert q.shape == (7, 3)
    for i, d in enumerate(sizes):
        for j, r in enumerate(rates):
            s = model.strength(d, r)
            assert float(s.cdf(q[i, j])) == pytest.approx(pf, rel=1e-8)
            assert q[i, j] == pytest.approx(float(s.ppf(pf)), rel=1e-13)
    with pytest.raises(InputError, match="open interval"):
        model.quantile(1e-3, 1.0, 1.0)


def test_order_statistic_oracle_for_integer_chains():
    rf = RateFunctions.constant(1.0)
    m = RateDependentWeakestLink(static_rve=StaticRVE(l0=1.0, m=8, p_gr=0.05, mu=1.0,
                                                      delta=0.25), rate_functions=rf)
    for links in (2, 4, 9):
        s = m.strength(size=math.sqrt(links), rate=1.0)
        assert s.n == pytest.approx(links) and s.n_b == 1.0
        oracle = stats.order_statistic(s.rve.to_scipy(), r=1, n=links)
        x = s.ppf([1e-9, 1e-4, 0.05, 0.5, 0.95])
        np.testing.assert_allclose(s.cdf(x), oracle.cdf(x), rtol=1e-9)
        np.testing.assert_allclose(s.pdf(x), oracle.pdf(x), rtol=1e-9)
        # scipy integrates its pdf without splitting at σ_gr: its own accuracy is ~1e-7.
        assert s.mean() == pytest.approx(oracle.mean(), rel=1e-6)
        assert s.std() == pytest.approx(oracle.standard_deviation(), rel=1e-6)


# ---------------------------------------------------------------- Monte-Carlo oracle
def _mc_strength(fibre, n_b, n_f, links, count, rng):
    """Eq. (4) bundle of ⌈n_b⌉ fibres (weights 1, …, 1, n_b + 1 − ⌈n_b⌉), min over links."""
    fibres = fibre.sample((count, links, n_f), rng)
    w = np.ones(n_f)
    w[-1] = n_b + 1 - n_f
    bundles = fibres @ w / n_b
    return bundles.min(axis=1)


def _mc_case(static, rates, size, rate, seed):
    model = RateDependentWeakestLink(static_rve=static, rate_functions=rates)
    s = model.strength(size=size, rate=rate)
    at = rates.at(rate)
    fibre = GraftedGaussWeibull(m=static.m * float(at["f"]), p_gr=static.p_gr * float(at["g"]),
                                mu=static.mu * float(at["p"]), delta=static.delta * float(at["q"]))
    links = round(s.exponent)
    assert s.exponent == pytest.approx(links, rel=1e-12)
    x = _mc_strength(fibre, s.n_b, s.n_f, links, 40000, np.random.default_rng(seed))
    return s, x


@pytest.mark.parametrize("case", ["tail-chain", "gauss-bundle", "gauss-bundle-chain"])
def test_monte_carlo_of_the_model_definition(case):
    """Mean and std within 3 standard errors of a Monte-Carlo of Eqs. (1), (4).

    The model replaces the bundle by a grafted distribution with the parameters of
    Eqs. (5)–(8); that is exact for one fibre (any tail) and for Gaussian fibres (any n_b),
    the cases checked here.
    """
    if case == "tail-chain":  # n_b = 1, 7 links, heavy tail (P_gr = 5 %)
        static = StaticRVE(l0=1.0, m=8.0, p_gr=0.05, mu=1.0, delta=0.25)
        s, x = _mc_case(static, RateFunctions.constant(1.0), math.sqrt(7.0), 1.0, 1)
        assert s.n_b == 1.0
    elif case == "gauss-bundle":  # n_b = 2.5 fibres, one link, g → tail negligible
        static = StaticRVE(l0=1.0, m=10.0, p_gr=1e-3, mu=1.0, delta=0.2)
        rates = RateFunctions(rate=[1.0], l0=[10.0], f=[1.0], g=[1e-15], p=[1.2], q=[0.8])
        s, x = _mc_case(static, rates, math.sqrt(2.5), 1.0, 2)
        assert s.n_b == pytest.approx(2.5) and s.n_f == 3 and s.n < 1
    else:  # n_b = 4 fibres per RVE, 3 RVEs
        static = StaticRVE(l0=1.0, m=10.0, p_gr=1e-3, mu=1.0, delta=0.2)
        rates = RateFunctions(rate=[1.0], l0=[2.0], f=[1.0], g=[1e-15], p=[1.0], q=[1.0])
        s, x = _mc_case(static, rates, math.sqrt(12.0), 1.0, 3)
        assert s.n_b == pytest.approx(4.0) and s.n == pytest.approx(3.0)
    n = x.size
    sd = x.std(ddof=1)
    m4 = np.mean((x - x.mean()) ** 4)
    se_mean = sd / math.sqrt(n)
    se_std = math.sqrt(max(m4 - sd**4, 0.0) / (4 * sd**2 * n))
    assert abs(x.mean() - s.mean()) < 3 * se_mean
    assert abs(sd - s.std()) < 3 * se_std


def test_sampling_matches_chain_cdf(model):
    s = model.strength(size=1e-3, rate=1.0)
    x = s.sample(20000, rng=np.random.default_rng(7))
    assert stats.kstest(x, s.cdf).statistic < 1.95 / math.sqrt(x.size)  # α = 1e-3


# ---------------------------------------------------------------- asymptotes
def test_weibull_asymptote_eq26_is_approached_at_rate_one_over_n(model):
    """Large specimens at low rate: relative error of mean and std decays like 1/n."""
    sizes = np.geomspace(1e-2, 1.0, 5)
    mean, std = model.mean_std(sizes, 1.0)
    rve = model.strength(sizes[0], 1.0).rve
    kw = dict(l0=STATIC.l0, s0=rve.s0, m=rve.m)
    err_m = np.abs(mean / asymptotes.weibull_mean(sizes, **kw) - 1)
    err_s = np.abs(std / asymptotes.weibull_std(sizes, **kw) - 1)
    n = (sizes / STATIC.l0) ** 2
    for err in (err_m, err_s):
        slope = np.polyfit(np.log(n), np.log(err), 1)[0]
        assert slope == pytest.approx(-1.0, abs=0.01)
    assert err_s[-1] < 1e-9


def test_weibull_asymptote_closed_form():
    """Eq. (26) is the std of a Weibull variable with scale s0 (l0/D)^{2/m}."""
    D, l0, s0, m = 3e-3, 2e-5, 1.1e8, 24.0
    w = stats.weibull_min(c=m, scale=s0 * (l0 / D) ** (2 / m))
    assert asymptotes.weibull_std(D, l0=l0, s0=s0, m=m) == pytest.approx(w.std(), rel=1e-12)
    assert asymptotes.weibull_mean(D, l0=l0, s0=s0, m=m) == pytest.approx(w.mean(), rel=1e-13)


def test_high_rate_asymptote_eq27(model):
    """D < l0 at ε̇ = 1e5: std → δ_G0 q l0s/D, within the Eq. (8) bound 1/(8 n_b)."""
    sizes = np.array([1e-4, 2e-3, 5e-5, 1.1e-4, 3e-4, 1e-3, 4.567e-3])
    _, std = model.mean_std(sizes, 1e5)
    asym = asymptotes.high_rate_std(sizes, l0s=STATIC.l0, delta0=STATIC.delta, q=0.9)
    n_b = (sizes / STATIC.l0) ** 2
    err = np.abs(std / asym - 1)
    assert np.all(err <= 1 / (8 * n_b) + 1e-9)
    # Integer n_b = 25 and 1e4 (D = 5 and 100 l0s): Eq. (8) equals δ/√n_b exactly.
    assert err[0] < 1e-9 and err[1] < 1e-9


@pytest.mark.parametrize("tail", ["power", "weibull"])
@pytest.mark.parametrize("m0", [1e-6, 0.05, 0.3, 0.9, 3.0, 30.0])
@pytest.mark.parametrize("p_gr", [1e-2, 0.1, 0.5])
def test_single_rve_moments_equal_the_closed_form(p_gr, m0, tail):
    """D < l0s: n < 1 and n_b = 1, so P_f = P1 and the panel quadrature of Eqs. (9), (10) must
    give the closed-form grafted moments (checked against quad in test_grafted). For m < 1
    the tail panels span decades in σ unless refined (unrefined panels are 3e-5 off at m = 0.1)."""
    st = StaticRVE(l0=1e-5, m=m0, p_gr=p_gr, mu=1e8, delta=2e7)
    s = RateDependentWeakestLink(static_rve=st, rate_functions=RateFunctions.constant(1e-5),
                                 tail=tail).strength(size=5e-6, rate=1.0)
    assert s.n < 1 and s.n_b == 1.0
    assert s.mean() == pytest.approx(s.rve.mean(), rel=1e-8)
    assert s.std() == pytest.approx(s.rve.std(), rel=1e-8)
