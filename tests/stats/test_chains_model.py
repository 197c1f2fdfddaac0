"""The joint "chains" calibration as a model file: ``ratescale fit --structure chains`` writes
a ``structure`` record, :func:`load_model` reads it back into a model that ``predict`` uses
(same mean and std as the fitted model in memory), and what it cannot give is one line."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from ratescale.cli.main import main
from ratescale.errors import ModelFileError
from ratescale.stats import example_model
from ratescale.stats.chains_model import ChainsModel
from ratescale.stats.joint_fit import joint_fit, presets
from ratescale.stats.model_file import load_model, model_from_dict, model_to_dict
from ratescale.stats.strength_csv import read_strength_csv

from model_tables import SIZES_UM, write_model_table


@pytest.fixture(scope="module")
def table_csv(tmp_path_factory):
    """30 strengths per cell drawn from the bundled model."""
    return write_model_table(tmp_path_factory.mktemp("chains") / "lab.csv", 30)


@pytest.fixture(scope="module")
def fitted(table_csv, tmp_path_factory):
    out = tmp_path_factory.mktemp("chains_fit") / "model.json"
    assert main(["fit", str(table_csv), "--structure", "chains", "--out", str(out)]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = joint_fit(read_strength_csv(table_csv), presets()["chains"])
    return out, fit


def _run(args, capsys):
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


def test_fit_save_load_predict_gives_the_in_memory_moments(fitted, capsys):
    path, fit = fitted
    doc = json.loads(path.read_text())
    assert doc["format"] == "ratescale-model/1" and doc["structure"]["name"] == "chains"
    assert "static_rve" not in doc and "rate_functions" not in doc
    assert doc["fit"]["data"]["sizes_m"] == pytest.approx([s * 1e-6 for s in SIZES_UM])
    model = load_model(path)
    assert isinstance(model, ChainsModel)
    for size, rate in ((100e-6, 1.0), (800e-6, 1e4), (3e-3, 1e4)):
        m0, s0 = fit.model.moments([size], rate)
        s = model.strength(size=size, rate=rate)
        assert s.mean() == pytest.approx(float(m0[0]), rel=1e-12)
        assert s.std() == pytest.approx(float(s0[0]), rel=1e-12)
        assert s.ppf(0.01) < s.ppf(0.05) < s.mean()
        rc, out, err = _run(["predict", "--model", path, "--size", f"{size}",
                             "--rate", f"{rate:g}", "--json"], capsys)
        assert rc == 0, err
        rep = json.loads(out)
        assert rep["mean_pa"] == pytest.approx(float(m0[0]), rel=1e-12)
        assert rep["std_pa"] == pytest.approx(float(s0[0]), rel=1e-12)
        assert rep["n"] is None
        iv = rep["intervals"]
        assert iv["method"] == "delta method + out-of-sample model-form error"
        for key, band in (("mean_pa", iv["mean_pa"]), ("std_pa", iv["std_pa"])):
            assert band[0] < rep[key] < band[1]
        for key, band in iv["quantiles"].items():
            assert band[0] < rep["quantiles"][key] < band[1]
    means, stds = model.mean_std(np.array([[100e-6], [800e-6]]), np.array([[1.0, 1e4]]))
    assert means[1, 1] == pytest.approx(float(fit.model.moments([800e-6], 1e4)[0][0]))
    # the document is unchanged by a load and a save
    assert model_to_dict(model_from_dict(doc), fit=doc["fit"],
                         uncertainty=doc["uncertainty"]) == doc


def test_predict_prints_the_point_and_curves(fitted, capsys):
    path, _ = fitted
    rc, out, err = _run(["predict", "--model", path, "--size", "800um", "--rate", "1e4"],
                        capsys)
    assert rc == 0, err
    assert "mean strength" in out and "RVE              none" in out
    assert "outside the calibrated sizes" in out
    rc, out, err = _run(["predict", "--model", path, "--sizes", "50um,800um", "--rates", "1,1e4",
                         "--json"], capsys)
    assert rc == 0, err
    assert len(json.loads(out)["curves"]) == 2


def test_export_fe_tabulates_the_chains_distribution(fitted, capsys, tmp_path):
    """The element table of a chains model is its specimen distribution at the element size:
    each row's cdf is the model's cdf there, the stresses sit at P_f = Phi(z), and each
    block's header row holds the model's mean and std."""
    from scipy import special

    path, _ = fitted
    out = tmp_path / "t.csv"
    rc, text, err = _run(["export-fe", "--model", path, "--element-size", "300um", "--rates",
                          "1,1e4", "--points", "41", "--out", out], capsys)
    assert rc == 0, err
    assert "chains of" in text
    rows = [line.split(",") for line in out.read_text().splitlines()
            if line and not line.startswith("#")][1:]
    table = np.array(rows, float)
    model = load_model(path)
    z = np.linspace(-6, 6, 41)
    for rate in (1.0, 1e4):
        block = table[table[:, 0] == rate]
        assert block.shape == (42, 3) and block[0, 1] == 0 and block[0, 2] == 0
        s = model.strength(size=300e-6, rate=rate)
        # the model's own cdf at the tabulated stresses, to the CSV's rounding: the stress
        # to 9 significant digits (half a unit of the 9th, relative to x, times the
        # elasticity d ln F / d ln s), the cdf to 12
        x, c = block[1:, 1], block[1:, 2]
        rounding = 0.5 * 10.0 ** (np.floor(np.log10(x)) - 8) / x
        elasticity = np.abs(s.cdf(x * (1 + 1e-6)) - s.cdf(x * (1 - 1e-6))) / (2e-6 * c)
        assert np.all(np.abs(c / s.cdf(x) - 1) <= rounding * elasticity * 1.01 + 1e-11)
        # the stresses invert the cdf at Phi(z): to the bisection's 1e-10 relative, which
        # moves P_f by f(x) * 1e-10 x
        assert block[1:, 2] == pytest.approx(special.ndtr(z), rel=1e-5)
        assert np.all(np.diff(block[:, 1]) > 0)
    header = [line for line in out.read_text().splitlines() if line.startswith("# rate ")]
    first = json.loads(header[0][len("# rate "):])
    assert first["mean_pa"] == pytest.approx(model.strength(size=300e-6, rate=1.0).mean(),
                                             rel=1e-12)
    assert {"chain_length_m", "chain_side_m", "chains", "links"} <= set(first)


@pytest.mark.parametrize("edit, expected", [
    (lambda d: d["structure"].update(name="paper"), "structure.name='paper'"),
    (lambda d: d["structure"]["parameters"].pop("ln_mu0"), "missing key structure.parameters"),
    (lambda d: d["structure"]["parameters"].update(ln_mu0="big"), "ln_mu0='big' must be"),
    (lambda d: d["structure"]["settings"].update(colour=1), "structure.settings.colour"),
    (lambda d: d["structure"]["settings"].update(tail="heavy"), "tail='heavy'"),
    (lambda d: d.update(static_rve={}), "has no static_rve section"),
])
def test_bad_structure_records_are_one_line(fitted, edit, expected, capsys, tmp_path):
    path, _ = fitted
    doc = json.loads(path.read_text())
    edit(doc)
    with pytest.raises(ModelFileError) as err:
        model_from_dict(doc, source="m.json")
    assert expected in str(err.value) and "\n" not in str(err.value)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    rc, out, err_text = _run(["predict", "--model", bad, "--size", "1mm", "--rate", "1"],
                             capsys)
    assert rc == 2 and len(err_text.strip().splitlines()) == 1, err_text


def test_fit_structure_bad_requests_are_one_line(table_csv, capsys, tmp_path):
    for args, expected in ((["--structure", "weibull"], "--structure 'weibull'"),
                           (["--structure", "chains", "--parameters", "ml"],
                            "--parameters ml is for --structure paper"),
                           (["--no-ml"], "--no-ml is for --structure paper"),
                           (["--structure", "chains", "--min-realizations", "31"],
                            "too few realizations for a standard error (need >= 31")):
        out = tmp_path / "m.json"
        rc, _, err = _run(["fit", table_csv, *args, "--out", out], capsys)
        assert rc == 2 and expected in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
