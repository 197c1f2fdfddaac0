"""From a fit to its model and model file: one layout (``model_to_dict``), one writer
(``save_model``), ``ratescale fit`` included; a fit record that is finite where the data do not
scatter."""

import json

import numpy as np
import pytest

from ratescale.cli.fit import run_fit
from ratescale.stats import calibrate as cal
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.fitted_model import fit_records, model_document, model_from_fit
from ratescale.stats.model_file import load_document, model_from_dict, model_to_dict
from ratescale.stats.strength_table import StrengthTable
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

TRUTH = RateDependentWeakestLink(StaticRVE(l0=80e-6, m=24.0, p_gr=5e-4, mu=130e6, delta=20e6),
                                 RateFunctions(rate=[1.0, 1e4], l0=[80e-6, 150e-6], f=[1, 1.2],
                                               g=[1, 0.5], p=[1, 1.3], q=[1, 0.9]))
SIZES = (50e-6, 100e-6, 200e-6)


def _rows(n: int, rng) -> np.ndarray:
    return np.vstack([np.c_[np.full(n, d), np.full(n, r),
                            TRUTH.strength(d, r).sample(size=n, rng=rng)]
                      for r in TRUTH.rate_functions.rate for d in SIZES])


@pytest.fixture(scope="module")
def fit():
    a = _rows(12, np.random.default_rng(3))
    return cal.fit_table(StrengthTable.from_arrays(a[:, 0], a[:, 1], a[:, 2]),
                         FitOptions(bootstrap=3), rng=np.random.default_rng(0))


@pytest.mark.parametrize("source", ["mean", "ml"])
def test_the_model_of_a_fit_is_the_model_of_its_document(fit, source):
    doc = fit.model_dict(source)
    assert doc == model_document(fit, source)
    model = model_from_fit(fit, source)
    assert model_to_dict(model_from_dict(doc)) == model_to_dict(model)
    ps = fit.parameter_sets(source)
    assert model.static_rve.mu == ps[0].mu and model.rate_functions.p[1] == ps[1].mu / ps[0].mu
    assert list(doc) == ["format", "static_rve", "rate_functions", "options", "fit",
                         "uncertainty"]
    assert doc["fit"]["model_parameters_from"] == source


def test_fit_records_carry_the_provenance_and_no_uncertainty_without_ml(fit):
    records = fit_records(fit, "auto", table="/data/lab.csv")
    assert records["fit"]["table"] == "/data/lab.csv"
    assert records["uncertainty"]["count"] == 3
    mean_only = cal.fit_table(StrengthTable.from_arrays(*_rows(8, np.random.default_rng(1)).T),
                              FitOptions(maximum_likelihood=False))
    assert fit_records(mean_only)["uncertainty"] is None
    assert "uncertainty" not in mean_only.model_dict()


def test_run_fit_writes_what_model_document_gives(tmp_path):
    a = _rows(10, np.random.default_rng(2))
    table = tmp_path / "lab.csv"
    table.write_text("size_m,rate_per_s,strength_pa\n"
                     + "\n".join(f"{d!r},{r!r},{s!r}" for d, r, s in a.tolist()) + "\n")
    result, out, md, js = run_fit(str(table), str(tmp_path / "m.json"), bootstrap=2)
    written = out.read_text()
    expected = model_document(result, "auto", table=str(table.resolve()))
    assert written == json.dumps(expected, indent=2) + "\n"
    assert json.loads(js.read_text()) == expected["fit"]
    assert md.read_text() == result.report_markdown()
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_cell_without_scatter_gives_a_readable_model_file(tmp_path):
    """Strengths recorded as one value in a cell: their std is 0, so the relative error of the
    predicted std is not a number. The record says null ("n/a"), the RMS of the relative
    errors runs over the other cells, and the file loads."""
    rng = np.random.default_rng(1)
    lines = ["size_um,rate_per_s,strength_MPa"]
    for d, mu in ((100, 120.0), (200, 110.0), (400, 100.0)):
        for _ in range(6):
            lines.append(f"{d},1,{mu if d == 100 else mu + rng.normal(0, 5):.4f}")
    table = tmp_path / "flat.csv"
    table.write_text("\n".join(lines) + "\n")
    with pytest.warns(RuntimeWarning):
        result, out, md, _ = run_fit(str(table), str(tmp_path / "m.json"),
                                     maximum_likelihood=False)
    doc = load_document(out)
    point = doc["fit"]["rates"][0]["points"][0]
    assert point["std_pa"] == 0.0
    assert point["std_relative_error"] is None and point["std_error_over_se"] is None
    # The RMS over the cells that have a relative error (the others scatter).
    errors = [p["std_relative_error"] for r in doc["fit"]["rates"] for p in r["points"]
              if p["std_relative_error"] is not None]
    assert doc["fit"]["std_prediction_rms_relative_error"] == pytest.approx(
        float(np.sqrt(np.mean(np.square(errors)))), rel=1e-12)
    assert "| n/a | n/a |" in md.read_text()
    model_from_dict(doc)
