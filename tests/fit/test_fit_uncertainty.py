"""Uncertainty of a calibration: prediction intervals, what the data do not determine, widening.
"""

import json

import numpy as np
import pytest
from scipy import stats

from ratescale.errors import ModelFileError
from ratescale.stats import calibrate as cal
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.model_file import load_model, model_from_dict
from ratescale.stats.strength_table import StrengthTable
from ratescale.stats.uncertainty import ParameterDraws, prediction_intervals
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

CENTRE = np.array([[50e-6, 30.0, 1e-3, 130e6, 20e6],        # l0s, m0, P_gr0, mu0, delta0
                   [80e-6, 1.2, 0.5, 1.3, 0.9]])             # l0, f, g, p, q at 1e4/s


def _draws(factors, rates=(1.0, 1e4), data_rates=(1.0, 1e4)) -> ParameterDraws:
    """Draws that scale mu0 and delta0 by the given factors (everything else as CENTRE)."""
    d = np.repeat(CENTRE[None], len(factors), axis=0)
    d[:, 0, 3:] *= np.asarray(factors)[:, None]
    return ParameterDraws(method="bootstrap", confidence=0.95, rates=np.array(rates),
                          centre=CENTRE, draws=d, data_rates=np.array(data_rates),
                          data_sizes=np.array([50e-6, 400e-6]))


def test_intervals_of_a_stress_scale_have_the_closed_form():
    """Scaling mu0 and delta0 by c scales every stress of the model (graft point, quantiles,
    mean, std) by c, so each prediction's log-ratio over the draws is exactly log c_b; the
    interval is point * exp([min(q_a, -t s), max(q_1-a, t s)]) of those log c_b."""
    log_c = np.random.default_rng(3).normal(0.0, 0.05, 12)
    dr = _draws(np.exp(log_c))
    model = dr.model(CENTRE * np.array([[1, 1, 1, 1.1, 1.1], [1, 1, 1, 1, 1]]))  # not the centre
    sizes, rates = np.array([[50e-6], [1e-2]]), np.array([[1.0, 3e3, 1e4]])
    iv = prediction_intervals(model, dr, sizes, rates, [1e-6])
    q = np.quantile(log_c, [0.025, 0.975])
    t_s = stats.t.ppf(0.975, log_c.size - 1) * log_c.std(ddof=1)
    factor = np.exp([min(q[0], -t_s), max(q[1], t_s)])
    mean, std = model.mean_std(sizes, rates)
    # The only error is the floating-point scaling of the stresses (1e-12 relative).
    np.testing.assert_allclose(iv.mean, mean[..., None] * factor, rtol=1e-9)
    np.testing.assert_allclose(iv.std, std[..., None] * factor, rtol=1e-9)
    np.testing.assert_allclose(iv.quantiles[1e-6],
                               model.quantile(sizes, rates, 1e-6)[..., None] * factor, rtol=1e-9)
    assert iv.supported.all() and iv.reason is None and iv.count == 12


def test_no_interval_outside_the_rates_of_the_data():
    dr = _draws([0.98, 1.0, 1.02], rates=(1.0,), data_rates=(1.0, 1.0))
    dr = ParameterDraws(**{**dr.__dict__, "centre": CENTRE[:1], "draws": dr.draws[:, :1]})
    iv = prediction_intervals(dr.model(dr.centre), dr, 1e-3, np.array([1.0, 1e4]), [1e-6])
    assert np.isfinite(iv.mean[0]).all() and np.isnan(iv.mean[1]).all()
    assert list(iv.supported) == [True, False]
    assert "outside the strain rates of the calibration data (1-1/s)" in iv.reason


def test_uncertainty_record_round_trip_and_model_file_compatibility(tmp_path):
    dr = _draws([0.9, 1.0, 1.1])
    back = ParameterDraws.from_dict(json.loads(json.dumps(dr.to_dict())))
    np.testing.assert_array_equal(back.draws, dr.draws)
    np.testing.assert_array_equal(back.centre, dr.centre)
    rec = dr.to_dict()
    assert rec["draws"]["rate_functions"]["f"][0] == [1.0, 1.2]    # f = 1 at the static rate
    # A ratescale-model/1 reader ignores the record (an extra top-level key).
    s, r = CENTRE
    doc = {"format": "ratescale-model/1",
           "static_rve": dict(zip(("l0", "m", "p_gr", "mu", "delta"), s.tolist())),
           "rate_functions": {"rate": [1.0, 1e4], "l0": [s[0], r[0]], "f": [1, r[1]],
                              "g": [1, r[2]], "p": [1, r[3]], "q": [1, r[4]]},
           "uncertainty": rec}
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    assert load_model(path).mean(1e-4, 1e4) == pytest.approx(dr.model(CENTRE).mean(1e-4, 1e4))
    rec["draws"]["static_rve"]["mu"] = [1.0, -2.0, 3.0]
    with pytest.raises(ModelFileError, match="uncertainty.draws.static_rve.mu must hold"):
        ParameterDraws.from_dict(rec, "m.json")


def _quantile_table(static: StaticRVE, sizes, n):
    """n exact quantiles (i - 1/2)/n per size at 1/s: a sample without sampling noise."""
    model = RateDependentWeakestLink(static, RateFunctions.constant(static.l0))
    q = (np.arange(n) + 0.5) / n
    d = np.repeat(sizes, n)
    x = np.concatenate([model.strength(s, 1.0).ppf(q) for s in sizes])
    return StrengthTable.from_arrays(d, np.ones_like(d), x)


@pytest.mark.parametrize("l0s, says", [
    (1e-3, "every specimen is smaller than the RVE: l0s is only known to exceed 200 um"),
    (10e-6, "at or above the RVE size l0s"),
])
def test_what_the_data_do_not_determine_is_stated(l0s, says):
    static = StaticRVE(l0=l0s, m=30.0, p_gr=1e-3, mu=130e6, delta=20e6)
    res = cal.fit_table(_quantile_table(static, [50e-6, 100e-6, 200e-6], 10),
                        FitOptions(maximum_likelihood=False))
    text = "\n".join(res.identifiability)
    assert "one strain rate only (1/s)" in text
    assert says in text
    assert "the smallest cell has 10 specimens (< 30): the tail" in text
    assert "only 10 specimens" in res.rate_fits[0].fixed["m"]
    assert "carries no uncertainty" in text
    md = res.report_markdown()
    assert "## What the data do not determine" in md and "## Data" in md


# A material whose tail (m0 = 18, P_gr0 = 5e-3) is not the prior (30, 1e-3) but lies within
# its plausible range ([15, 60] x [1e-4, 1e-2]); 20 specimens per cell cannot see it.
TAIL = StaticRVE(l0=100e-6, m=18.0, p_gr=5e-3, mu=130e6, delta=20e6)


@pytest.fixture(scope="module")
def tail_fits():
    model = RateDependentWeakestLink(TAIL, RateFunctions.constant(TAIL.l0))
    rng = np.random.default_rng(0)
    sizes = [50e-6, 100e-6, 200e-6, 400e-6]
    d = np.repeat(sizes, 20)
    x = np.concatenate([model.strength(s, 1.0).sample(size=20, rng=rng) for s in sizes])
    table = StrengthTable.from_arrays(d, np.ones_like(d), x)
    out = {}
    for widen in (False, True):
        res = cal.fit_table(table, FitOptions(bootstrap=8, widen=widen),
                            rng=np.random.default_rng(1))
        doc = json.loads(json.dumps(res.model_dict("ml")))
        out[widen] = (res, prediction_intervals(model_from_dict(doc),
                                                ParameterDraws.from_dict(doc["uncertainty"]),
                                                10e-3, 1.0, [1e-6]))
    return model, out


def test_widened_intervals_cover_a_tail_the_data_cannot_see(tail_fits):
    """The design strength of a 10 mm part (P_f = 1e-6) rests on the tail. Held at the prior,
    the bootstrap interval is narrow around the prior's value and misses the truth; drawn over
    the plausible range where the data do not reject it, the interval contains the truth. Both
    are Monte-Carlo statements at seed 0; the miss is a bias of the prior (the held interval is
    [43.2, 46.4] MPa against a truth of 30.6 MPa; widened: [27.1, 74.0] MPa), not chance."""
    model, fits = tail_fits
    truth = model.quantile(10e-3, 1.0, 1e-6)
    held, widened = fits[False][1].quantiles[1e-6], fits[True][1].quantiles[1e-6]
    assert not held[0] <= truth <= held[1]
    assert widened[0] <= truth <= widened[1]
    assert widened[1] - widened[0] > 3 * (held[1] - held[0])
    res = fits[True][0]
    assert set(res.ml.varied) == {"m0@1", "p_gr0@1"}
    np.testing.assert_allclose(res.ml.varied["m0@1"], [15.0, 60.0])
    np.testing.assert_allclose(res.ml.varied["p_gr0@1"], [1e-4, 1e-2])
    assert any("plausible ranges" in n for n in res.identifiability)


def test_widened_draws_stay_where_the_data_do_not_reject_them(tail_fits):
    """Every widened draw's tail lies in its range, and the mean at the tested sizes stays
    within the spread the data allow: 5 standard errors of the cell mean (the data's own
    sampling error; a draw the data reject would sit far outside)."""
    model, fits = tail_fits
    res = fits[True][0]
    d = res.ml.draws[:, 0]                                       # (B, 5) static draws
    assert np.all((d[:, 1] >= 15 * (1 - 1e-12)) & (d[:, 1] <= 60 * (1 + 1e-12)))
    assert np.all((d[:, 2] >= 1e-4 * (1 - 1e-12)) & (d[:, 2] <= 1e-2 * (1 + 1e-12)))
    assert np.unique(d[:, 1]).size == d.shape[0]                 # drawn, not held
    rf = res.rate_fits[0]
    for row in d:
        draw = RateDependentWeakestLink(StaticRVE(*row), RateFunctions.constant(row[0]))
        assert np.all(np.abs(draw.mean(rf.sizes, 1.0) - rf.mean) < 5 * rf.se)


def test_observed_information_draws_widen_too():
    """bootstrap = 0: Gaussian draws of the free parameters around the estimate, with the
    same draws of the fixed ones; the spread of log mu0 is near its observed-information SE
    where the tail is held (30 draws: the sample std is within 40 % of it, 3.4 sigma)."""
    table = _quantile_table(TAIL, [50e-6, 100e-6, 200e-6, 400e-6], 20)
    res = cal.fit_table(table, FitOptions(bootstrap=0, widen=False, covariance_draws=30))
    sd = np.log(res.ml.draws[:, 0, 3]).std(ddof=1)
    assert res.ml.method == "observed information"
    assert abs(sd / res.ml.log_se[0]["mu"] - 1) < 0.4
    np.testing.assert_allclose(res.ml.draws[:, 0, 1], 30.0, rtol=1e-12)   # m0 held (no widen)
