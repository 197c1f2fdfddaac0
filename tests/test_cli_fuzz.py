"""Generated command lines and files through the CLI: exit 0 or 2, never a traceback.

Hypothesis draws sizes, rates, probabilities, grids, paths, model files and strength tables,
half plausible and half hostile (extreme floats, NaN, empty lists, text, control characters,
nesting). Each example runs the real command in this process; an exception escaping
``main`` fails the test with its traceback. An exit 0 must print finite numbers only; an exit
2 must print one line ``ratescale: error: …``. The examples are derandomized, so CI runs the
same ones every time.
"""

from __future__ import annotations

import copy
import json
import pathlib
import tempfile

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ratescale.cli.main import main

EXAMPLE_MODEL = pathlib.Path(__file__).parents[1] / "src/ratescale/data/aln_example_model.json"

FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

_SUFFIXES = ["", "m", "mm", "um", "µm", "nm", "km", "/s", "1/s", "s", " ", "e", "x"]
_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
_EXTREMES = st.sampled_from(["0", "-1", "1e-320", "5e-324", "1e308", "1e309", "inf", "-inf",
                             "nan", "", " ", ",", ":", "::", "1:2:3:4", "1e", "--", "0x10",
                             "1_000", "１００um", "1e4\n", "\x00", "50um:10mm:0",
                             "50um:10mm:-3", "50um:10mm:1e9", "10mm:50um", "1,1", "1,,2"])


@st.composite
def _quantity(draw) -> str:
    kind = draw(st.integers(0, 2))
    if kind == 0:
        return draw(_EXTREMES)
    if kind == 1:
        return f"{draw(_FLOATS)!r}{draw(st.sampled_from(_SUFFIXES))}"
    return draw(st.text(max_size=12))


@st.composite
def _plausible_size(draw) -> str:
    return f"{draw(st.floats(1e-6, 1.0)):.4g}"


@st.composite
def _plausible_rate(draw) -> str:
    return f"{10 ** draw(st.floats(-3.0, 6.0)):.4g}"


@st.composite
def _grid(draw, one) -> str:
    if draw(st.booleans()):
        return draw(_quantity())
    parts = draw(st.lists(st.one_of(one(), _quantity()), min_size=0, max_size=4))
    sep = draw(st.sampled_from([",", ":", ", "]))
    return sep.join(parts)


def _check(args: list[str], capsys) -> tuple[int, str, str]:
    rc = main([str(a) for a in args])  # an exception here is the failure: a traceback
    out, err = capsys.readouterr()
    assert rc in (0, 2), (args, rc, out, err)
    assert "Traceback" not in out + err
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 or lines[0].startswith("Usage:"), (args, err)
    else:
        _assert_finite(out, args)
    return rc, out, err


def _assert_finite(out: str, args) -> None:
    """No NaN or infinity printed as a number (the words 'nan'/'inf' as a value)."""
    for token in out.replace(",", " ").replace("[", " ").replace("]", " ").split():
        word = token.strip("():;\"'").lower()
        assert word not in ("nan", "inf", "-inf", "+inf", "infinity", "-infinity"), (args, out)


@FUZZ
@given(size=st.one_of(_quantity(), _plausible_size()),
       rate=st.one_of(_quantity(), _plausible_rate()),
       pf=st.lists(st.one_of(_quantity(), st.floats(1e-12, 0.5).map(repr)), max_size=3),
       as_json=st.booleans())
def test_predict_point(size, rate, pf, as_json, capsys):
    args = ["predict", "--size", size, "--rate", rate]
    for p in pf:
        args += ["--pf", p]
    if as_json:
        args.append("--json")
    _check(args, capsys)


@FUZZ
@given(sizes=_grid(_plausible_size), rates=_grid(_plausible_rate))
def test_predict_curves(sizes, rates, capsys):
    _check(["predict", "--sizes", sizes, "--rates", rates, "--json"], capsys)


def _mutations():
    """A path in the example model and a value to put there (or None: delete the key)."""
    hostile = st.one_of(
        st.sampled_from([0, -1, 1e308, -1e308, 5e-324, float("nan"), float("inf"), "x", None,
                         [], {}, [1.0], True, 10**400]),
        _FLOATS, st.integers(-10**6, 10**6), st.text(max_size=5))
    return st.tuples(st.lists(st.integers(0, 40), min_size=1, max_size=3), hostile,
                     st.booleans())


def _mutate(doc, path, value, delete):
    node = doc
    for i, step in enumerate(path):
        if isinstance(node, dict) and node:
            key = sorted(node)[step % len(node)]
        elif isinstance(node, list) and node:
            key = step % len(node)
        else:
            return doc
        if i == len(path) - 1 or not isinstance(node[key], (dict, list)):
            if delete and isinstance(node, dict):
                del node[key]
            else:
                node[key] = value
            return doc
        node = node[key]
    return doc


@FUZZ
@given(mutations=st.lists(_mutations(), min_size=1, max_size=3),
       size=_plausible_size(), rate=_plausible_rate())
def test_predict_with_mutated_model_file(mutations, size, rate, capsys):
    doc = json.loads(EXAMPLE_MODEL.read_text())
    for path, value, delete in mutations:
        doc = _mutate(copy.deepcopy(doc), path, value, delete)
    with tempfile.TemporaryDirectory() as tmp:
        model = pathlib.Path(tmp) / "model.json"
        text = json.dumps(doc, allow_nan=True, default=str)
        model.write_text(text)
        _check(["predict", "--model", model, "--size", size, "--rate", rate], capsys)


@FUZZ
@given(text=st.one_of(
    st.text(max_size=200),
    st.sampled_from(["[" * 100_000 + "]" * 100_000, "{" * 50_000, '{"format": 1}', "[]",
                     "null", '"ratescale-model/1"', "NaN", '{"format": "ratescale-model/1"}',
                     "\ufeff{}", "\x00\x01"])))
def test_predict_with_garbage_model_file(text, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        model = pathlib.Path(tmp) / "model.json"
        model.write_text(text, encoding="utf-8", errors="surrogatepass")
        rc, _, _ = _check(["predict", "--model", model, "--size", "100um", "--rate", "1e4"],
                          capsys)
        assert rc == 2


@FUZZ
@given(element=st.one_of(_quantity(), _plausible_size()),
       rates=_grid(_plausible_rate),
       points=st.one_of(st.integers(-5, 400), st.sampled_from([10**8, 2**31, 2**63])))
def test_export_fe(element, rates, points, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "table.csv"
        rc, _, _ = _check(["export-fe", "--model", EXAMPLE_MODEL, "--element-size", element,
                           "--rates", rates, "--points", str(points), "--out", out], capsys)
        if rc == 2:
            assert not out.exists()


_HEADERS = ["size_mm", "size_um", "size_m", "size", "rate_per_s", "rate", "strength_MPa",
            "strength_Pa", "strength", "censored", "series", "bogus"]
_CELL = st.one_of(st.sampled_from(["", "1", "0", "2", "nan", "inf", "-1", "1e308", "x", '"',
                                   "1e-320", "0.05", "1e4", "300"]),
                  st.floats(1e-3, 1e3).map(lambda v: f"{v:.4g}"))


@FUZZ
@given(header=st.lists(st.sampled_from(_HEADERS), min_size=0, max_size=5),
       rows=st.lists(st.lists(_CELL, min_size=0, max_size=6), max_size=12))
def test_fit_on_generated_tables(header, rows, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        table = pathlib.Path(tmp) / "lab.csv"
        table.write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
        out = pathlib.Path(tmp) / "out" / "model.json"
        for args in (["--structure", "paper", "--no-ml", "--bootstrap", "0", "--parameters",
                      "mean"], []):          # the paper's fit, then the default (chains)
            rc, _, _ = _check(["fit", table, "--out", out, *args], capsys)
            if rc == 2:
                assert not out.exists()
                assert not any(p.name.endswith(".tmp") for p in pathlib.Path(tmp).rglob("*"))


_PATHS = st.sampled_from(["{tmp}", "{tmp}/file", "{tmp}/file/sub.png", "{tmp}/dir",
                          "{tmp}/dir/", "{tmp}/new/deeper/x.png", "", ".", "/", "/proc/x.png",
                          "{tmp}/x.unknown", "{tmp}/x.png\n", "{tmp}/\x01.png"])


@FUZZ
@given(path=_PATHS)
def test_predict_plot_paths(path, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        (pathlib.Path(tmp) / "file").write_text("keep")
        (pathlib.Path(tmp) / "dir").mkdir()
        target = path.format(tmp=tmp)
        _check(["predict", "--sizes", "50um:1mm:5", "--rates", "1,1e4", "--plot", target],
               capsys)
        assert (pathlib.Path(tmp) / "file").read_text() == "keep"


def test_finite_check_catches_nan():
    """The finiteness check of the exit-0 outputs sees a NaN where it is printed."""
    for text in ("mean nan MPa", "[nan, 1.0]", "std inf", '"mean_pa": NaN'):
        try:
            _assert_finite(text, [])
        except AssertionError:
            continue
        raise AssertionError(f"{text!r} passed the finiteness check")
    _assert_finite("mean 112.3 MPa, infinite-size limit 80 MPa", [])
