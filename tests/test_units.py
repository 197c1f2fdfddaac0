"""Parsing of sizes and rates at the edge of the program (SI inside)."""

import math

import pytest

from ratescale.errors import InputError
from ratescale.units import parse_rate, parse_rate_list, parse_size, parse_size_list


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
