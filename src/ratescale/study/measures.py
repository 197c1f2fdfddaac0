"""Measures of the realizations beyond the bootstrap statistics: the post-peak softening of a
curve (claim 3) and where the main crack forms, per size, with two-sided tests against uniform
positions (the document's departure from the paper's set-up).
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


#: Bins of the crack-position histogram (tenths of the length along x₁).
BINS = 10
#: Share of uniform positions in the two outer tenths (x₁/D < 0.1 or ≥ 0.9).
OUTER_SHARE = 2 * OUTER


def position_histogram(x, bins: int = BINS) -> np.ndarray:
    """Counts of the positions ``x`` (x₁/D in [0, 1]; NaN ignored) in ``bins`` equal bins:
    bin k holds k/bins ≤ x < (k + 1)/bins, the last one also x = 1."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    counts, _ = np.histogram(x, np.linspace(0.0, 1.0, bins + 1))
    return counts.astype(int)


def uniformity_tests(counts) -> dict:
    """Two-sided tests of a histogram of positions against uniform positions.

    * the outer bins (the first and the last: next to the loaded faces) hold k of n, against
      the share 2/bins that uniform positions give: exact two-sided binomial test
      (:func:`scipy.stats.binomtest`, the p-value summing every outcome no more likely than
      k), with the direction of the departure ("more" or "fewer" than expected);
    * every bin against n/bins: Pearson's chi-square with bins − 1 degrees of freedom.

    Returns {"n", "outer", "expected_outer", "share", "p_outer", "direction", "chi2",
    "p_chi2"} (p NaN for an empty histogram).
    """
    from scipy.stats import binomtest, chisquare

    counts = np.asarray(counts, dtype=int)
    n = int(counts.sum())
    bins = counts.size
    share = 2.0 / bins
    k = int(counts[0] + counts[-1])
    if n == 0:
        return {"n": 0, "outer": 0, "expected_outer": 0.0, "share": share,
                "p_outer": math.nan, "direction": "–", "chi2": math.nan, "p_chi2": math.nan}
    chi2 = chisquare(counts)
    expected = share * n
    return {"n": n, "outer": k, "expected_outer": expected, "share": share,
            "p_outer": float(binomtest(k, n, share, alternative="two-sided").pvalue),
            "direction": "more" if k > expected else ("fewer" if k < expected else "as many"),
            "chi2": float(chi2.statistic), "p_chi2": float(chi2.pvalue)}


def crack_positions(table, grid) -> dict:
    """Main-crack positions per size: at the lowest rate, pooled over every rate, and per
    (rate, size) cell, each with its histogram over the tenths of x₁/D and the two-sided
    tests of :func:`uniformity_tests`.

    Returns {"rate": the lowest rate, "sizes": [...], "lowest": {size: (histogram, tests)},
    "pooled": {size: (histogram, tests)}, "cells": [[tests per size] per rate],
    "positions": {size: positions at the lowest rate}, "rows": the Markdown rows of the
    per-size table}; no "rows" where no record has a crack position."""
    out = {"positions": {}, "lowest": {}, "pooled": {}, "cells": [], "sizes": []}
    if "crack_position" not in table or grid.rates.size == 0:
        return out
    pos = np.asarray(table["crack_position"], float)
    rows = []
    for j, d in enumerate(grid.sizes):
        low = pos[list(grid.rows[0][j])]
        low = low[np.isfinite(low)]
        every = pos[[k for i in range(grid.rates.size) for k in grid.rows[i][j]]]
        every = every[np.isfinite(every)]
        if not every.size:
            continue
        key = float(d)
        out["sizes"].append(key)
        out["positions"][key] = low
        h_low, h_all = position_histogram(low), position_histogram(every)
        t_low, t_all = uniformity_tests(h_low), uniformity_tests(h_all)
        out["lowest"][key] = (h_low, t_low)
        out["pooled"][key] = (h_all, t_all)
        for label, h, t in ((format_rate(grid.rates[0]), h_low, t_low),
                            ("all rates", h_all, t_all)):
            rows.append([format_size(d), label, " ".join(str(int(c)) for c in h),
                         _outer_text(t), _p_text(t["p_outer"]), _p_text(t["p_chi2"])])
    if not out["sizes"]:
        return out
    for i in range(grid.rates.size):
        row = []
        for j in range(grid.sizes.size):
            x = pos[list(grid.rows[i][j])]
            row.append(uniformity_tests(position_histogram(x)))
        out["cells"].append(row)
    out["rows"] = rows
    out["rate"] = float(grid.rates[0])
    return out


def _outer_text(t: dict) -> str:
    if not t["n"]:
        return "–"
    return f"{t['outer']}/{t['n']} ({t['outer'] / t['n']:.0%}; expected {t['expected_outer']:.1f})"


def _p_text(p: float) -> str:
    return "–" if not np.isfinite(p) else f"{p:.2g}"
