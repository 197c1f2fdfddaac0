"""``ratescale fit TABLE.csv`` and ``ratescale predict`` with the fit's intervals, end to end."""

import json

import numpy as np
import pytest

from ratescale.cli.main import main
from ratescale.stats.model_file import load_document, model_from_dict
from ratescale.stats.uncertainty import draws_of, prediction_intervals
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

TRUTH = RateDependentWeakestLink(StaticRVE(l0=80e-6, m=24.0, p_gr=5e-4, mu=130e6, delta=20e6),
                                 RateFunctions(rate=[1.0, 1e4], l0=[80e-6, 150e-6], f=[1, 1.2],
                                               g=[1, 0.5], p=[1, 1.3], q=[1, 0.9]))


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A small lab-style table (units in the header, a series, two unbroken specimens) and the
    model ``ratescale fit`` makes of it."""
    tmp = tmp_path_factory.mktemp("lab")
    rng = np.random.default_rng(4)
    lines = ["# synthetic", "specimen,size [mm],rate [1/s],strength [MPa],censored,series"]
    for rate in (1.0, 1e4):
        for d_mm in (0.05, 0.2):
            for k, x in enumerate(TRUTH.strength(d_mm * 1e-3, rate).sample(size=10, rng=rng)):
                cens = int(rate == 1e4 and k < 2)    # 2 per cell carried 90 % without breaking
                lines.append(f"s{k},{d_mm},{rate:g},{x * (0.9 if cens else 1) / 1e6:.3f},"
                             f"{cens},{'QS' if rate == 1 else 'SHPB'}")
    table = tmp / "lab.csv"
    table.write_text("\n".join(lines) + "\n")
    model = tmp / "model.json"
    assert main(["fit", str(table), "--out", str(model), "--structure", "paper",
                 "--bootstrap", "4", "--no-widen"]) == 0
    return tmp, table, model


def test_fit_writes_the_model_with_its_uncertainty(fitted, capsys):
    tmp, table, model = fitted
    doc = load_document(model)
    fit = doc["fit"]
    assert fit["table"] == str(table.resolve())
    assert fit["data"] == {"specimens": 40, "censored": 4, "sizes_m": [5e-5, 2e-4],
                           "rates_per_s": [1.0, 1e4], "series": {"QS": 20, "SHPB": 20}}
    assert fit["model_parameters_from"] == "ml"
    assert doc["uncertainty"]["count"] == 4 and doc["uncertainty"]["method"] == "bootstrap"
    assert any("specimen not used" in n for n in fit["notes"])
    assert (tmp / "model_fit_report.md").read_text().count("## What the data do not determine")


def test_predict_point_reports_the_intervals_of_the_fit(fitted, capsys):
    _, _, model = fitted
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--size", "10mm", "--rate", "1e4",
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    doc = load_document(model)
    m = model_from_dict(doc)
    iv = prediction_intervals(m, draws_of(doc), 1e-2, 1e4, [1e-6, 1e-3])
    np.testing.assert_allclose(rep["intervals"]["mean_pa"], iv.mean, rtol=1e-12)
    np.testing.assert_allclose(rep["intervals"]["std_pa"], iv.std, rtol=1e-12)
    np.testing.assert_allclose(rep["intervals"]["quantiles"]["1e-06"], iv.quantiles[1e-6],
                               rtol=1e-12)
    # The interval holds the normal one, point * exp(+-t s), so it contains the point.
    for key in ("mean_pa", "std_pa"):
        lo, hi = rep["intervals"][key]
        assert lo <= rep[key] <= hi
    assert "outside the tested sizes" in rep["intervals_note"]
    assert main(["predict", "--model", str(model), "--size", "10mm", "--rate", "1e4"]) == 0
    text = capsys.readouterr().out
    assert "95% confidence, from 4 bootstrap draws" in text
    assert text.count("[") >= 4                    # mean, std and the two quantiles


def test_predict_beyond_the_rates_of_the_data_has_no_interval(fitted, capsys):
    _, _, model = fitted
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--size", "1mm", "--rate", "1e5",
                 "--json"]) == 0
    out = capsys.readouterr()
    rep = json.loads(out.out)
    assert rep["intervals"] is None
    assert "outside the strain rates of the calibration data (1-10000/s)" in rep["intervals_note"]
    assert "no interval outside the strain rates" in out.err


def test_predict_curves_with_bands(fitted, capsys):
    tmp, _, model = fitted
    png = tmp / "curves.png"
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--sizes", "50um:10mm:5", "--rates",
                 "1,1e4", "--plot", str(png), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["intervals"]["draws"] == 4
    for curve in doc["curves"]:
        bands = curve["intervals"]["mean_pa"]
        assert len(bands) == 5 and all(lo <= v <= hi for (lo, hi), v in
                                       zip(bands, curve["mean_pa"]))
        assert set(curve["quantiles"]) == {"1e-06", "0.001"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["predict", "--model", str(model), "--sizes", "50um,1mm", "--rates",
                 "1,1e4"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    # One line per (rate, size), then the note: 1 mm lies beyond the fitted sizes.
    assert len(lines) == 2 + 4 + 1 and "[low, high]" in lines[0]
    assert lines[-1].startswith("note: 1 of 2 sizes lies outside the calibrated sizes")


def test_a_model_without_uncertainty_says_so(capsys):
    assert main(["predict", "--size", "1mm", "--rate", "1", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["intervals"] is None and "no uncertainty record" in rep["intervals_note"]
