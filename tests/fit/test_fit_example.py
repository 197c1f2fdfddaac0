"""The example of ``examples/measured_strengths``: a SYNTHETIC strength table sampled from a
known model is fitted back and extrapolated to a 10 mm part at 1e4/s.

Tolerances come from the sample size, 30 specimens per cell, through normal-theory sampling
errors: a cell's mean is known to sigma/sqrt(n), its std to a relative 1/sqrt(2(n - 1)).
The 50 um specimens are smaller than the static RVE (80 um) at every rate, so their strength
is that of one fibre: that cell alone pins mu and delta of the fibre at each rate to those
errors, and the fit (which uses every cell) must land within 4 of them (a false alarm has
probability ~6e-5 per quantity). The fitted mean and std at every cell must lie within 4
sampling errors of the true ones; the truth of the extrapolation inside the 99 % intervals
(a miss has probability ~1 % per quantity, fewer since they share their draws). The
observed information is not used for tolerances: near D = l0 the likelihood has kinks and its
curvature understates the spread 2-3x (docs/decisions/calibration.md).
"""

import importlib.util
import json
import math
import pathlib

import numpy as np
import pytest

from ratescale.stats import calibrate as cal
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.model_file import model_from_dict
from ratescale.stats.parameter_space import RATE_NAMES, SLOTS, STATIC_NAMES
from ratescale.stats.strength_csv import read_strength_csv
from ratescale.stats.uncertainty import ParameterDraws, prediction_intervals

EXAMPLE = pathlib.Path(__file__).resolve().parents[2] / "examples" / "measured_strengths"
_spec = importlib.util.spec_from_file_location("make_table", EXAMPLE / "make_table.py")
make_table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_table)
TRUTH = make_table.TRUTH
PART, RATE = 10e-3, 1e4


def test_the_table_is_what_the_script_writes(tmp_path):
    written = make_table.main(tmp_path / "t.csv").read_text()
    assert (EXAMPLE / "synthetic_strengths.csv").read_text() == written
    assert written.startswith("# SYNTHETIC DATA, not measurements")


def _truth_params(rate):
    """Fibre parameters (l0, m, P_gr, mu, delta) of TRUTH at a table rate."""
    s, rf = TRUTH.static_rve, TRUTH.rate_functions.at(rate)
    return (float(rf["l0"]), s.m * float(rf["f"]), s.p_gr * float(rf["g"]),
            s.mu * float(rf["p"]), s.delta * float(rf["q"]))


def _intervals(res):
    doc = json.loads(json.dumps(res.model_dict()))
    model = model_from_dict(doc)
    return model, prediction_intervals(model, ParameterDraws.from_dict(doc["uncertainty"]),
                                       PART, RATE, [1e-6])


@pytest.fixture(scope="module")
def quick_fit():
    """Observed-information uncertainty, fixed parameters held: the fast variant."""
    return cal.fit_table(read_strength_csv(EXAMPLE / "synthetic_strengths.csv"),
                         FitOptions(bootstrap=0, widen=False, confidence=0.99))


def test_fibre_parameters_within_four_sampling_errors_of_one_cell(quick_fit):
    ml = quick_fit.ml
    n = 30
    for i, rate in enumerate(ml.rates):
        _, _, _, mu, delta = _truth_params(rate)
        est = ml.params[i]
        assert abs(est.mu - mu) < 4 * delta / math.sqrt(n), rate
        assert abs(math.log(est.delta / delta)) < 4 / math.sqrt(2 * (n - 1)), rate


def test_fitted_cells_within_four_sampling_errors(quick_fit):
    model = model_from_dict(quick_fit.model_dict())
    for rf in quick_fit.rate_fits:
        true_mean, true_std = TRUTH.mean_std(rf.sizes, rf.rate)
        mean, std = model.mean_std(rf.sizes, rf.rate)
        assert np.all(np.abs(mean - true_mean) < 4 * true_std / np.sqrt(rf.count)), rf.rate
        assert np.all(np.abs(np.log(std / true_std)) < 4 / np.sqrt(2 * (rf.count - 1))), rf.rate


def test_censored_specimens_enter_the_fit(quick_fit):
    assert quick_fit.data["censored"] == 6 and quick_fit.data["specimens"] == 360
    assert quick_fit.parameter_source() == "ml"


def test_extrapolation_to_a_large_part_contains_the_truth(quick_fit):
    """At 1e4/s a 10 mm part is a chain of ~4400 RVEs of 4 fibres whose tail (P_gr^4 below
    1e-12) drops out, so holding the tail does not bias it and the quick fit's interval must
    already cover the truth."""
    model, iv = _intervals(quick_fit)
    mean, std = TRUTH.mean_std(PART, RATE)
    assert iv.mean[0] <= mean <= iv.mean[1]
    assert iv.std[0] <= std <= iv.std[1]
    q = TRUTH.quantile(PART, RATE, 1e-6)
    assert iv.quantiles[1e-6][0] <= q <= iv.quantiles[1e-6][1]


@pytest.mark.slow
def test_default_fit_contains_the_truth_at_both_ends_of_the_rates():
    """The documented fit (20 bootstrap resamples, fixed parameters widened), at 99 %: the
    10 mm part at 1e4/s and at 1/s, where the design strength rests on the unseen tail; and
    every fitted parameter within 4 bootstrap standard deviations of the truth (20 resamples:
    the SD's own relative error is ~16 %, hence 4)."""
    res = cal.fit_table(read_strength_csv(EXAMPLE / "synthetic_strengths.csv"),
                        FitOptions(confidence=0.99), rng=np.random.default_rng(0))
    doc = json.loads(json.dumps(res.model_dict()))
    model, draws = model_from_dict(doc), ParameterDraws.from_dict(doc["uncertainty"])
    for rate in (1.0, RATE):
        iv = prediction_intervals(model, draws, PART, rate, [1e-6])
        mean, std = TRUTH.mean_std(PART, rate)
        assert iv.mean[0] <= mean <= iv.mean[1], rate
        assert iv.std[0] <= std <= iv.std[1], rate
        q = TRUTH.quantile(PART, rate, 1e-6)
        assert iv.quantiles[1e-6][0] <= q <= iv.quantiles[1e-6][1], rate
    ml = res.ml
    static = _truth_params(1.0)
    for i, rate in enumerate(ml.rates):
        true = _truth_params(rate)
        names = STATIC_NAMES if i == 0 else RATE_NAMES
        for k, slot in enumerate(SLOTS):
            if not ml.free[i][k]:
                continue
            est, t = getattr(ml.params[i], slot), true[k]
            if i and k:        # model-file quantities above the static rate are ratios
                est, t = est / getattr(ml.params[0], slot), t / static[k]
            assert abs(math.log(est / t)) < 4 * ml.log_sd[f"{names[k]}@{rate:g}"], (rate, slot)
