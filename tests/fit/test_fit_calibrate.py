"""Round trips: strengths sampled from a KNOWN model (with the statistics module) are fitted back.

Tolerances come from the sample size: with exact quantiles of 4000 realizations per cell the
cell means are essentially exact and everything the mean curve identifies must come back to
< 1 % (the fitted curves to a small fraction of a standard error); with a Monte-Carlo sample
of 70 per cell, each fitted log-parameter must lie within 4 of its own standard errors of the
truth (a false alarm has probability ~6e-5 per parameter under asymptotic normality).
"""

import json
import math

import numpy as np
import pytest

from ratescale.errors import InputError
from ratescale.stats import calibrate as cal
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.model_file import model_from_dict
from ratescale.stats.parameter_space import L_INF, SLOTS
from ratescale.stats.strength_table import StrengthTable
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

SIZES = np.array([50e-6, 100e-6, 200e-6, 400e-6, 800e-6])
STATIC = StaticRVE(l0=50e-6, m=30.0, p_gr=5e-4, mu=130e6, delta=26e6)
RATES = RateFunctions(rate=[1.0, 1e4, 1e5], l0=[50e-6, 100e-6, 1e3], f=[1, 1.2, 1.33],
                      g=[1, 0.5, 0.2], p=[1, 1.3, 2.0], q=[1, 0.92, 0.846])
TRUTH = RateDependentWeakestLink(STATIC, RATES)
#: The tail priors equal the truth, so parameters fixed at them are right (see module doc).
OPTS = dict(prior_m0=30.0, prior_p_gr0=5e-4)


def _table(rows):
    a = np.vstack(rows)
    return StrengthTable.from_arrays(a[:, 0], a[:, 1], a[:, 2])


def stratified_table(n: int, rates=RATES.rate, sizes=SIZES) -> StrengthTable:
    """n exact quantiles (i - 1/2)/n per cell: a sample without sampling noise."""
    q = (np.arange(n) + 0.5) / n
    return _table([np.c_[np.full(n, d), np.full(n, r), TRUTH.strength(d, r).ppf(q)]
                   for r in rates for d in sizes])


def sampled_table(n: int, rng: np.random.Generator, rates=RATES.rate) -> StrengthTable:
    return _table([np.c_[np.full(n, d), np.full(n, r),
                         TRUTH.strength(d, r).sample(size=n, rng=rng)]
                   for r in rates for d in SIZES])


@pytest.fixture(scope="module")
def exact_fit():
    return cal.fit_table(stratified_table(4000),
                         FitOptions(maximum_likelihood=False, **OPTS))


@pytest.fixture(scope="module")
def mc_fit():
    table = sampled_table(70, np.random.default_rng(20261212), rates=[1.0, 1e5])
    # widen=False: the bootstrap holds the fixed parameters, so that its spread is the
    # sampling error of the fitted ones that the tests below compare the truth with
    # (tests/fit/test_fit_uncertainty.py checks the widened draws).
    return cal.fit_table(table, FitOptions(bootstrap=16, widen=False, **OPTS),
                         rng=np.random.default_rng(5))


def test_exact_data_recovers_identifiable_parameters(exact_fit):
    static, mid, high = exact_fit.rate_fits
    assert static.params.l0 == pytest.approx(STATIC.l0, rel=1e-2)
    assert static.params.mu == pytest.approx(STATIC.mu, rel=1e-2)
    assert static.params.delta == pytest.approx(STATIC.delta, rel=1e-2)
    assert mid.params.l0 == pytest.approx(100e-6, rel=1e-2)
    assert mid.params.mu == pytest.approx(1.3 * STATIC.mu, rel=1e-3)
    assert mid.params.delta == pytest.approx(0.92 * STATIC.delta, rel=1e-2)
    assert high.params.mu == pytest.approx(2.0 * STATIC.mu, rel=1e-4)
    # Every specimen is smaller than the RVE at 1e5/s: l0 set very large, as in the paper.
    assert high.params.l0 >= 0.999 * L_INF and "l0" in high.fixed
    # ... and then the mean cannot see q: it is held, not fitted.
    assert "delta" in high.fixed


def test_exact_data_mean_curves_and_predicted_std(exact_fit):
    for rf in exact_fit.rate_fits:
        true_mean, true_std = TRUTH.mean_std(rf.sizes, rf.rate)
        assert np.all(np.abs(rf.model_mean - true_mean) < 0.1 * rf.se)
        if rf.rate < 1e5:   # q is identified below 1e5/s only
            np.testing.assert_allclose(rf.model_std, true_std, rtol=3e-3)
    # at 1e5/s q is held at its 1e4/s value, so the predicted std is off by exactly 0.92/0.846
    high = exact_fit.rate_fits[2]
    np.testing.assert_allclose(high.model_std / TRUTH.std(SIZES, 1e5), 0.92 / 0.846, rtol=1e-3)


def test_model_file_loads_and_reproduces_the_fit(exact_fit):
    doc = json.loads(json.dumps(exact_fit.model_dict()))
    model = model_from_dict(doc)
    for rf in exact_fit.rate_fits:
        np.testing.assert_allclose(model.mean(rf.sizes, rf.rate), rf.model_mean, rtol=1e-5)
        np.testing.assert_allclose(model.std(rf.sizes, rf.rate), rf.model_std, rtol=1e-4)
    fixed = doc["fit"]["rates"][2]["parameters"]["l0"]
    assert fixed["status"] == "fixed" and "smaller than the RVE" in fixed["reason"]


def test_monte_carlo_parameters_within_four_standard_errors(mc_fit):
    truth = [(STATIC.l0, STATIC.m, STATIC.p_gr, STATIC.mu, STATIC.delta),
             (1e3, STATIC.m * 1.33, STATIC.p_gr * 0.2, STATIC.mu * 2.0, STATIC.delta * 0.846)]
    checked = 0
    for rf, true in zip(mc_fit.rate_fits, truth):
        for slot, t in zip(SLOTS, true):
            if slot in rf.fixed:
                continue
            if rf.rate > 1 and slot == "delta":
                # With l0 -> inf the mean sees q only through the tail of the sub-RVE sizes, a
                # second-order effect: the linearised SE is no confidence measure there (see
                # docs/decisions/calibration.md). The ML test below checks q.
                continue
            est = getattr(rf.params, slot)
            assert abs(math.log(est / t)) < 4 * rf.log_se[slot], (rf.rate, slot, est, t)
            checked += 1
    assert checked >= 4          # at least l0s, mu0, delta0 and the high-rate mu


def test_maximum_likelihood_identifies_high_rate_spread(mc_fit):
    """ML estimates within 4 bootstrap standard deviations of the truth.

    The bootstrap sd (16 resamples; its own relative error is ~18 %, hence 4 and not 3) is
    used rather than the observed information: the model has a kink where D = l0 (Eq. 1's
    Macaulay bracket), next to the smallest size here, and the finite-difference Hessian
    underestimates the spread there (see docs/decisions/calibration.md).
    """
    ml = mc_fit.ml
    high, st = ml.params[1], ml.params[0]
    assert np.isfinite(ml.log_se[1]["delta"]) and ml.log_se[1]["delta"] < 0.2
    # The mean curve cannot see q at 1e5/s; the likelihood of all realizations can.
    # delta at 1e5/s is delta0 * q; sd(log delta) <= sd(log q) + sd(log delta0).
    assert abs(math.log(high.delta / (0.846 * STATIC.delta))) \
        < 4 * (ml.log_sd["q@100000"] + ml.log_sd["delta0@1"])
    assert abs(math.log(high.mu / (2.0 * STATIC.mu))) < 4 * ml.log_sd["p@100000"]
    for name, slot, t in (("mu0", "mu", STATIC.mu), ("delta0", "delta", STATIC.delta),
                          ("l0s", "l0", STATIC.l0)):
        assert abs(math.log(getattr(st, slot) / t)) < 4 * ml.log_sd[f"{name}@1"], name
    lo, hi = ml.interval["p@100000"]
    assert lo <= high.mu / st.mu <= hi


def test_report_text_and_dict_are_consistent(mc_fit):
    rep = mc_fit.report_dict()
    assert [r["rate_per_s"] for r in rep["rates"]] == [1.0, 1e5]
    text = mc_fit.report_markdown()
    assert "| 100000 | l0 | very large |" in text
    assert "Maximum likelihood" in text
    json.dumps(rep)      # JSON-able, no numpy scalars or NaN surprises
    for row in rep["rates"]:
        for pt in row["points"]:
            assert pt["std_relative_error"] == pytest.approx(
                (pt["predicted_std_pa"] - pt["std_pa"]) / pt["std_pa"])


def test_model_from_ml_parameters(mc_fit):
    doc = mc_fit.model_dict("ml")
    assert doc["fit"]["model_parameters_from"] == "ml"
    model = model_from_dict(json.loads(json.dumps(doc)))
    for rf, agree in zip(mc_fit.rate_fits, doc["fit"]["maximum_likelihood"]["agreement"]):
        np.testing.assert_allclose(model.std(rf.sizes, rf.rate), agree["predicted_std_pa"],
                                   rtol=1e-4)
    assert doc["static_rve"]["mu"] == pytest.approx(mc_fit.ml.params[0].mu)


def test_model_from_ml_needs_the_ml_fit(exact_fit):
    with pytest.raises(InputError, match="maximum-likelihood"):
        exact_fit.model_dict("ml")
    with pytest.raises(InputError, match="allowed"):
        exact_fit.model_dict("median")


# ---------------------------------------------------------------------------- bad input
def test_empty_table_says_what_to_do():
    with pytest.raises(InputError, match="empty.*campaign run"):
        cal.fit_table(StrengthTable.from_arrays([], [], []))


def test_one_size_only():
    t = StrengthTable.from_arrays(np.full(10, 1e-4), np.ones(10), np.linspace(1e8, 2e8, 10))
    with pytest.raises(InputError, match="only one specimen size.*at least 2 sizes"):
        cal.fit_table(t)


def test_rate_with_too_few_realizations_names_it_and_the_way_out():
    t = stratified_table(20, rates=[1.0, 1e5], sizes=SIZES[:3])
    keep = ~((t.rate_per_s == 1e5) & (t.size_m == SIZES[1]))
    keep[np.flatnonzero((t.rate_per_s == 1e5) & (t.size_m == SIZES[1]))[:2]] = True
    short = StrengthTable(t.size_m[keep], t.rate_per_s[keep], t.strength_pa[keep])
    with pytest.raises(InputError) as err:
        cal.fit_table(short, FitOptions(maximum_likelihood=False))
    msg = str(err.value)
    assert "100000/s at 100 um has 2" in msg and "--skip-incomplete" in msg
    res = cal.fit_table(short, FitOptions(maximum_likelihood=False, skip_incomplete=True))
    assert list(res.rates) == [1.0, 1e5]
    assert list(res.rate_fits[1].sizes) == [SIZES[0], SIZES[2]]
    assert any("dropped" in n for n in res.notes)


def test_no_rate_with_two_complete_sizes():
    t = StrengthTable.from_arrays(np.repeat([1e-4, 2e-4], 3), np.ones(6),
                                      np.linspace(1e8, 2e8, 6))
    with pytest.raises(InputError, match="no rate has two complete sizes"):
        cal.fit_table(t)


@pytest.mark.parametrize("bad", [[-1.0, 1.0], [np.nan, 1.0]])
def test_non_positive_values_rejected(bad):
    with pytest.raises(InputError, match="non-positive or non-finite"):
        StrengthTable.from_arrays([1e-4, 2e-4], [1.0, 1.0], np.array(bad) * 1e8)


def test_options_validated():
    with pytest.raises(InputError, match="bundle_count"):
        FitOptions(bundle_count="floor")
    with pytest.raises(InputError, match="min_realizations"):
        FitOptions(min_realizations=1)
