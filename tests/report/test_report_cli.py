"""The three commands end to end through ratescale.cli.main: files written, one-line errors."""

import json
import sys
import pathlib

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from report_store import build_store  # noqa: E402

from ratescale.cli.main import main  # noqa: E402


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "store"
    build_store(path, sizes=("50um", "100um", "200um"), rates=(1.0, 1e5), realizations=8)
    return path


@pytest.fixture(scope="module")
def model_path(store_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "model.json"
    assert main(["fit", str(store_path), "--out", str(out), "--structure", "paper",
                 "--bootstrap", "3"]) == 0
    return out


def test_fit_writes_model_and_reports(model_path):
    doc = json.loads(model_path.read_text())
    assert doc["format"] == "ratescale-model/1"
    assert doc["rate_functions"]["rate"] == [1.0, 1e5]
    assert "maximum_likelihood" in doc["fit"]
    md = model_path.with_name("model_fit_report.md").read_text()
    assert "## Agreement" in md
    assert json.loads(model_path.with_name("model_fit_report.json").read_text())["rates"]


def test_export_fe_table_is_a_valid_cdf(model_path, tmp_path, capsys):
    out = tmp_path / "table.csv"
    rc = main(["export-fe", "--model", str(model_path), "--element-size", "1mm",
               "--rates", "1,1e5", "--out", str(out), "--points", "41"])
    assert rc == 0
    lines = out.read_text().splitlines()
    header = [ln for ln in lines if ln.startswith("#")]
    assert any("element_size_m: 0.001" in h for h in header)
    assert any(h.startswith("# static_rve:") for h in header)
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines
                     if ln and not ln.startswith("#") and not ln.startswith("rate_per_s")])
    for rate in (1.0, 1e5):
        rows = data[data[:, 0] == rate]
        assert rows.shape[0] == 42
        assert rows[0, 1] == 0.0 and rows[0, 2] == 0.0
        assert np.all(np.diff(rows[:, 1]) > 0) and np.all(np.diff(rows[:, 2]) > 0)
        assert rows[1, 2] < 1e-8 and rows[-1, 2] > 1 - 1e-8


def test_report_command(store_path, model_path, tmp_path, capsys):
    rc = main(["report", str(store_path), "--model", str(model_path), "--out",
               str(tmp_path / "r")])
    assert rc == 0
    assert (tmp_path / "r" / "index.html").exists()
    assert "report:" in capsys.readouterr().out


def test_fit_of_one_size_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "one"
    build_store(path, sizes=("50um",), rates=(1.0,), realizations=6, keep_fields="none")
    assert main(["fit", str(path), "--out", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "only one specimen size" in err[0]


def test_export_fe_bad_size_is_one_line(model_path, tmp_path, capsys):
    rc = main(["export-fe", "--model", str(model_path), "--element-size", "-1mm",
               "--rates", "1", "--out", str(tmp_path / "t.csv")])
    assert rc == 2
    assert "size" in capsys.readouterr().err
