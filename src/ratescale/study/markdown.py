"""Numbers and tables as the study's Markdown writes them: the claims' lines and the
document."""

from __future__ import annotations

import math

import numpy as np


def format_rate(r: float) -> str:
    if r < 10:
        return f"{r:g}/s"
    exp = int(math.floor(math.log10(r)))
    mant = r / 10 ** exp
    return (f"10^{exp}/s" if abs(mant - 1) < 1e-9 else f"{mant:g}×10^{exp}/s").replace(
        "10^3/s", "10³/s").replace("10^4/s", "10⁴/s").replace("10^5/s", "10⁵/s")


def format_size(d: float) -> str:
    return f"{d * 1e6:g} µm"


def ci_text(v, lo, hi, fmt="{:.3f}") -> str:
    if not np.isfinite(v):
        return "–"
    return f"{fmt.format(v)} ({fmt.format(lo)} … {fmt.format(hi)})"


def markdown_cell(text: str) -> str:
    """Text safe inside a Markdown table cell (a bare | would start a new cell)."""
    return str(text).replace("|", "\\|")


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(markdown_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(markdown_cell(c) for c in r) + " |" for r in rows]
    return out


def slope_table(grid, slope, lo, hi, what) -> list[str]:
    rows = [[format_rate(r), ci_text(slope[i], lo[i], hi[i])] for i, r in enumerate(grid.rates)]
    return markdown_table(["rate", what], rows)
