"""Parsing of sizes and rates given on the command line or in config files (SI inside).

Sizes accept SI floats (metres) or a unit suffix: ``100um``, ``0.1mm``, ``1e-4m``, ``100µm``.
Rates are floats in 1/s, optionally with a trailing ``/s``.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal, InvalidOperation

from ratescale.errors import InputError

# Power of ten of each unit: the value is scaled in decimal so that "100um" is exactly 1e-4.
_LENGTH_UNITS = {"m": 0, "mm": -3, "um": -6, "µm": -6, "μm": -6, "nm": -9, "cm": -2}
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"


def parse_size(text: str | float) -> float:
    """Return a positive length in metres from ``"100um"``, ``"2mm"``, ``"1e-4"`` or a float."""
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        match = re.fullmatch(rf"\s*({_NUMBER})\s*([a-zA-Zµμ]*)\s*", str(text))
        if not match:
            raise InputError(f"size {text!r} is not a number with an optional unit (m, mm, um)")
        unit = match.group(2) or "m"
        if unit not in _LENGTH_UNITS:
            raise InputError(f"size {text!r}: unknown unit {unit!r}; allowed: m, mm, um, nm, cm")
        try:
            value = float(Decimal(match.group(1)).scaleb(_LENGTH_UNITS[unit]))
        except InvalidOperation:
            raise InputError(f"size {text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"size {text!r} must be a positive finite length")
    return value


def parse_rate(text: str | float) -> float:
    """Return a positive strain rate in 1/s from ``"1e4"``, ``"1e4/s"`` or a float."""
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        s = str(text).strip()
        if s.endswith("/s"):
            s = s[:-2]
        try:
            value = float(s)
        except ValueError:
            raise InputError(f"strain rate {text!r} is not a number (1/s)") from None
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"strain rate {text!r} must be positive (1/s)")
    return value


def parse_size_list(text: str, points: int = 30) -> list[float]:
    """Sizes from ``"50um,100um"`` or a log-spaced range ``"50um:10mm"`` (``points`` values)."""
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
        ratio = (hi / lo) ** (1.0 / (points - 1))
        return [lo * ratio**i for i in range(points)]
    return [parse_size(p) for p in text.split(",") if p.strip()]


def parse_rate_list(text: str) -> list[float]:
    """Rates from ``"1,1e4,1e5"``."""
    return [parse_rate(p) for p in text.split(",") if p.strip()]
