"""The prediction intervals of the joint ("chains") calibration, as its model file keeps them
(:class:`ratescale.stats.uncertainty.JointUncertainty`): the quantile's delta method against
the quantiles of the perturbed models, the model-form part zero inside the calibrated sizes
and growing as the square of the distance beyond them, the sampling part of a cell exactly
its variance, the record read back to the same intervals, and ``predict`` on the file giving
what the held-out check judges."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from scipy import stats

from ratescale.cli.main import main
from ratescale.errors import ModelFileError
from ratescale.stats.joint_fit import calibrate_joint, held_out_joint
from ratescale.stats.joint_model import JointModel
from ratescale.stats.strength_csv import read_strength_csv
from ratescale.stats.uncertainty import JointUncertainty

from model_tables import write_model_table

Z = stats.norm.ppf(0.975)


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return read_strength_csv(write_model_table(tmp_path_factory.mktemp("iv") / "lab.csv", 30))


@pytest.fixture(scope="module")
def result(table):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate_joint(table)


def _half(band, centre):
    return math.log(band[1] / centre)


def test_parameter_part_is_the_variance_over_parameter_draws(result):
    """The delta method's variance of ln mean, ln std and ln q against the Monte Carlo
    variance over 400 parameter vectors drawn from N(x, C) with C the fit's covariance scaled
    to 1e-4 (where the model is linear in the parameters): a sample variance of 400 normal
    values has a relative sd of sqrt(2/399) = 7 %, so they agree within 25 % (3.5 sd)."""
    unc = result.uncertainty
    joint = result.fit.model
    small = JointUncertainty(unc.names, 1e-4 * unc.covariance, 0.95, unc.data_sizes,
                             unc.data_rates)
    rng = np.random.default_rng(7)
    draws = rng.multivariate_normal(joint.x, small.covariance, size=400, method="eigh")
    for size, rate, pf in ((100e-6, 1.0, 1e-6), (400e-6, 1e4, 1e-6), (200e-6, 1e4, 0.05)):
        c = small.cells(joint, [size], rate, [pf])
        b = c.budgets[0]
        values = []
        for x in draws:
            cd = JointModel(joint.structure, x, joint.x_ref).cell([size], rate)
            m, s = cd.moments()
            values.append((math.log(m[0]), math.log(s[0]), math.log(cd.quantile(0, pf))))
        mc = np.var(np.array(values), axis=0, ddof=1)
        delta = [b["param"][0], b["param"][1], b["quantiles"][f"{pf:g}"]["param"]]
        for got, want in zip(delta, mc):
            assert got == pytest.approx(want, rel=0.25), (size, rate, pf)


def test_model_form_part_is_zero_inside_and_grows_as_the_distance_squared(result):
    unc = result.uncertainty
    assert unc.model_form is not None
    d_max = unc.data_sizes[1]
    c = unc.cells(result.fit.model, [0.5 * d_max, d_max, 2 * d_max, 4 * d_max], 1e4, [1e-3])
    mf = [b["model_form"] for b in c.budgets]
    assert mf[0] == [0.0, 0.0] and mf[1] == [0.0, 0.0]
    vm, vs = unc.model_form.at(1e4, unc.model_form.distance)
    assert mf[2][0] == pytest.approx(vm / unc.model_form.distance ** 2, rel=1e-12)
    assert mf[3][0] == pytest.approx(4 * mf[2][0], rel=1e-12)
    assert mf[3][1] == pytest.approx(4 * mf[2][1], rel=1e-12)
    # the quantile's part: the mean's and the std's standard deviations added
    m, s, q = c.mean[3], c.std[3], c.quantiles[1e-3][3]
    want = (m / q * math.sqrt(mf[3][0]) + abs(q - m) / q * math.sqrt(mf[3][1])) ** 2
    assert c.budgets[3]["quantiles"]["0.001"]["model_form"] == pytest.approx(want, rel=1e-12)


def test_a_cells_interval_adds_exactly_its_sampling_variance(result):
    unc, joint = result.uncertainty, result.fit.model
    n = 30
    a = unc.cells(joint, [800e-6], 1e4, [0.05])
    b = unc.cells(joint, [800e-6], 1e4, [0.05], counts=[n])
    m, s = a.mean[0], a.std[0]
    for band_a, band_b, centre, var in (
            (a.mean_interval[0], b.mean_interval[0], m, (s / m) ** 2 / n),
            (a.std_interval[0], b.std_interval[0], s, 1.0 / (2 * (n - 1)))):
        assert _half(band_b, centre) ** 2 == pytest.approx(
            _half(band_a, centre) ** 2 + Z * Z * var, rel=1e-10)


def test_the_record_reads_back_to_the_same_intervals(result):
    unc = result.uncertainty
    back = JointUncertainty.from_dict(json.loads(json.dumps(unc.to_dict())))
    a = unc.intervals(result.fit.model, np.array([[100e-6], [1e-3]]), np.array([[1.0, 1e4, 1e5]]),
                      [1e-6])
    b = back.intervals(result.fit.model, np.array([[100e-6], [1e-3]]),
                       np.array([[1.0, 1e4, 1e5]]), [1e-6])
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.quantiles[1e-6], b.quantiles[1e-6])
    # no interval beyond the calibrated rates (1 and 1e4 /s here)
    assert np.isnan(a.mean[:, 2]).all() and np.isfinite(a.mean[:, :2]).all()
    assert "outside the strain rates" in a.reason


@pytest.mark.parametrize("edit, expected", [
    (lambda u: u.update(covariance=[[1.0]]), "uncertainty.covariance must hold"),
    (lambda u: u.update(method="bootstrap"), "uncertainty.method='bootstrap'"),
    (lambda u: u.update(colour=1), "unknown key uncertainty.colour"),
    (lambda u: u.update(confidence=1.5), "uncertainty.confidence=1.5"),
    (lambda u: u["model_form"].update(mean_variance=[-1.0, 0.0]),
     "model_form.mean_variance must hold finite non-negative"),
])
def test_a_malformed_record_is_one_line(result, edit, expected, tmp_path, capsys):
    doc = json.loads(json.dumps(result.model_dict()))
    edit(doc["uncertainty"])
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    rc = main(["predict", "--model", str(path), "--size", "1mm", "--rate", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and expected in err, err
    with pytest.raises(ModelFileError):
        JointUncertainty.from_dict(doc["uncertainty"])


def test_predict_on_the_file_gives_what_the_held_out_check_judges(table, tmp_path, capsys):
    """``fit`` on the training sizes, ``predict --json`` at the held-out size from the file:
    the held-out check's interval is that one with the cell's sampling variance added."""
    csv = tmp_path / "train.csv"
    rows = ["size_m,rate_per_s,strength_Pa"]
    keep = np.asarray(table.size_m) <= 200e-6 * (1 + 1e-9)
    rows += [f"{float(d)!r},{float(r)!r},{float(s)!r}" for d, r, s in zip(np.asarray(table.size_m)[keep],
                                                   np.asarray(table.rate_per_s)[keep],
                                                   np.asarray(table.strength_pa)[keep])]
    csv.write_text("\n".join(rows) + "\n")
    model = tmp_path / "m.json"
    assert main(["fit", str(csv), "--out", str(model)]) == 0
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check, _ = held_out_joint(table, [50e-6, 100e-6, 200e-6], [400e-6])
    for c in check.cells:
        assert main(["predict", "--model", str(model), "--size", "400um", "--rate",
                     f"{c.rate_per_s:g}", "--json"]) == 0
        rep = json.loads(capsys.readouterr().out)
        assert rep["mean_pa"] == pytest.approx(c.predicted_mean_pa, rel=1e-9)
        m, s, n = rep["mean_pa"], rep["std_pa"], c.count
        for printed, judged, centre, var in (
                (rep["intervals"]["mean_pa"], c.mean_interval_pa, m, (s / m) ** 2 / n),
                (rep["intervals"]["std_pa"], c.std_interval_pa, s, 1 / (2 * (n - 1)))):
            assert _half(judged, centre) ** 2 == pytest.approx(
                _half(printed, centre) ** 2 + Z * Z * var, rel=1e-6)
