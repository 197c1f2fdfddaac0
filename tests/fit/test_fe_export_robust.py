"""``ratescale export-fe`` at the edges: element sizes beyond the model, too many points, the
output path (no overwrite without --force, nothing written on an error), and notes for element
sizes and rates outside the calibrated range or below the static RVE."""

import copy
import json
import pathlib
import sys

import pytest

from ratescale.cli.main import main
from ratescale.errors import InputError
from ratescale.stats import example_model
from ratescale.stats.fe_export import MAX_POINTS, MAX_ROWS, fe_table

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from cli_checks import one_error_line, run_cli  # noqa: E402  (tests/cli_checks.py)

EXAMPLE = pathlib.Path(__file__).parents[2] / "src/ratescale/data/aln_example_model.json"


def _fitted(tmp_path):
    """The example model with the fit record of a calibration on 50-800 um, 1-1e5/s."""
    doc = json.loads(EXAMPLE.read_text())
    doc["fit"] = {"data": {"specimens": 50, "censored": 0,
                           "sizes_m": [5e-5, 1e-4, 2e-4, 4e-4, 8e-4],
                           "rates_per_s": [1.0, 1e4, 1e5]}}
    path = tmp_path / "fitted.json"
    path.write_text(json.dumps(doc))
    return path


def _export(out, *extra, model=EXAMPLE, size="1mm", rates="1,1e4"):
    return ["export-fe", "--model", model, "--element-size", size, "--rates", rates,
            "--out", out, *extra]


@pytest.mark.parametrize("size, fragment", [
    ("1e200", "exceeds the largest double"), ("1e155", "exceeds the largest double"),
    ("0", "positive"), ("-1mm", "positive"), ("inf", "size 'inf'"), ("1e400", "positive"),
])
def test_element_sizes_beyond_the_model_are_one_line_and_write_nothing(size, fragment,
                                                                       tmp_path, capsys):
    out = tmp_path / "new" / "table.csv"
    rc, o, e = run_cli(_export(out, size=size), capsys)
    one_error_line(rc, o, e, fragment)
    assert list(tmp_path.iterdir()) == []


def test_a_tiny_element_is_one_rve_and_says_so(tmp_path, capsys):
    out = tmp_path / "table.csv"
    rc, o, e = run_cli(_export(out, size="1e-200"), capsys)
    assert rc == 0, e
    notes = [line for line in o.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1 and "below the static RVE size l0s = 25 um" in notes[0]
    assert "# note: element size 1e-194 um is below the static RVE size" in out.read_text()


@pytest.mark.parametrize("points, fragment", [
    ("100000000", "at most 10000 stress points per rate"),
    (str(2**63), "at most 10000"), (str(MAX_POINTS + 1), "at most 10000"),
])
def test_points_are_capped(points, fragment, tmp_path, capsys):
    out = tmp_path / "table.csv"
    rc, o, e = run_cli(_export(out, "--points", points), capsys)
    one_error_line(rc, o, e, fragment)
    assert not out.exists()


def test_rows_are_capped():
    rates = [float(r) for r in range(1, 201)]
    with pytest.raises(InputError, match=f"at most {MAX_ROWS} in one table"):
        fe_table(example_model(), 1e-3, rates, points=MAX_POINTS)
    with pytest.raises(InputError, match="at most 10000 stress points"):
        fe_table(example_model(), 1e-3, [1.0], points=10**8)


def test_the_help_states_the_caps_and_force(capsys):
    assert main(["export-fe", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "at most 10000" in text and "--force" in text


def test_an_existing_table_is_kept_without_force(tmp_path, capsys):
    out = tmp_path / "table.csv"
    out.write_text("mine\n")
    rc, o, e = run_cli(_export(out), capsys)
    one_error_line(rc, o, e, "exists; give --force to overwrite it")
    assert out.read_text() == "mine\n"
    rc, o, e = run_cli(_export(out, "--force"), capsys)
    assert rc == 0, e
    assert out.read_text().startswith("# ratescale export-fe")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_the_out_path_is_checked_before_the_work(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    for out, fragment in ((tmp_path, "is a directory"),
                          (tmp_path / "file" / "t.csv", "cannot be created")):
        # a model that does not exist: the path error comes first, before any loading
        rc, o, e = run_cli(_export(out, model=tmp_path / "missing.json"), capsys)
        one_error_line(rc, o, e, "--out", fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_missing_directory_is_created_and_said(tmp_path, capsys):
    out = tmp_path / "a" / "b" / "table.csv"
    rc, o, e = run_cli(_export(out), capsys)
    assert rc == 0, e
    assert out.exists() and f"(created the directory {str(out.parent)!r})" in o


def test_element_and_rates_outside_the_calibration_get_a_note(tmp_path, capsys):
    model = _fitted(tmp_path)
    out = tmp_path / "table.csv"
    rc, o, e = run_cli(_export(out, model=model, size="10mm", rates="1,1e6"), capsys)
    assert rc == 0, e
    notes = [line for line in o.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1
    assert "element size 10000 um lies outside the calibrated sizes 50-800 um (12.5 times " \
           "the largest)" in notes[0]
    assert "1 of 2 rates lies outside the calibrated rates 1-100000/s (10 times the largest)" \
        in notes[0]
    assert f"# {notes[0]}" in out.read_text()


def test_inside_the_calibration_there_is_no_note(tmp_path, capsys):
    model = _fitted(tmp_path)
    out = tmp_path / "table.csv"
    rc, o, e = run_cli(_export(out, model=model, size="200um", rates="1,1e4"), capsys)
    assert rc == 0, e
    assert "note:" not in o and "# note:" not in out.read_text()


def test_fe_table_notes_without_a_document_are_only_the_rve_note():
    assert fe_table(example_model(), 1e-3, [1.0], points=5).notes == ()
    notes = fe_table(example_model(), 1e-6, [1.0], points=5).notes
    assert len(notes) == 1 and "below the static RVE size" in notes[0]


def test_a_model_that_cannot_represent_the_element_is_one_line(tmp_path, capsys):
    """m0 = 0.01 (allowed): a 1 m element's mean strength is below the smallest double."""
    doc = json.loads(EXAMPLE.read_text())
    doc = copy.deepcopy(doc)
    doc["static_rve"]["m"] = 0.01
    model = tmp_path / "m.json"
    model.write_text(json.dumps(doc))
    out = tmp_path / "table.csv"
    rc, o, e = run_cli(_export(out, model=model, size="1", rates="1"), capsys)
    one_error_line(rc, o, e, "no finite element distribution at element size 1 m")
    assert not out.exists()
