"""Tables of measured strengths: a CSV file in, a :class:`StrengthTable` out.

The format (documented with an example in ``docs/calibration.md``): one row per tested
specimen, columns found by their header name (any case; spaces count as ``_``), each with an
optional unit in the header -- ``size_mm``, ``size [mm]`` or ``size (mm)``; without one the
value is SI.

* ``size`` (or ``d``), required: specimen size D, the width of the loaded section; m, cm,
  mm, um, nm.
* ``rate`` (or ``strain_rate``), required: strain rate; 1/s, /s, per_s, s^-1.
* ``strength`` (or ``nominal_strength``, ``sigma_n``), required: nominal strength, for a
  censored row the highest stress the specimen carried; Pa, kPa, MPa, GPa, N/mm2.
* ``length``: in-plane length L along the load, A = D L (default L = D); a length unit.
* ``thickness``: out-of-plane thickness, recorded, not used (the model is two-dimensional).
* ``censored`` (or ``runout``): 1/true/yes/y/t: the specimen did not break; 0/false/no/n/f or
  empty: it broke. A table in which no specimen broke is read, but the fit refuses it (it
  does not identify the distribution).
* ``series``: label of a test series (provenance).

Other columns are ignored and named in the table's notes. Lines starting with ``#`` and blank
lines are skipped; the delimiter is ``,`` (or ``;`` / tab when the header has no comma).
Every problem raises :class:`InputError` in one line naming the file, the line and the column.
Since the model depends on the area only, a row with a length enters the fit with the size
sqrt(D L) of the square specimen of the same area.
"""

from __future__ import annotations

import csv
import math
import re

import numpy as np

from ratescale.errors import InputError, read_text
from ratescale.stats.strength_table import StrengthTable
from ratescale.units import scale_decimal, unit_power

__all__ = ["COLUMNS", "parse_strength_csv", "read_strength_csv"]

#: Column -> (accepted header names, quantity of its unit or None when it takes none).
COLUMNS = {
    "size": (("size", "d"), "length"),
    "length": (("length",), "length"),
    "thickness": (("thickness",), "length"),
    "rate": (("rate", "strain_rate"), "rate"),
    "strength": (("strength", "nominal_strength", "sigma_n"), "stress"),
    "censored": (("censored", "runout"), None),
    "series": (("series",), None),
}
REQUIRED = ("size", "rate", "strength")
_TRUE = {"1", "true", "yes", "y", "t"}
_FALSE = {"0", "false", "no", "n", "f", ""}
_MEMO = 10_000
_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(]\s*(?P<unit>[^\])]*?)\s*[\])]\s*$")


def _header_column(text: str, where: str) -> tuple[str | None, str | None]:
    """(column, unit) of one header cell; column None for a column the fit does not use."""
    match = _BRACKET.match(text)
    name, unit = (match["name"], match["unit"]) if match else (text, None)
    key = re.sub(r"\s+", "_", name.strip().lower())
    # An exact name wins; otherwise the longest name followed by "_unit" (strain_rate_per_s).
    candidates = []
    for column, (names, quantity) in COLUMNS.items():
        for alias in names:
            if key == alias:
                candidates.append((math.inf, column, unit))
            elif unit is None and quantity is not None and key.startswith(alias + "_"):
                candidates.append((len(alias), column, name.strip()[len(alias) + 1:]))
    if not candidates:
        return None, None
    _, column, unit = max(candidates, key=lambda c: c[0])
    quantity = COLUMNS[column][1]
    if unit is not None:
        if quantity is None:
            raise InputError(f"{where}: column {column!r} takes no unit, got {unit!r}")
        try:
            unit_power(quantity, unit)
        except InputError as err:
            raise InputError(f"{where}: {err}") from None
    return column, unit


def parse_strength_csv(text: str, source: str = "table") -> StrengthTable:
    """Parse the text of a strength table (see the module docstring) into SI arrays.

    Parameters
    ----------
    text : str
        The whole file.
    source : str
        Name used in error messages (the file name).

    Raises
    ------
    InputError
        A missing or duplicated column, a unit that does not parse, a value that is not a
        positive number, a row of the wrong width, or no data rows; the message names the
        line and the column.
    """
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{source}: no header and no data rows; the first line must name the "
                         f"columns, at least {', '.join(REQUIRED)}")
    head_no, head = lines[0]
    delimiter = next((d for d in (",", ";", "\t") if d in head), ",")
    rows = list(csv.reader([line for _, line in lines], delimiter=delimiter))
    header = [h.strip() for h in rows[0]]
    where = f"{source}, header (line {head_no})"
    columns: dict[str, tuple[int, str | None]] = {}
    ignored, seen = [], {}
    for j, cell in enumerate(header):
        if not cell:
            raise InputError(f"{where}: column {j + 1} has no name")
        if cell.lower() in seen:
            raise InputError(f"{where}: columns {seen[cell.lower()] + 1} and {j + 1} are both "
                             f"named {cell!r}; header names must be unique")
        seen[cell.lower()] = j
        column, unit = _header_column(cell, f"{where}, column {j + 1} {cell!r}")
        if column is None:
            ignored.append(cell)
        elif column in columns:
            first = header[columns[column][0]]
            raise InputError(f"{where}: columns {first!r} and {cell!r} are both the "
                             f"{column} column; keep one")
        else:
            columns[column] = (j, unit)
    missing = [c for c in REQUIRED if c not in columns]
    if missing:
        raise InputError(f"{where}: missing column {missing[0]!r} (the header has "
                         f"{', '.join(header)}); needed: {', '.join(REQUIRED)}")
    if len(rows) == 1:
        raise InputError(f"{source}: the header (line {head_no}) is followed by no data rows")
    values: dict[str, list] = {c: [] for c in columns}
    # Sizes, rates and flags repeat on every row of a cell: each distinct text is converted
    # once (the first time, with its line in any error), up to _MEMO texts per column.
    memo: dict[str, dict] = {c: {} for c in columns}
    for (line_no, _), row in zip(lines[1:], rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{source}, line {line_no}: {len(row)} fields, but the header has "
                             f"{len(header)}")
        for column, (j, unit) in columns.items():
            cell = row[j].strip()
            known = memo[column]
            if cell in known:
                values[column].append(known[cell])
                continue
            value = _value(column, cell, unit, f"{source}, line {line_no}, column {header[j]!r}")
            if len(known) < _MEMO:
                known[cell] = value
            values[column].append(value)
    size = np.array(values["size"])
    notes = []
    if "length" in values:
        size = np.sqrt(size * np.array(values["length"]))
        notes.append("rows with a length L enter the fit with the size sqrt(D L) of the square "
                     "specimen of the same area (the model depends on A = D L only)")
    if ignored:
        notes.append(f"{source}: column(s) {', '.join(ignored)} not used by the fit")
    return StrengthTable.from_arrays(
        size, values["rate"], values["strength"], censored=values.get("censored"),
        series=values.get("series"), thickness_m=values.get("thickness"), notes=notes)


def _value(column: str, cell: str, unit: str | None, at: str):
    """One cell in SI (float), as a flag (bool) or as a label (str)."""
    if column == "series":
        return cell
    if column == "censored":
        flag = cell.lower()
        if flag not in _TRUE | _FALSE:
            raise InputError(f"{at}: {cell!r} is not a flag; use 1/0, true/false or yes/no "
                             "(empty: broke)")
        return flag in _TRUE
    if not cell:
        raise InputError(f"{at}: empty; every row needs a {column}")
    try:
        value = scale_decimal(cell, unit_power(COLUMNS[column][1], unit))
    except InputError:
        raise InputError(f"{at}: {cell!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{at}: {cell!r} must be a positive finite {column}")
    return value


def read_strength_csv(path) -> StrengthTable:
    """Read a strength table file (see :func:`parse_strength_csv`)."""
    # utf-8-sig: spreadsheet programs often start a CSV with a byte-order mark.
    return parse_strength_csv(read_text(path, "table", encoding="utf-8-sig"), source=str(path))
