"""Censored specimens (did not break): the survival term of the likelihood and its effect.

A specimen that carried sigma without breaking contributes log(1 - P_f(sigma)) = log S(sigma)
to the log-likelihood instead of log pdf(sigma).
"""

import math

import numpy as np
import pytest
from scipy import stats

from ratescale.stats import calibrate as cal
from ratescale.stats import ml_fit
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.strength_table import StrengthTable
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

STATIC = StaticRVE(l0=140e-6, m=30.0, p_gr=1e-3, mu=130e6, delta=20e6)
MODEL = RateDependentWeakestLink(STATIC, RateFunctions.constant(STATIC.l0))
LOG_X = np.log([STATIC.l0, STATIC.m, STATIC.p_gr, STATIC.mu, STATIC.delta])


def _rows(size, stress, censored):
    stress = np.asarray(stress, float)
    return ml_fit._Rows(np.array([size]), np.zeros(stress.size, int), stress,
                        np.full(stress.size, censored))


def test_gaussian_chain_has_the_closed_form_survival_and_density():
    """P_gr below 1e-12: pure Gaussian RVEs; D = 3 l0 is a chain of n = 9 of them, so
    log S = 9 log(1 - Phi(z)) and log pdf = log 9 + log phi(z) - log delta + 8 log(1 - Phi(z))."""
    x = LOG_X.copy()
    x[2] = math.log(1e-14)
    sigma = np.array([60e6, 100e6, 130e6, 170e6])
    z = (sigma - STATIC.mu) / STATIC.delta
    log_s = stats.norm.logsf(z)
    got_sf = ml_fit.log_likelihood(x, _rows(3 * STATIC.l0, sigma, True), True, None, "ceil")
    got_pdf = ml_fit.log_likelihood(x, _rows(3 * STATIC.l0, sigma, False), True, None, "ceil")
    # Both sides are a few log_ndtr calls: agreement to rounding (1e-12 relative).
    np.testing.assert_allclose(got_sf, 9 * log_s, rtol=1e-12)
    np.testing.assert_allclose(got_pdf, math.log(9) + stats.norm.logpdf(z)
                               - math.log(STATIC.delta) + 8 * log_s, rtol=1e-12)


@pytest.mark.parametrize("size", [0.5 * STATIC.l0, 2 * STATIC.l0, 5 * STATIC.l0])
def test_survival_term_equals_the_model_in_tail_and_core(size):
    """Against the statistics module (grafted tail, its own graft solve): same equations,
    both graft points solved to a 1e-12 relative step, so 1e-10 in the logs."""
    sigma = np.array([30e6, 60e6, 90e6, 120e6, 150e6])       # power-law tail up to the core
    s = MODEL.strength(size, 1.0)
    np.testing.assert_allclose(ml_fit.log_likelihood(LOG_X, _rows(size, sigma, True), True,
                                                     None, "ceil"), s.logsf(sigma), rtol=1e-10)
    np.testing.assert_allclose(ml_fit.log_likelihood(LOG_X, _rows(size, sigma, False), True,
                                                     None, "ceil"), s.logpdf(sigma), rtol=1e-10)


def _censored_sample(seed=0, limit=125e6, per_cell=100):
    """Type-I censoring: a specimen stronger than ``limit`` is recorded at ``limit`` unbroken
    (about 38 % of the sample: most of the small sizes, few of the large)."""
    rng = np.random.default_rng(seed)
    sizes = np.array([50e-6, 100e-6, 200e-6, 400e-6])
    d = np.repeat(sizes, per_cell)
    x = np.concatenate([MODEL.strength(s, 1.0).sample(size=per_cell, rng=rng) for s in sizes])
    return d, np.minimum(x, limit), x > limit


def test_censored_maximum_likelihood_recovers_the_parameters():
    """Monte Carlo (seed 0, 400 specimens, 38 % censored): with the survival term the ML
    estimates of l0s, mu0, delta0 lie within 4 observed-information standard errors of the
    truth (false alarm ~2e-4 for the three); treating the unbroken specimens as broken at the
    limit instead biases mu0 and delta0 low by far more than that (about 13 SE here)."""
    d, x, cens = _censored_sample()
    assert 0.3 < cens.mean() < 0.45
    opts = FitOptions(bootstrap=0, widen=False, prior_m0=STATIC.m, prior_p_gr0=STATIC.p_gr)
    rate = np.ones_like(d)
    fits = {}
    for name, flag in (("censored", cens), ("naive", None)):
        res = cal.fit_table(StrengthTable.from_arrays(d, rate, x, censored=flag), opts)
        p, se = res.ml.params[0], res.ml.log_se[0]
        fits[name] = {k: math.log(getattr(p, k) / getattr(STATIC, k)) / se[k]
                      for k in ("l0", "mu", "delta")}
    assert all(abs(z) < 4 for z in fits["censored"].values()), fits
    assert fits["naive"]["mu"] < -4 and fits["naive"]["delta"] < -4, fits


def test_censoring_is_reported_and_chooses_the_ml_parameters():
    d, x, cens = _censored_sample(per_cell=12)
    res = cal.fit_table(StrengthTable.from_arrays(d, np.ones_like(d), x, censored=cens),
                        FitOptions(bootstrap=0, widen=False, covariance_draws=4))
    doc = res.model_dict()
    assert doc["fit"]["model_parameters_from"] == "ml"            # auto: censored -> ML
    assert doc["static_rve"]["mu"] == pytest.approx(res.ml.params[0].mu)
    assert doc["fit"]["data"]["censored"] == int(cens.sum())
    assert any("did not break" in n for n in doc["fit"]["notes"])
    assert any("censored" in n for n in doc["fit"]["identifiability"])
