"""Generated campaign files through ``campaign run`` and ``campaign status``: exit 0, 1 or 2,
never a traceback, and nothing written outside the campaign's own store.

The files are half plausible (the keys of a campaign with values drawn from near and far
outside what is allowed) and half garbage (text, broken TOML, control characters). A valid
one runs its tasks with the fake task function (a pure-numpy stand-in for the simulation), so
an example takes milliseconds. Derandomized: CI runs the same examples every time.
"""

from __future__ import annotations

import math
import pathlib
import tempfile

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ratescale.cli.main import main

FUZZ = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        escaped = "".join(ch if ch.isprintable() and ch not in '"\\' else f"\\u{ord(ch):04x}"
                          for ch in value if ord(ch) < 0xD800 or ord(ch) > 0xDFFF)
        return f'"{escaped}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(value)


def _toml(doc: dict) -> str:
    lines = []
    for table, body in doc.items():
        lines.append(f"[{table}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in body.items()]
    return "\n".join(lines) + "\n"


_SCALARS = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True),
                     st.text(max_size=12), st.booleans(),
                     st.sampled_from(["50um", "1 m", "0", "-5um", "1e400um", "6um", "10um",
                                      "first", "all", "none", "", "\n#SBATCH", "fake"]))
_SIZES = st.one_of(st.lists(st.sampled_from(["30um", "50um", "1mm", "0um", "-1um", "x", "1e-9",
                                              "1 m"]), max_size=3), _SCALARS)
_RATES = st.one_of(st.lists(st.one_of(st.sampled_from([1, 1e4, 0, -1, 1e300]),
                                      st.floats(allow_nan=True)), max_size=3), _SCALARS)


_HOSTILE = {"name": st.one_of(st.text(max_size=8), _SCALARS),
            "root_seed": st.one_of(st.integers(-5, 2**70), _SCALARS),
            "realizations": st.one_of(st.integers(-2, 4), _SCALARS),
            "sizes": _SIZES, "rates": _RATES,
            "thickness": st.one_of(st.sampled_from(["0um", "1m", "x", "60um"]), _SCALARS),
            "l_min": st.one_of(st.sampled_from(["0", "1mm", "-1um", "40um"]), _SCALARS),
            "keep_fields": st.one_of(st.sampled_from(["all", "none", "bogus"]), _SCALARS)}


@st.composite
def _campaign(draw) -> dict:
    """A valid campaign of the fake task, then up to two of its keys made hostile, dropped or
    joined by an unknown one, and perhaps one key in another table."""
    campaign = {"name": "fuzz", "root_seed": 5, "realizations": 2, "sizes": ["30um", "50um"],
                "rates": [1, 1e4], "thickness": "10um", "l_min": "6um",
                "keep_fields": "first"}
    for key in draw(st.lists(st.sampled_from(sorted(campaign)), max_size=2, unique=True)):
        action = draw(st.integers(0, 5))
        if action == 0:
            del campaign[key]
        else:
            campaign[key] = draw(_HOSTILE[key])
    if draw(st.integers(0, 5)) == 0:
        campaign[draw(st.sampled_from(["bogus", "store", "seed"]))] = draw(_SCALARS)
    doc = {"campaign": campaign, "material": {}, "field": {}, "solver": {}}
    if draw(st.integers(0, 3)) == 0:
        doc[draw(st.sampled_from(["material", "field", "solver", "slurm", "bogus"]))] = {
            draw(st.sampled_from(["E0", "cov", "tolerance", "queue", "walltime", "x"])):
            draw(_SCALARS)}
    return doc


def _run(args, capsys) -> tuple[int, str]:
    rc = main([str(a) for a in args])  # an exception here is the failure: a traceback
    out, err = capsys.readouterr()
    assert rc in (0, 1, 2), (args, rc, out, err)
    assert "Traceback" not in out + err
    if rc != 0:
        lines = err.strip().splitlines()
        errors = [line for line in lines if line.startswith("ratescale: error: ")]
        assert len(errors) == 1 or lines[0].startswith("Usage:"), err
    return rc, err


def _check_spec_text(text: str, capsys) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = pathlib.Path(tmp)
        spec = root / "c.toml"
        spec.write_text(text, encoding="utf-8", errors="surrogatepass")
        store = root / "store"
        _run(["campaign", "run", spec, "--store", store, "--workers", "0", "--no-progress",
              "--task-fn", "campaign_fake:fake_task"], capsys)
        _run(["campaign", "status", store], capsys)
        assert {p.name for p in root.iterdir()} <= {"c.toml", "store"}


@FUZZ
@given(doc=_campaign())
def test_generated_campaign_files(doc, capsys):
    _check_spec_text(_toml(doc), capsys)


@FUZZ
@given(text=st.one_of(
    st.text(max_size=300),
    st.sampled_from(["[campaign", "[campaign]\nsizes = [", "\x00", "[[campaign]]\n",
                     "[campaign]\nname = 'x'\n[campaign]\n", "a = " + "[" * 5000,
                     "[campaign]\nrealizations = 99999999999999999999\n"])))
def test_garbage_campaign_files(text, capsys):
    _check_spec_text(text, capsys)
