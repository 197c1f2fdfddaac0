"""Parsing of sizes and rates at the edge of the program (SI inside)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ratescale.errors import InputError
from ratescale.units import (
    MAX_LIST_VALUES,
    parse_rate,
    parse_rate_list,
    parse_size,
    parse_size_list,
    scale_decimal,
)


@pytest.mark.parametrize("text, metres", [
    ("100um", 1e-4), ("100µm", 1e-4), ("1e2um", 1e-4), ("2.5mm", 2.5e-3), ("0.1", 0.1),
    ("800 um", 8e-4), ("3cm", 0.03), (0.001, 0.001),
])
def test_sizes_are_exact_in_decimal(text, metres):
    # Decimal scaling: "100um" must be the double nearest to 1e-4, not 100 * 1e-6.
    assert parse_size(text) == metres


@pytest.mark.parametrize("bad", ["-1um", "0", "abc", "1furlong", "nan", float("inf"), ""])
def test_bad_sizes_name_the_value(bad):
    with pytest.raises(InputError, match="size"):
        parse_size(bad)


def test_rates():
    assert parse_rate("1e4") == 1e4
    assert parse_rate("2.5e3/s") == 2500.0
    assert parse_rate_list("1, 1e4,1e5") == [1.0, 1e4, 1e5]
    for bad in ["0", "-3", "fast"]:
        with pytest.raises(InputError, match="strain rate"):
            parse_rate(bad)


def test_log_spaced_size_range():
    sizes = parse_size_list("50um:10mm:9")
    assert len(sizes) == 9
    assert sizes[0] == pytest.approx(50e-6) and sizes[-1] == pytest.approx(1e-2)
    ratios = [b / a for a, b in zip(sizes, sizes[1:])]
    assert max(ratios) == pytest.approx(min(ratios))
    assert math.isclose(ratios[0], (1e-2 / 50e-6) ** (1 / 8))
    with pytest.raises(InputError):
        parse_size_list("1mm:50um")


# ----------------------------------------------------------------------------- properties
_PROPERTY = settings(max_examples=300, deadline=None, derandomize=True, database=None)
_NUMBERISH = st.one_of(
    st.text(max_size=20),
    st.text(alphabet="0123456789.eE+-_ :,/umµμnc s\x00\n١", max_size=24),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.builds(lambda m, e, u: f"{m}e{e}{u}", st.integers(-10**6, 10**6),
              st.integers(-10**30, 10**30), st.sampled_from(["", "m", "mm", "um", "/s", "x"])),
)
_VALUES = st.one_of(_NUMBERISH, st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-10**400, 10**400), st.booleans(), st.none(),
                    st.lists(st.integers(), max_size=2))


def _value_or_input_error(fn, *args):
    """fn returns, or raises InputError: never another exception."""
    try:
        return fn(*args)
    except InputError:
        return None


@_PROPERTY
@given(_VALUES)
def test_parse_size_gives_a_positive_finite_length_or_input_error(text):
    v = _value_or_input_error(parse_size, text)
    assert v is None or (isinstance(v, float) and math.isfinite(v) and v > 0)


@_PROPERTY
@given(_VALUES)
def test_parse_rate_gives_a_positive_finite_rate_or_input_error(text):
    v = _value_or_input_error(parse_rate, text)
    assert v is None or (isinstance(v, float) and math.isfinite(v) and v > 0)


@_PROPERTY
@given(st.one_of(_NUMBERISH, st.lists(_NUMBERISH, max_size=5).map(",".join),
                 st.lists(_NUMBERISH, min_size=2, max_size=3).map(":".join)))
def test_list_parsers_give_distinct_positive_values_or_input_error(text):
    for fn in (parse_size_list, parse_rate_list):
        values = _value_or_input_error(fn, text)
        if values is None:
            continue
        assert isinstance(values, list) and len(values) <= MAX_LIST_VALUES
        assert len(set(values)) == len(values)
        assert all(math.isfinite(v) and v > 0 for v in values)


@_PROPERTY
@given(st.text(max_size=30), st.integers(-400, 400))
def test_scale_decimal_gives_a_float_or_input_error(text, power):
    v = _value_or_input_error(scale_decimal, text, power)
    assert v is None or isinstance(v, float)


@_PROPERTY
@given(st.floats(1e-300, 1e300), st.floats(1.0 + 1e-6, 1e10), st.integers(2, 200))
def test_size_ranges_are_increasing_from_start_to_stop(lo, factor, count):
    hi = lo * factor
    values = _value_or_input_error(parse_size_list, f"{lo!r}:{hi!r}:{count}")
    if values is None:  # too narrow for COUNT distinct doubles
        return
    assert len(values) == count and values[0] == lo
    assert values[-1] == pytest.approx(hi, rel=1e-9)
    assert all(b > a for a, b in zip(values, values[1:]))


def test_list_limits_and_repeats():
    with pytest.raises(InputError, match="exceeds the limit of 10000 sizes"):
        parse_size_list("50um:10mm:100000000")
    with pytest.raises(InputError, match="at most 10000 allowed"):
        parse_rate_list(",".join(str(i) for i in range(1, MAX_LIST_VALUES + 2)))
    with pytest.raises(InputError, match=r"'0.1mm' repeats '100um' \(both 0.0001 m\)"):
        parse_size_list("100um, 0.1mm")
    with pytest.raises(InputError, match="strain rate list: '1e4' is given twice"):
        parse_rate_list("1e4,1,1e4")
    assert parse_size_list(",") == [] and parse_rate_list(" ") == []
    wide = parse_size_list("1e-300:1e300:5")
    assert wide[0] == 1e-300 and wide[-1] == 1e300 and wide[2] == pytest.approx(1.0)
    with pytest.raises(InputError, match="exponent is beyond the range of a double"):
        parse_size("1e999999999999999999um")
    for bad in (True, False):
        with pytest.raises(InputError):
            parse_size(bad)
        with pytest.raises(InputError):
            parse_rate(bad)
