"""The calibration's vectorised kernel (stats/likelihood.py) against the reference model and
against closed forms."""

import numpy as np
import pytest
from scipy import integrate

from ratescale.stats import likelihood as lk
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

SIZES = np.array([50e-6, 100e-6, 200e-6, 400e-6, 800e-6])


def _reference(static: lk.RateParameters, at_rate: lk.RateParameters):
    """The statistics module's model with a one-rate table equal to ``at_rate``."""
    rf = RateFunctions(rate=[1.0], l0=[at_rate.l0], f=[at_rate.m / static.m],
                       g=[at_rate.p_gr / static.p_gr], p=[at_rate.mu / static.mu],
                       q=[at_rate.delta / static.delta])
    return RateDependentWeakestLink(StaticRVE(static.l0, static.m, static.p_gr, static.mu,
                                              static.delta), rf)


@pytest.mark.parametrize("at_rate", [
    lk.RateParameters(50e-6, 30.0, 5e-4, 130e6, 26e6),       # static: weakest link only
    lk.RateParameters(120e-6, 36.0, 3e-4, 170e6, 24e6),      # bundle inside the RVE
    lk.RateParameters(1e3, 40.0, 1e-4, 260e6, 22e6),         # every specimen below the RVE
])
def test_moments_match_reference_model(at_rate):
    static = lk.RateParameters(50e-6, 30.0, 5e-4, 130e6, 26e6)
    mean, std = lk.moments(SIZES, at_rate, static.l0)
    ref_mean, ref_std = _reference(static, at_rate).mean_std(SIZES, 1.0)
    np.testing.assert_allclose(mean, ref_mean, rtol=2e-6)
    np.testing.assert_allclose(std, ref_std, rtol=2e-5)


def test_specimen_parameters_match_reference():
    static = lk.RateParameters(50e-6, 30.0, 5e-4, 130e6, 26e6)
    at_rate = lk.RateParameters(120e-6, 36.0, 3e-4, 170e6, 24e6)
    sp = lk.specimen_parameters(SIZES, at_rate, static.l0)
    ref = _reference(static, at_rate).rve_parameters(SIZES, 1.0)
    for name in ("n", "n_b", "m", "log_p_gr", "mu", "delta"):
        np.testing.assert_allclose(getattr(sp, name), getattr(ref, name), rtol=1e-12)


def test_graft_point_reproduces_spec_table():
    # spec §1 table, power-law tail: sigma_gr 0.426261, r_f 1.001764
    sigma_gr, log_rf, gaussian = lk.graft_point(30.0, np.log(5e-4), 0.998862, 0.201666)
    assert not gaussian
    assert sigma_gr == pytest.approx(0.426261, abs=2e-6)
    assert np.exp(log_rf) == pytest.approx(1.001764, abs=2e-6)


def test_pdf_integrates_to_one_and_is_derivative_of_cdf():
    sp = lk.specimen_parameters([400e-6], lk.RateParameters(50e-6, 30.0, 5e-4, 130e6, 26e6),
                                50e-6)
    lo, hi = lk.ppf_from_log_sf(np.log1p(-1e-14), sp)[0], lk.ppf_from_log_sf(-60.0, sp)[0]
    total = integrate.quad(lambda s: np.exp(lk.log_pdf(s, sp))[0], lo, hi,
                           points=[sp.sigma_gr[0]], limit=200)[0]
    assert total == pytest.approx(1.0, abs=1e-9)
    s = np.linspace(lo, hi, 41)[1:-1]
    h = 1e-6 * s
    cdf = lambda x: -np.expm1(lk.log_sf(x, sp))  # noqa: E731
    numeric = (cdf(s + h) - cdf(s - h)) / (2 * h)
    np.testing.assert_allclose(np.exp(lk.log_pdf(s, sp)), numeric, rtol=1e-5, atol=1e-16)


def test_ppf_inverts_log_sf_in_both_tails():
    sp = lk.specimen_parameters(SIZES, lk.RateParameters(50e-6, 30.0, 5e-4, 130e6, 26e6), 50e-6)
    for ell in (np.log1p(-1e-12), np.log1p(-1e-4), np.log(0.5), np.log(1e-9)):
        s = lk.ppf_from_log_sf(ell, sp)
        np.testing.assert_allclose(lk.log_sf(s, sp), ell, rtol=1e-8)


def test_high_rate_gaussian_bundle_has_eq8_std():
    # Every specimen below the RVE with a negligible tail: the bundle of Eq. (4) is Gaussian
    # with std delta*sqrt(N_f - 1 + frac^2)/n_b and mean mu exactly.
    at_rate = lk.RateParameters(1e3, 40.0, 1e-9, 260e6, 22e6)
    mean, std = lk.moments(SIZES, at_rate, 50e-6)
    n_b = (SIZES / 50e-6) ** 2
    n_f = np.ceil(n_b - 1e-9)
    expected = 22e6 * np.sqrt(n_f - 1 + (n_b + 1 - n_f) ** 2) / n_b
    np.testing.assert_allclose(mean, 260e6, rtol=1e-9)
    np.testing.assert_allclose(std, expected, rtol=1e-6)


def test_sampling_matches_moments_within_monte_carlo_error():
    rng = np.random.default_rng(11)
    at_rate = lk.RateParameters(120e-6, 36.0, 3e-4, 170e6, 24e6)
    x = lk.sample(SIZES, at_rate, 50e-6, 20000, rng)
    mean, std = lk.moments(SIZES, at_rate, 50e-6)
    # 4 standard errors: a false alarm has probability below 1e-4 per size.
    assert np.all(np.abs(x.mean(axis=1) - mean) < 4 * std / np.sqrt(x.shape[1]))
    se_std = std / np.sqrt(2 * (x.shape[1] - 1))
    assert np.all(np.abs(x.std(axis=1, ddof=1) - std) < 5 * se_std)
