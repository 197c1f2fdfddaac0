"""Measures of the realizations beyond the bootstrap statistics: the post-peak softening of a
curve (claim 3) and where the main crack forms at the lowest rate (the document's departure
from the paper's set-up).
"""

from __future__ import annotations

import math

import numpy as np

from ratescale.study.markdown import format_rate, format_size


#: Outer tenths next to the loaded faces: where a uniform crack position falls with p = 0.2.
OUTER = 0.1


def softening_ratio(strain, stress, peak: float | None = None) -> float:
    """Post-peak strain to half the peak, over the strain at peak: (ε_½ − ε_p) / ε_p.

    ε_½ is the first strain after the peak where σ_a falls to half the peak (linear
    interpolation between the two points around it); +inf when the curve never gets there
    (a run stopped at its maximum strain: right-censored, the most gradual softening), NaN
    without a curve. Small: a steep, brittle drop; large: a gradual softening.
    """
    e = np.asarray(strain, dtype=float)
    s = np.asarray(stress, dtype=float)
    if e.size < 2:
        return math.nan
    k = int(np.argmax(s))
    top = float(s[k]) if peak is None else float(peak)
    if not (top > 0 and e[k] > 0):
        return math.nan
    after = np.flatnonzero(s[k:] <= 0.5 * top)
    if after.size == 0:
        return math.inf
    j = k + int(after[0])
    e0, e1, s0, s1 = e[j - 1], e[j], s[j - 1], s[j]
    e_half = e1 if s0 == s1 else e0 + (0.5 * top - s0) * (e1 - e0) / (s1 - s0)
    return float((e_half - e[k]) / e[k])


def crack_positions(table, grid) -> dict:
    """Main-crack positions at the lowest rate per size and the outer-tenth counts."""
    from scipy.stats import binomtest

    out = {"positions": {}, "rows": []}
    if "crack_position" not in table or grid.rates.size == 0:
        return out
    pos = np.asarray(table["crack_position"], float)
    total_k = total_n = 0
    for j, d in enumerate(grid.sizes):
        x = pos[list(grid.rows[0][j])]
        x = x[np.isfinite(x)]
        if not x.size:
            continue
        out["positions"][float(d)] = x
        k = int(np.sum((x < OUTER) | (x > 1 - OUTER)))
        total_k += k
        total_n += x.size
        p = binomtest(k, x.size, 2 * OUTER, alternative="greater").pvalue
        out["rows"].append([format_size(d), f"{k}/{x.size}", f"{2 * OUTER * x.size:.1f}",
                            f"{p:.2g}"])
    if total_n:
        p = binomtest(total_k, total_n, 2 * OUTER, alternative="greater").pvalue
        out["rows"].append(["all", f"{total_k}/{total_n}", f"{2 * OUTER * total_n:.1f}",
                            f"{p:.2g}"])
        out["total"] = (total_k, total_n, p)
    out["rate"] = float(grid.rates[0])
    # Over the whole grid: the outer-tenth share per rate, all sizes pooled.
    out["by_rate"] = []
    for i, r in enumerate(grid.rates):
        x = pos[[k for cell in grid.rows[i] for k in cell]]
        x = x[np.isfinite(x)]
        if x.size:
            k = int(np.sum((x < OUTER) | (x > 1 - OUTER)))
            p = binomtest(k, x.size, 2 * OUTER, alternative="greater").pvalue
            out["by_rate"].append([format_rate(r), f"{k}/{x.size}", f"{k / x.size:.0%}",
                                   f"{p:.2g}"])
    return out
