"""Tables of measured strengths (CSV): units, optional columns, the store equivalence, bad input.

Bad input goes through the command line: one line ``ratescale: error: ...`` naming the line
and the column, exit status 2, no model written.
"""

import pathlib
import sys

import numpy as np
import pytest

from ratescale.cli.main import main
from ratescale.errors import InputError
from ratescale.stats.strength_csv import parse_strength_csv, read_strength_csv
from ratescale.stats.strength_table import table_from_store

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "report"))
from report_store import build_store  # noqa: E402  (the report tests' synthetic store)


def test_units_in_the_header_give_si_values_exactly():
    t = parse_strength_csv("size_um,strain rate [1/s],Strength (MPa)\n"
                           "100,1e4,120.5\n2.5e2,1,99\n")
    # Decimal scaling: "100" um is the double nearest 1e-4, as on the command line.
    assert list(t.size_m) == [1e-4, 2.5e-4]
    assert list(t.rate_per_s) == [1e4, 1.0]
    assert list(t.strength_pa) == [120.5e6, 99e6]
    assert not t.censored.any() and t.series is None and t.thickness_m is None


@pytest.mark.parametrize("header, factor", [
    ("size,rate,strength", (1, 1)), ("size_m,rate_per_s,strength_pa", (1, 1)),
    ("d [mm],rate (/s),sigma_n [GPa]", (1e-3, 1e9)), ("SIZE_CM,Rate,strength_kPa", (1e-2, 1e3)),
    ("size (µm);strain_rate_s^-1;nominal_strength_N/mm2", (1e-6, 1e6)),
])
def test_header_names_units_and_delimiters(header, factor):
    sep = ";" if ";" in header else ","
    t = parse_strength_csv(f"{header}\n" + sep.join(["2", "3", "4"]) + "\n")
    assert t.size_m[0] == pytest.approx(2 * factor[0], rel=1e-15)
    assert t.rate_per_s[0] == 3.0
    assert t.strength_pa[0] == pytest.approx(4 * factor[1], rel=1e-15)


def test_optional_columns_comments_and_ignored_columns():
    text = ("# a comment line\n\nid,size_mm,length_mm,thickness_mm,rate,strength_MPa,"
            "censored,series\n"
            "a1,1,4,0.5,1,100,0,QS\n"
            "a2,2,2,0.5,1,90,yes,QS\n"
            "# between rows\n"
            "a3,2,2,0.6,1e3,95,,SHPB\n")
    t = parse_strength_csv(text, "lab.csv")
    # The model depends on the area only: D = 1 mm, L = 4 mm enters as the 2 mm square.
    np.testing.assert_allclose(t.size_m, [2e-3, 2e-3, 2e-3], rtol=1e-15)
    assert list(t.censored) == [False, True, False]
    assert list(t.series) == ["QS", "QS", "SHPB"]
    np.testing.assert_allclose(t.thickness_m, [5e-4, 5e-4, 6e-4])
    assert any("sqrt(D L)" in n for n in t.notes)
    assert any("id not used" in n for n in t.notes)


def test_a_table_and_a_store_are_the_same_observations(tmp_path):
    """The store's realizations written as a CSV give the same StrengthTable."""
    store = build_store(tmp_path / "store", sizes=("50um", "200um"), rates=(1.0, 1e4),
                        realizations=5, keep_fields="none")
    from_store = table_from_store(store)
    rows = "\n".join(f"{float(d)!r},{float(r)!r},{float(s)!r}" for d, r, s in
                     zip(from_store.size_m, from_store.rate_per_s, from_store.strength_pa))
    path = tmp_path / "table.csv"
    path.write_text("size_m,rate_per_s,strength_pa\n" + rows + "\n")
    from_csv = read_strength_csv(path)
    # fit_store is fit_table of the store's table: equal tables give equal fits.
    for name in ("size_m", "rate_per_s", "strength_pa", "censored"):
        np.testing.assert_array_equal(getattr(from_csv, name), getattr(from_store, name))


GOOD = "size_um,rate,strength_MPa\n100,1,120\n"


@pytest.mark.parametrize("text, message", [
    ("rate,strength_MPa\n1,120\n", "header (line 1): missing column 'size'"),
    ("size_um,strength_MPa\n100,120\n", "missing column 'rate'"),
    ("size_um,rate,strength_MPa\n-100,1,120\n", "line 2, column 'size_um': '-100' must be a "
                                                "positive finite size"),
    ("size_um,rate,strength_MPa\n100,0,120\n", "line 2, column 'rate': '0' must be a positive"),
    ("size_um,rate,strength_MPa\n100,1,0\n", "line 2, column 'strength_MPa': '0' must be"),
    ("size_um,rate,strength_MPa\n100,1,nan\n", "'nan' must be a positive finite strength"),
    ("size_um,rate,strength_MPa\n100,1,1e5\n100,fast,1\n", "line 3, column 'rate': 'fast' is "
                                                          "not a number"),
    ("size_um,rate,strength_MPa\n100,1,\n", "line 2, column 'strength_MPa': empty"),
    ("size_furlong,rate,strength\n1,1,1\n", "column 1 'size_furlong': unit 'furlong' does not "
                                            "parse as a length unit"),
    ("size,rate,strength [psi]\n1,1,1\n", "unit 'psi' does not parse as a stress unit"),
    ("size,rate [Hz],strength\n1,1,1\n", "unit 'Hz' does not parse as a rate unit"),
    ("size,rate,strength,censored [MPa]\n1,1,1,0\n", "column 'censored' takes no unit"),
    ("size,rate,strength,Size\n1,1,1,1\n", "columns 1 and 4 are both named 'Size'"),
    ("size_mm,rate,strength,d_um\n1,1,1,1\n", "columns 'size_mm' and 'd_um' are both the size"),
    ("size,rate,strength,\n1,1,1,\n", "column 4 has no name"),
    ("size,rate,strength\n1,1\n", "line 2: 2 fields, but the header has 3"),
    ("size,rate,strength,censored\n1,1,1,maybe\n", "column 'censored': 'maybe' is not a flag"),
    ("size_um,rate,strength_MPa\n", "followed by no data rows"),
    ("# only a comment\n", "no header and no data rows"),
    (GOOD, "only one specimen size"),
    (GOOD + "200,1,110\n", "too few realizations for a standard error"),
])
def test_bad_tables_are_one_line_naming_row_and_column(text, message, tmp_path, capsys):
    data = tmp_path / "lab.csv"
    data.write_text(text)
    out = tmp_path / "model.json"
    rc = main(["fit", str(data), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("ratescale: error: ") and len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not out.exists()


def test_missing_data_path_says_what_is_expected(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "nothing.csv")]) == 2
    err = capsys.readouterr().err
    assert "does not exist: give a campaign store (directory) or a CSV table" in err


def test_unreadable_table(tmp_path):
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\xff\xfe\x00size")
    with pytest.raises(InputError, match="cannot be read"):
        read_strength_csv(path)
