"""``ratescale predict`` and the model file at the edges: every input gives finite numbers with
exit 0 or one line ``ratescale: error: …`` with exit 2, never a NaN or a traceback; and a
prediction outside the calibrated sizes and rates says so, and by how much."""

import copy
import itertools
import json
import math
import os
import pathlib
import sys

import numpy as np
import pytest

from ratescale.cli.main import main
from ratescale.errors import InputError, ModelFileError
from ratescale.stats import ExtrapolationWarning, example_model, load_model
from ratescale.stats.grafted import GraftedGaussWeibull
from ratescale.stats.model_file import (
    PARAMETER_RANGES,
    calibrated_range,
    extrapolation,
    load_document,
    range_ratio,
    save_model,
)
from stats_docs import FORMAT_EXAMPLE_DOC

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from cli_checks import one_error_line, run_cli  # noqa: E402  (tests/cli_checks.py)


def _finite_json(text):
    """Parse JSON and assert every number in it is finite (json refuses NaN here)."""
    def walk(v):
        if isinstance(v, float):
            assert math.isfinite(v)
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the output"))
    walk(doc)
    return doc


def _write(tmp_path, doc, name="model.json"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def _changed(section, key, value):
    doc = copy.deepcopy(FORMAT_EXAMPLE_DOC)
    doc[section][key] = value
    return doc


# A mean-fit model as ratescale fit writes it: the fit record names the tested sizes and rates.
FITTED = {**copy.deepcopy(FORMAT_EXAMPLE_DOC),
          "fit": {"data": {"specimens": 100, "censored": 0,
                           "sizes_m": [5e-5, 1e-4, 2e-4, 4e-4, 8e-4],
                           "rates_per_s": [1.0, 1e4, 1e5]}}}


# ----------------------------------------------------------------------------- sizes and rates
@pytest.mark.parametrize("size, rate", [
    ("1e-300", "1"), ("5e-324", "1"), ("100um", "1e300"), ("100um", "1e-300"),
    ("1e140", "1"), ("1e140", "1e5"), ("1e-300", "1e300"),
])
def test_extreme_but_representable_points_give_finite_numbers(size, rate, capsys):
    rc, out, err = run_cli(["predict", "--size", size, "--rate", rate, "--json"], capsys)
    assert rc == 0, err
    doc = _finite_json(out)
    assert doc["mean_pa"] > 0 and doc["std_pa"] >= 0 and math.isfinite(doc["cov"])


@pytest.mark.parametrize("size, rate, fragment", [
    ("1e300", "1", "exceeds the largest double"),
    ("1e155", "1e4", "exceeds the largest double"),
    ("inf", "1", "size 'inf'"), ("nan", "1", "size 'nan'"), ("-1mm", "1", "positive"),
    ("0", "1", "positive"), ("1e-400", "1", "positive"), ("1e999999999999999999um", "1", "size"),
    ("100um", "0", "strain rate '0' must be positive"),
    ("100um", "-1", "must be positive"), ("100um", "inf", "positive and finite"),
    ("100um", "nan", "positive and finite"), ("100um", "1e400", "positive and finite"),
])
def test_sizes_and_rates_beyond_the_model_are_one_line(size, rate, fragment, capsys):
    for extra in ([], ["--json"]):
        rc, out, err = run_cli(["predict", "--size", size, "--rate", rate, *extra], capsys)
        one_error_line(rc, out, err, fragment)


def test_the_text_output_of_an_extreme_point_has_no_nan(capsys):
    rc, out, _ = run_cli(["predict", "--size", "1e-300", "--rate", "1e300"], capsys)
    assert rc == 0
    words = out.lower().replace("(", " ").replace(")", " ").split()
    assert "nan" not in words and "inf" not in words


def test_a_mean_that_underflows_is_an_error_not_a_nan_cov(tmp_path, capsys):
    """m0 = 0.01 (allowed) at D = 1 m: the mean is ~1e-940 Pa, below the smallest double; the
    CoV would be 0/0."""
    model = _write(tmp_path, _changed("static_rve", "m", 0.01))
    for args in (["--size", "1", "--rate", "1"], ["--sizes", "100um,1", "--rates", "1"]):
        rc, out, err = run_cli(["predict", "--model", model, *args], capsys)
        one_error_line(rc, out, err, "D = 1 m", "the mean underflows to 0", "m = 0.0")


def test_curves_across_the_double_range_stop_at_the_first_unrepresentable_size(capsys):
    rc, out, err = run_cli(["predict", "--sizes", "1e-300:1e300:5", "--rates", "1,1e300",
                         "--json"], capsys)
    one_error_line(rc, out, err, "exceeds the largest double")
    rc, out, err = run_cli(["predict", "--sizes", "1e-300:1e100:5", "--rates", "1e-300,1,1e300",
                         "--json"], capsys)
    assert rc == 0, err
    doc = _finite_json(out)
    assert len(doc["sizes_m"]) == 5 and doc["sizes_m"][0] == 1e-300


# ---------------------------------------------------------------------------------- --pf
@pytest.mark.parametrize("pf, fragment", [
    ("0", "outside the allowed range"), ("1", "outside the allowed range"),
    ("nan", "outside the allowed range"), ("-0.1", "outside"), ("inf", "outside"),
    ("1e-320", "below the smallest normal double"), ("5e-324", "below the smallest"),
    ("", "names no probability"), (",", "names no probability"), (" , ", "names no"),
    ("1e-6,1e-6", "is given twice"), ("1e-6,1.0000001e-6", "repeats '1e-6' (both 1e-06)"),
    ("x", "is not a number"),
])
def test_bad_probabilities_are_one_line(pf, fragment, capsys):
    rc, out, err = run_cli(["predict", "--size", "100um", "--rate", "1", "--pf", pf], capsys)
    one_error_line(rc, out, err, "--pf", fragment)


def test_an_empty_pf_among_good_ones_is_still_an_error(capsys):
    rc, out, err = run_cli(["predict", "--size", "100um", "--rate", "1", "--pf", "1e-3",
                         "--pf", ""], capsys)
    one_error_line(rc, out, err, "names no probability")


def test_the_smallest_normal_probability_works(capsys):
    rc, out, err = run_cli(["predict", "--size", "100um", "--rate", "1", "--pf", "2.3e-308",
                         "--pf", "0.9999999999999999", "--json"], capsys)
    assert rc == 0, err
    q = _finite_json(out)["quantiles"]
    assert 0 <= q["2.3e-308"] < q["1"]


# ------------------------------------------------------------------------- lists and grids
@pytest.mark.parametrize("args, fragment", [
    (["--sizes", "100um,100um", "--rate", "1"], "'100um' is given twice"),
    (["--sizes", "100um,0.1mm", "--rate", "1"], "'0.1mm' repeats '100um'"),
    (["--sizes", "100um,1mm", "--rates", "1,1e4,1"], "strain rate list: '1' is given twice"),
    (["--sizes", "1e-4:1.0000000000000002e-4:10", "--rate", "1"], "not distinct doubles"),
    (["--sizes", ",", "--rate", "1"], "at least one value"),
    (["--sizes", "50um:10mm:100000000", "--rate", "1"], "exceeds the limit of 10000 sizes"),
    (["--sizes", "50um:10mm:10001", "--rate", "1"], "exceeds the limit of 10000"),
    (["--sizes", "50um:10mm:10000", "--rates", "1,10,100"], "at most 20000 (size, rate)"),
    (["--sizes", ",".join(f"{i}um" for i in range(1, 10002)), "--rate", "1"],
     "at most 10000 allowed"),
])
def test_list_and_grid_limits_are_one_line(args, fragment, capsys):
    rc, out, err = run_cli(["predict", *args], capsys)
    one_error_line(rc, out, err, fragment)


def test_the_help_states_the_limits(capsys):
    assert main(["predict", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "at most 10000 sizes" in text and "20000" in text and "2.2e-308" in text


# ------------------------------------------------------------------------------- model files
@pytest.mark.parametrize("section, key, value, fragment", [
    ("static_rve", "mu", 1e308, "static_rve.mu=1e+308 is outside the allowed range"),
    ("static_rve", "mu", 1e-300, "static_rve.mu=1e-300 is outside"),
    ("static_rve", "delta", 1e308, "static_rve.delta=1e+308"),
    ("static_rve", "m", 1e300, "static_rve.m=1e+300"),
    ("static_rve", "m", 1e-300, "static_rve.m=1e-300"),
    ("static_rve", "l0", 1e300, "static_rve.l0=1e+300"),
    ("static_rve", "l0", 1e-300, "static_rve.l0=1e-300"),
    ("rate_functions", "f", [1, 1e300, 1], "rate_functions.f[1]=1e+300"),
    ("rate_functions", "p", [1, 1, 1e200], "rate_functions.p[2]=1e+200"),
    ("rate_functions", "q", [1e-300, 1, 1], "rate_functions.q[0]=1e-300"),
    ("rate_functions", "l0", [2e-5, 3e-5, 1e300], "rate_functions.l0[2]=1e+300"),
    ("static_rve", "mu", 10**400, "static_rve.mu=1000"),
    ("rate_functions", "l0", [2e-5, 10**400, 1], "rate_functions.l0[1]="),
    ("static_rve", "mu", "1e8", "must be a number"),
    ("static_rve", "mu", None, "must be a number"),
    ("static_rve", "mu", True, "must be a number"),
    ("rate_functions", "f", "x" * 1000, "must be a list of numbers"),
])
def test_extreme_parameters_are_refused_when_the_model_is_loaded(section, key, value, fragment,
                                                                  tmp_path, capsys):
    model = _write(tmp_path, _changed(section, key, value))
    with pytest.raises(ModelFileError, match="model file"):
        load_document(model)
    rc, out, err = run_cli(["predict", "--model", model, "--size", "100um", "--rate", "1"], capsys)
    line = one_error_line(rc, out, err, fragment)
    assert len(line) < 400  # a long value is cut, not echoed whole


def test_the_ranges_are_documented():
    text = (pathlib.Path(__file__).parents[2] / "docs/model-format.md").read_text()
    for key, (lo, hi) in PARAMETER_RANGES.items():
        assert f"{lo:g}" in text and f"{hi:g}" in text, key


@pytest.mark.parametrize("corner", list(itertools.product(
    (1e-12, 1e6), (1e-12, 1e6), (1e-4, 1e6), (1e-3, 1e13), (1e-3, 1e13))))
def test_every_corner_of_the_allowed_ranges_gives_numbers_or_one_line(corner, tmp_path,
                                                                       capsys):
    """l0s, l0(10/s), m0, mu0, delta0 at the ends of their ranges; D from below an RVE to
    far beyond the tested sizes: finite numbers, or a one-line error (never a NaN)."""
    l0s, l0, m, mu, delta = corner
    doc = {"format": "ratescale-model/1",
           "static_rve": {"l0": l0s, "m": m, "p_gr": 0.01, "mu": mu, "delta": delta},
           "rate_functions": {"rate": [1, 10], "l0": [l0s, l0], "f": [1, 1], "g": [1, 1],
                              "p": [1, 1], "q": [1, 1]}}
    model = _write(tmp_path, doc)
    for size, rate in (("1e-6", "10"), ("1", "1"), ("1e100", "10")):
        rc, out, err = run_cli(["predict", "--model", model, "--size", size, "--rate", rate,
                             "--json"], capsys)
        if rc == 0:
            _finite_json(out)
        else:
            one_error_line(rc, out, err)


GARBAGE = {
    "nested list": "[" * 100_000 + "]" * 100_000,
    "nested object": '{"a":' * 50_000 + "1" + "}" * 50_000,
    "nested in a key": '{"format": "ratescale-model/1", "note": ' + "[" * 5000 + "]" * 5000
                       + "}",
    "not json": "{not json",
    "empty": "",
    "a list": "[1, 2]",
    "null": "null",
    "a string": '"ratescale-model/1"',
    "format only": '{"format": "ratescale-model/1"}',
    "wrong format": '{"format": 1}',
    "NaN": json.dumps(FORMAT_EXAMPLE_DOC).replace('"mu": 130000000.0', '"mu": NaN'),
    "Infinity": json.dumps(FORMAT_EXAMPLE_DOC).replace('"mu": 130000000.0', '"mu": Infinity'),
    "1e400": json.dumps(FORMAT_EXAMPLE_DOC).replace('"mu": 130000000.0', '"mu": 1e400'),
    "a huge integer": json.dumps(FORMAT_EXAMPLE_DOC).replace('"mu": 130000000.0', '"mu": ' + "9" * 500),
    "too many digits": json.dumps(FORMAT_EXAMPLE_DOC).replace('"mu": 130000000.0', '"mu": ' + "9" * 5000),
    "section a list": json.dumps({**FORMAT_EXAMPLE_DOC, "static_rve": [1, 2]}),
    "missing key": json.dumps({**FORMAT_EXAMPLE_DOC, "static_rve": {"l0": 2e-5}}),
    "unknown key": json.dumps({**FORMAT_EXAMPLE_DOC, "options": {"tails": "power"}}),
    "option a list": json.dumps({**FORMAT_EXAMPLE_DOC, "options": {"tail": []}}),
    "ragged": json.dumps(_changed("rate_functions", "f", [1, 2])),
    "nested numbers": json.dumps(_changed("rate_functions", "f", [[1], [2], [3]])),
    "bad fit record": json.dumps({**FORMAT_EXAMPLE_DOC, "fit": {"data": {"sizes_m": [0, -1]}}}),
    "bad fit record type": json.dumps({**FORMAT_EXAMPLE_DOC, "fit": {"data": {"sizes_m": "all"}}}),
    "bad uncertainty count": json.dumps({**FORMAT_EXAMPLE_DOC, "uncertainty": {"rate": [1], "count":
                                                                       "x"}}),
    "uncertainty a list": json.dumps({**FORMAT_EXAMPLE_DOC, "uncertainty": [1]}),
}


@pytest.mark.parametrize("name", list(GARBAGE))
def test_malformed_model_files_are_one_line(name, tmp_path, capsys):
    assert FORMAT_EXAMPLE_DOC["static_rve"]["mu"] == 1.3e8  # the replacements above rely on it
    model = _write(tmp_path, GARBAGE[name])
    rc, out, err = run_cli(["predict", "--model", model, "--size", "100um", "--rate", "1e4"],
                        capsys)
    line = one_error_line(rc, out, err, str(model))
    assert len(line) < 600


def test_deep_nesting_through_the_loader(tmp_path):
    model = _write(tmp_path, "[" * 100_000 + "]" * 100_000)
    with pytest.raises(ModelFileError, match="nests its JSON too deeply"):
        load_document(model)


def test_no_graft_point_is_an_input_error_naming_the_parameters():
    with pytest.raises(InputError, match=r"no graft point for m=24.*mu=1e\+308"):
        GraftedGaussWeibull(m=24.0, p_gr=1e-3, mu=1e308, delta=1.5e7)


def test_an_area_beyond_the_double_range_is_an_input_error():
    with pytest.raises(InputError, match="exceeds the largest double"), \
            np.errstate(over="ignore"):
        example_model().mean_std(np.array([1e-4, 1e200]), 1.0)


# --------------------------------------------------------------------------- save_model
def test_save_model_refuses_a_directory_and_leaves_nothing(tmp_path):
    before = sorted(tmp_path.iterdir())
    with pytest.raises(InputError, match="is a directory"):
        save_model(example_model(), tmp_path)
    assert sorted(tmp_path.iterdir()) == before
    with pytest.raises(InputError, match="cannot be created"):
        (tmp_path / "file").write_text("x")
        save_model(example_model(), tmp_path / "file" / "m.json")


def test_save_model_leaves_no_temporary_file_when_the_rename_fails(tmp_path, monkeypatch):
    def refuse(source, target):
        raise OSError(13, "Permission denied", str(target))

    monkeypatch.setattr(os, "replace", refuse)  # the rename of ratescale.paths
    with pytest.raises(OSError):
        save_model(example_model(), tmp_path / "m.json")
    assert list(tmp_path.iterdir()) == []


def test_save_model_round_trip_still_works(tmp_path):
    path = save_model(example_model(), tmp_path / "sub" / "m.json", note="x")
    assert load_model(path).static_rve == example_model().static_rve
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["m.json"]


# ---------------------------------------------------------------------- calibrated range
def test_range_ratio():
    assert range_ratio(1e-4, 5e-5, 8e-4) == 1.0
    assert range_ratio(8e-4 * (1 + 1e-12), 5e-5, 8e-4) == 1.0
    assert range_ratio(1e-2, 5e-5, 8e-4) == pytest.approx(12.5)
    assert range_ratio(1e-6, 5e-5, 8e-4) == pytest.approx(0.02)


def test_calibrated_range_from_the_fit_or_the_uncertainty_record():
    assert calibrated_range(FORMAT_EXAMPLE_DOC) is None
    assert calibrated_range({**FORMAT_EXAMPLE_DOC, "fit": "by hand"}) is None
    cal = calibrated_range(FITTED)
    assert cal.sizes == (5e-5, 8e-4) and cal.rates == (1.0, 1e5) and cal.record == "fit.data"
    unc = {**FORMAT_EXAMPLE_DOC, "uncertainty": {"data": {"sizes_m": [1e-4, 2e-4],
                                                 "rates_per_s": [1, 10]}}}
    assert calibrated_range(unc).record == "uncertainty.data"
    assert extrapolation(cal, [1e-4], [1e4]) is None
    assert extrapolation(None, [1.0], [1e9]) is None


def test_a_point_outside_the_calibrated_range_says_so_and_by_how_much(tmp_path, capsys):
    model = _write(tmp_path, FITTED)
    rc, out, err = run_cli(["predict", "--model", model, "--size", "10mm", "--rate", "1e6"],
                        capsys)
    assert rc == 0, err
    notes = [line for line in out.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1
    assert "D = 10000 um lies outside the calibrated sizes 50-800 um (12.5 times the largest)" \
        in notes[0]
    assert "the rate 1e+06/s lies outside the calibrated rates 1-100000/s (10 times the " \
           "largest)" in notes[0]
    rc, out, _ = run_cli(["predict", "--model", model, "--size", "10mm", "--rate", "1e6",
                       "--json"], capsys)
    doc = _finite_json(out)
    ext = doc["extrapolation"]
    assert ext["size_ratio"] == pytest.approx(12.5) and ext["rate_ratio"] == pytest.approx(10)
    assert doc["calibrated_range"] == {"sizes_m": [5e-5, 8e-4], "rates_per_s": [1.0, 1e5],
                                       "record": "fit.data"}
    # the existing fields are unchanged
    with pytest.warns(ExtrapolationWarning):
        s = load_model(model).strength(size=1e-2, rate=1e6)
    assert doc["mean_pa"] == pytest.approx(s.mean(), rel=1e-12)
    assert doc["std_pa"] == pytest.approx(s.std(), rel=1e-12)
    assert set(doc["quantiles"]) == {"1e-06", "0.001"} and doc["intervals"] is None


def test_below_the_smallest_size_is_a_fraction(tmp_path, capsys):
    model = _write(tmp_path, FITTED)
    rc, out, _ = run_cli(["predict", "--model", model, "--size", "1um", "--rate", "1e4",
                       "--json"], capsys)
    ext = _finite_json(out)["extrapolation"]
    assert ext["size_ratio"] == pytest.approx(0.02) and ext["rate_ratio"] == 1.0
    assert "(1/50 of the smallest)" in ext["note"]


def test_inside_the_calibrated_range_there_is_no_note(tmp_path, capsys):
    model = _write(tmp_path, FITTED)
    rc, out, _ = run_cli(["predict", "--model", model, "--size", "100um", "--rate", "1e4"], capsys)
    assert rc == 0 and "note: " not in out
    rc, out, _ = run_cli(["predict", "--model", model, "--size", "100um", "--rate", "1e4",
                       "--json"], capsys)
    doc = _finite_json(out)
    assert doc["extrapolation"] is None and doc["calibrated_range"]["record"] == "fit.data"


def test_a_model_without_a_record_has_a_null_range(capsys):
    rc, out, _ = run_cli(["predict", "--size", "1", "--rate", "1e9", "--json"], capsys)
    doc = _finite_json(out)
    assert doc["calibrated_range"] is None and doc["extrapolation"] is None


def test_curves_outside_the_calibrated_range_say_so(tmp_path, capsys):
    model = _write(tmp_path, FITTED)
    rc, out, _ = run_cli(["predict", "--model", model, "--sizes", "10um,100um,10mm",
                       "--rates", "1,1e6"], capsys)
    assert rc == 0
    lines = out.strip().splitlines()
    assert len(lines) == 3 + 3 + 1 and lines[-1].startswith("note: 2 of 3 sizes lie outside")
    assert "(1/5 of the smallest to 12.5 times the largest)" in lines[-1]
    assert "1 of 2 rates lies outside the calibrated rates 1-100000/s (10 times" in lines[-1]
    rc, out, _ = run_cli(["predict", "--model", model, "--sizes", "10um,100um,10mm",
                       "--rates", "1,1e6", "--json"], capsys)
    doc = _finite_json(out)
    assert doc["extrapolation"]["size_ratio"] == pytest.approx([0.2, 1.0, 12.5])
    assert doc["extrapolation"]["rate_ratio"] == pytest.approx([1.0, 10.0])
    assert [c["rate_per_s"] for c in doc["curves"]] == [1.0, 1e6]
    assert set(doc["curves"][0]) == {"rate_per_s", "mean_pa", "std_pa", "quantiles"}
    rc, out, _ = run_cli(["predict", "--model", model, "--sizes", "100um,200um",
                       "--rates", "1,1e4", "--json"], capsys)
    assert _finite_json(out)["extrapolation"] is None


def test_a_failed_run_prints_only_its_error_even_with_the_default_model(capsys):
    """The 'no --model' note and the rate warnings are held until the run succeeds."""
    rc, out, err = run_cli(["predict", "--size", "1e300", "--rate", "1e9"], capsys)
    one_error_line(rc, out, err, "exceeds the largest double")
    rc, out, err = run_cli(["predict", "--size", "1mm", "--rate", "1e9"], capsys)
    assert rc == 0 and "ILLUSTRATIVE" in err and "outside the rate table" in err
