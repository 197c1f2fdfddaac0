"""Parsing of sizes and rates given on the command line or in config files (SI inside).

Sizes accept SI floats (metres) or a unit suffix: ``100um``, ``0.1mm``, ``1e-4m``, ``100µm``.
Rates are floats in 1/s, optionally with a trailing ``/s``. Tables name the unit of a column
once, in its header; :func:`unit_power` and :func:`scale_decimal` turn such values into SI.

Every parser returns a value or raises :class:`InputError` naming the text: never another
exception. The list parsers return at most :data:`MAX_LIST_VALUES` values, each once.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal, InvalidOperation

from ratescale.errors import InputError

#: Most values a size or rate list (or a START:STOP:COUNT range) may hold: a grid beyond it
#: would take minutes and gigabytes, and no figure or table needs it.
MAX_LIST_VALUES = 10_000

# Power of ten of each unit: the value is scaled in decimal so that "100um" is exactly 1e-4.
_LENGTH_UNITS = {"m": 0, "mm": -3, "um": -6, "µm": -6, "μm": -6, "nm": -9, "cm": -2}
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
# Stress units, matched case-insensitively ("mpa" is MPa: nobody measures in millipascal).
_STRESS_UNITS = {"Pa": 0, "kPa": 3, "MPa": 6, "GPa": 9, "N/mm2": 6, "N/mm^2": 6}
_RATE_UNITS = {"1/s": 0, "/s": 0, "per_s": 0, "s^-1": 0, "s-1": 0}
_UNITS = {"length": _LENGTH_UNITS, "stress": _STRESS_UNITS, "rate": _RATE_UNITS}
_UNITS_ANY_CASE = {q: {k.lower(): v for k, v in table.items()} for q, table in _UNITS.items()}


def unit_power(quantity: str, unit: str | None) -> int:
    """Power of ten that turns a value given in ``unit`` into SI (``None``: already SI).

    ``quantity`` is ``"length"`` (m, cm, mm, um, µm, nm), ``"stress"`` (Pa, kPa, MPa, GPa,
    N/mm2; any case) or ``"rate"`` (1/s, /s, per_s, s^-1). An unknown unit raises
    :class:`InputError` naming the allowed ones.
    """
    if unit is None:
        return 0
    table = _UNITS[quantity]
    key = unit.strip().replace(" ", "_")
    power = table.get(key, _UNITS_ANY_CASE[quantity].get(key.lower()))
    if power is None:
        raise InputError(f"unit {unit!r} does not parse as a {quantity} unit; allowed: "
                         f"{', '.join(table)}")
    return power


def scale_decimal(text: str, power: int) -> float:
    """``float(text) * 10**power`` computed in decimal, so ``("100", -6)`` is exactly 1e-4."""
    try:
        return float(Decimal(text.strip()).scaleb(power))
    except (InvalidOperation, ValueError, ArithmeticError):  # ArithmeticError: decimal.Overflow
        if re.fullmatch(_NUMBER, text.strip()):
            raise InputError(f"{text!r}: its exponent is beyond the range of a double") \
                from None
        raise InputError(f"{text!r} is not a number") from None


def parse_size(text: str | float) -> float:
    """Return a positive length in metres from ``"100um"``, ``"2mm"``, ``"1e-4"`` or a float."""
    if isinstance(text, bool):
        raise InputError(f"size {text!r} is not a number with an optional unit (m, mm, um)")
    if isinstance(text, (int, float)):
        try:
            value = float(text)
        except OverflowError:  # an int beyond the double range
            value = math.inf
    else:
        match = re.fullmatch(rf"\s*({_NUMBER})\s*([a-zA-Zµμ]*)\s*", str(text))
        if not match:
            raise InputError(f"size {text!r} is not a number with an optional unit (m, mm, um)")
        unit = match.group(2) or "m"
        if unit not in _LENGTH_UNITS:
            raise InputError(f"size {text!r}: unknown unit {unit!r}; allowed: m, mm, um, nm, cm")
        try:
            value = scale_decimal(match.group(1), _LENGTH_UNITS[unit])
        except InputError as err:
            raise InputError(f"size {text!r}: {err}") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"size {text!r} must be a positive finite length")
    return value


def parse_rate(text: str | float) -> float:
    """Return a positive strain rate in 1/s from ``"1e4"``, ``"1e4/s"`` or a float."""
    if isinstance(text, bool):
        raise InputError(f"strain rate {text!r} is not a number (1/s)")
    if isinstance(text, (int, float)):
        try:
            value = float(text)
        except OverflowError:  # an int beyond the double range
            value = math.inf
    else:
        s = str(text).strip()
        if s.endswith("/s"):
            s = s[:-2]
        try:
            value = float(s)
        except ValueError:
            raise InputError(f"strain rate {text!r} is not a number (1/s)") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"strain rate {text!r} must be positive and finite (1/s)")
    return value


def _distinct(values: list[float], items: list[str], what: str, unit: str) -> list[float]:
    """``values`` unchanged where each is given once; else InputError naming the repeat."""
    seen: dict[float, str] = {}
    for value, item in zip(values, items):
        if value in seen:
            same = (f"{item!r} repeats {seen[value]!r}" if item != seen[value]
                    else f"{item!r} is given twice")
            raise InputError(f"{what} list: {same} (both {value:g} {unit}); give each "
                             f"{what} once")
        seen[value] = item
    return values


def _items(text: str, what: str, max_count: int) -> list[str]:
    items = [p.strip() for p in str(text).split(",") if p.strip()]
    if len(items) > max_count:
        raise InputError(f"{what} list has {len(items)} values; at most {max_count} allowed")
    return items


def parse_size_list(text: str, points: int = 30, max_count: int = MAX_LIST_VALUES) -> list[float]:
    """Sizes from ``"50um,100um"`` or a log-spaced range ``"50um:10mm"`` (``points`` values) or
    ``"50um:10mm:COUNT"``; at most ``max_count`` sizes, each once (a repeated size, or a range
    too narrow for COUNT distinct doubles, is an InputError). An empty list gives ``[]``."""
    text = str(text)
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise InputError(f"size range {text!r} must be START:STOP or START:STOP:COUNT")
        lo, hi = parse_size(parts[0]), parse_size(parts[1])
        if len(parts) == 3:
            try:
                points = int(parts[2])
            except ValueError:
                raise InputError(f"size range {text!r}: COUNT must be an integer") from None
        if hi <= lo or points < 2:
            raise InputError(f"size range {text!r} must have START < STOP and COUNT >= 2")
        if points > max_count:
            raise InputError(f"size range {text!r}: COUNT={points} exceeds the limit of "
                             f"{max_count} sizes")
        try:
            ratio = (hi / lo) ** (1.0 / (points - 1))
            values = [lo * ratio**i for i in range(points)]
        except OverflowError:
            values = []
        if not all(map(math.isfinite, values)):
            # hi/lo beyond the double range (1e-300:1e300): in logarithms
            a, b = math.log(lo), math.log(hi)
            values = [lo] + [math.exp(a + (b - a) * i / (points - 1))
                             for i in range(1, points - 1)] + [hi]
        if len(set(values)) < len(values):
            raise InputError(f"size range {text!r}: {points} log-spaced sizes between "
                             f"{lo!r} and {hi!r} m are not distinct doubles; give fewer")
        return values
    items = _items(text, "size", max_count)
    return _distinct([parse_size(p) for p in items], items, "size", "m")


def parse_rate_list(text: str, max_count: int = MAX_LIST_VALUES) -> list[float]:
    """Rates from ``"1,1e4,1e5"``; at most ``max_count``, each once. Empty gives ``[]``."""
    items = _items(text, "strain rate", max_count)
    return _distinct([parse_rate(p) for p in items], items, "strain rate", "/s")
