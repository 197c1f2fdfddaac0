"""``ratescale predict`` through ``ratescale.cli.main.main`` (exit status, stdout, stderr)."""

import copy
import json

import numpy as np
import pytest

from ratescale.cli.main import main
from ratescale.stats import example_model, example_model_path, load_model
from stats_docs import FORMAT_EXAMPLE_DOC  # the model-format example (shared)



@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "model.json"
    path.write_text(json.dumps(FORMAT_EXAMPLE_DOC))
    return path


def test_point_json_has_the_issue_keys_and_right_numbers(model_file, capsys):
    rc = main(["predict", "--model", str(model_file), "--size", "100um", "--rate", "1e4",
               "--pf", "1e-6", "--pf", "0.01", "--json"])
    out = capsys.readouterr()
    assert rc == 0
    doc = json.loads(out.out)
    for key in ("size_m", "rate_per_s", "mean_pa", "std_pa", "quantiles", "n", "n_b", "m",
                "p_gr", "mu_pa", "delta_pa"):
        assert key in doc
    s = load_model(model_file).strength(size=1e-4, rate=1e4)
    assert doc["size_m"] == pytest.approx(1e-4, rel=1e-14)
    assert doc["mean_pa"] == pytest.approx(s.mean(), rel=1e-12)
    assert doc["std_pa"] == pytest.approx(s.std(), rel=1e-12)
    assert set(doc["quantiles"]) == {"1e-06", "0.01"}
    assert doc["quantiles"]["1e-06"] == pytest.approx(float(s.ppf(1e-6)), rel=1e-12)
    assert (doc["n"], doc["n_b"], doc["m"]) == pytest.approx((s.n, s.n_b, s.m), rel=1e-12)


def test_point_table(model_file, capsys):
    assert main(["predict", "--model", str(model_file), "--size", "0.2mm", "--rate", "1"]) == 0
    out = capsys.readouterr().out
    mean = load_model(model_file).mean(2e-4, 1.0) * 1e-6
    assert f"{mean:.6g} MPa" in out
    assert "P_f = 1e-06" in out and "n_b" in out and "delta_G" in out


def test_default_model_is_the_illustrative_example(capsys):
    assert main(["predict", "--size", "50um", "--rate", "1", "--json"]) == 0
    out = capsys.readouterr()
    assert "ILLUSTRATIVE" in out.err
    assert json.loads(out.out)["mean_pa"] == pytest.approx(example_model().mean(5e-5, 1.0))


def test_curves_table_json_and_figure(model_file, tmp_path, capsys):
    png = tmp_path / "curves.png"
    rc = main(["predict", "--model", str(model_file), "--sizes", "50um:10mm:7",
               "--rates", "1,1e4,1e5", "--plot", str(png), "--json"])
    out = capsys.readouterr()
    assert rc == 0
    doc = json.loads(out.out)
    sizes = np.array(doc["sizes_m"])
    assert sizes.size == 7 and sizes[0] == pytest.approx(5e-5) and sizes[-1] == pytest.approx(1e-2)
    model = load_model(model_file)
    for curve in doc["curves"]:
        mean, std = model.mean_std(sizes, curve["rate_per_s"])
        np.testing.assert_allclose(curve["mean_pa"], mean, rtol=1e-12)
        np.testing.assert_allclose(curve["std_pa"], std, rtol=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert main(["predict", "--model", str(model_file), "--sizes", "50um,1mm",
                 "--rates", "1,1e5"]) == 0
    table = capsys.readouterr().out
    assert "rate 100000/s" in table and len(table.strip().splitlines()) == 5


def test_rate_beyond_table_warns_on_one_line(model_file, capsys):
    assert main(["predict", "--model", str(model_file), "--size", "1mm", "--rate", "1e6"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "outside the rate table" in err[0]


def _write(tmp_path, doc):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    return str(path)


def _changed(section, key, value):
    doc = copy.deepcopy(FORMAT_EXAMPLE_DOC)
    doc[section][key] = value
    return doc


@pytest.mark.parametrize("args, message", [
    (["--size", "-1", "--rate", "1"], "size '-1' must be a positive"),
    (["--size", "0um", "--rate", "1"], "size '0um' must be a positive"),
    (["--size", "1mm", "--rate", "0"], "strain rate '0' must be positive"),
    (["--size", "1mm", "--rate", "-5"], "strain rate '-5' must be positive"),
    (["--size", "1mm", "--rate", "fast"], "strain rate 'fast' is not a number"),
    (["--size", "1mm", "--rate", "1", "--pf", "1.5"], "--pf '1.5' is outside"),
    (["--size", "1mm", "--sizes", "1mm:2mm", "--rate", "1"], "not both"),
    (["--rate", "1"], "give --size"),
    (["--sizes", "1mm:2mm", "--rates", "1", "--plot", "x.txt"], "must be .png, .pdf or .svg"),
    ("m<=0", "static_rve.m=-2 must be positive"),
    ("p_gr", "static_rve.p_gr=1.0 must lie in the open interval (0, 1)"),
    ("delta", "static_rve.delta=0 must be positive"),
    ("rates", "rate_functions.rate must be strictly increasing"),
    ("json", "is not valid JSON"),
    ("missing", "does not exist"),
])
def test_bad_input_is_one_line_exit_2(args, message, tmp_path, capsys):
    if isinstance(args, str):
        doc = {"m<=0": _changed("static_rve", "m", -2), "p_gr": _changed("static_rve", "p_gr", 1.0),
               "delta": _changed("static_rve", "delta", 0),
               "rates": _changed("rate_functions", "rate", [1, 1e5, 1e4])}.get(args)
        if args == "json":
            path = tmp_path / "broken.json"
            path.write_text("{not json")
            model = str(path)
        elif args == "missing":
            model = str(tmp_path / "nope.json")
        else:
            model = _write(tmp_path, doc)
        args = ["--model", model, "--size", "1mm", "--rate", "1"]
    else:
        args = ["--model", str(example_model_path()), *args]
    rc = main(["predict", *args])
    out = capsys.readouterr()
    assert rc == 2
    assert out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error:")
    assert message in lines[0]
    assert "Traceback" not in out.err


def test_valid_small_modulus_gives_numbers_not_a_traceback(tmp_path, capsys):
    """m0 = 1e-3 is allowed (m > 0); its tail scale exceeds the double range (was a crash)."""
    model = _write(tmp_path, _changed("static_rve", "m", 1e-3))
    rc = main(["predict", "--model", model, "--size", "100um", "--rate", "1e4", "--json"])
    out = capsys.readouterr()
    assert rc == 0 and out.err == ""
    doc = json.loads(out.out)
    s = load_model(model).strength(size=1e-4, rate=1e4)
    assert doc["m"] == pytest.approx(3 * 1e-3 * 1.2, rel=1e-13)
    assert doc["mean_pa"] == pytest.approx(s.mean(), rel=1e-12) and doc["std_pa"] > 0


@pytest.mark.parametrize("plot", ["curves.txt", "no/such/folder/curves.png"])
def test_bad_plot_path_is_the_only_stderr_line_even_with_the_default_model(plot, tmp_path,
                                                                           capsys):
    rc = main(["predict", "--sizes", "50um:1mm:3", "--rates", "1", "--plot",
               str(tmp_path / plot)])
    out = capsys.readouterr()
    assert rc == 2 and out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ratescale: error: --plot")
