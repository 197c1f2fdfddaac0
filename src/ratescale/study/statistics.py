"""The statistics the claims are tested with: the realizations arranged by cell, the stratified
bootstrap, log–log size slopes with their intervals, rank correlations, the grid's completeness.

Intervals: a cell mean has the Student-t interval (``campaign.summary.cell_statistics``);
every statistic built from several cells (a log-log slope over the sizes, a ratio of two
cells) has the percentile interval of a stratified bootstrap: each cell's realizations are
resampled with replacement, independently of the other cells (cells are independent
simulations), ``BOOTSTRAP`` times with a fixed seed.

Pure numerics (no files, no plots).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


#: Bootstrap replicates of the multi-cell statistics, and their seed (results reproducible).
BOOTSTRAP = 2000
BOOTSTRAP_SEED = 20180521
#: A cell with fewer finished realizations is "thin" (too few for a reliable std: its 95 %
#: interval at 30 runs from 0.80 to 1.34 times the estimate).
THIN = 30
#: Fewest realizations of a cell for it to enter a statistic over several cells (the
#: calibration's ``min_realizations``): with two or three, most bootstrap resamples of a
#: std repeat one value and give 0.
MIN_CELL = 5


@dataclass(frozen=True)
class Grid:
    """The finished realizations arranged by cell: ``rows[i][j]`` are the table rows of rate
    ``rates[i]`` and size ``sizes[j]``."""

    sizes: np.ndarray
    rates: np.ndarray
    rows: tuple

    def count(self) -> np.ndarray:
        return np.array([[len(r) for r in row] for row in self.rows])


def grid_of(table: dict, sizes=None, rates=None) -> Grid:
    """Arrange the table's finished rows (status ``done``, finite σ_N) by (rate, size)."""
    status = np.asarray(table["status"]).astype(str)
    sigma = np.asarray(table.get("nominal_strength_pa", np.full(status.size, np.nan)), float)
    ok = (status == "done") & np.isfinite(sigma)
    d = np.asarray(table["size_m"], dtype=float)
    r = np.asarray(table["rate_per_s"], dtype=float)
    sizes = np.unique(d[ok]) if sizes is None else np.asarray(sizes, dtype=float)
    rates = np.unique(r[ok]) if rates is None else np.asarray(rates, dtype=float)
    same = lambda a, b: np.isclose(a, b, rtol=1e-6, atol=0.0)  # noqa: E731  (as Store._cell)
    rows = tuple(tuple(np.flatnonzero(ok & same(r, rate) & same(d, size)) for size in sizes)
                 for rate in rates)
    return Grid(sizes=sizes, rates=rates, rows=rows)


def boot_indices(grid: Grid, rng) -> list:
    """Per cell, B resamples (B, n) of positions 0..n-1 (empty where n = 0)."""
    return [[rng.integers(0, len(rows), size=(BOOTSTRAP, len(rows))) if len(rows) else None
             for rows in row] for row in grid.rows]


def cell_values(grid: Grid, column: np.ndarray):
    return [[np.asarray(column, dtype=float)[list(rows)] for rows in row] for row in grid.rows]


def statistic(values, boot, stat):
    """(R, S) statistic of each cell and (B, R, S) of the bootstrap replicates; NaN for cells
    with fewer than ``MIN_CELL`` realizations."""
    R = len(values)
    S = len(values[0]) if R else 0
    point = np.full((R, S), np.nan)
    reps = np.full((BOOTSTRAP, R, S), np.nan)
    for i in range(R):
        for j in range(S):
            x = values[i][j]
            if x.size >= MIN_CELL:
                point[i, j] = stat(x[None, :])[0]
                reps[:, i, j] = stat(x[boot[i][j]])
    return point, reps


def nanmean_of(a):
    with np.errstate(invalid="ignore"):
        return np.nanmean(a, axis=1) if np.isfinite(a).any() else np.full(a.shape[0], np.nan)


def mean_of(a):
    return np.mean(a, axis=1)


def std_of(a):
    return np.std(a, axis=1, ddof=1)


def median_of(a):
    """Median over the realizations, +inf (censored runs) kept: a cell where half or more
    never fell to half the peak has an infinite median, which no slope uses."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(a, axis=1)


def loglog_slope(sizes, values) -> np.ndarray:
    """Least-squares slope of ln(values) on ln(sizes) along the last axis (NaN-aware: the
    points with a finite positive value; NaN with fewer than two)."""
    x = np.log(np.asarray(sizes, dtype=float))
    y = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        ly = np.where(y > 0, np.log(np.where(y > 0, y, 1.0)), np.nan)
    ok = np.isfinite(ly)
    n = ok.sum(axis=-1)
    xs = np.where(ok, x, 0.0)
    mx = xs.sum(axis=-1) / np.maximum(n, 1)
    my = np.where(ok, ly, 0.0).sum(axis=-1) / np.maximum(n, 1)
    dx = np.where(ok, x - mx[..., None], 0.0)
    dy = np.where(ok, ly - my[..., None], 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (dx * dy).sum(axis=-1) / (dx * dx).sum(axis=-1)
    return np.where(n >= 2, slope, np.nan)


def interval(reps: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    import warnings

    # Order statistics, not interpolation: a replicate of +inf (a ratio over a resampled std
    # of 0) gives an unbounded end instead of inf − inf = NaN.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return (np.nanquantile(reps, 0.025, axis=axis, method="lower"),
                np.nanquantile(reps, 0.975, axis=axis, method="higher"))


def slope_interval(sizes, point: np.ndarray, reps: np.ndarray):
    """Log–log size slope per rate of ``point`` (R, S) and its 95 % bootstrap interval from
    ``reps`` (B, R, S).

    A replicate counts only where it has every size the point estimate has (a resample whose
    std is 0 or median infinite would otherwise be fitted over fewer sizes than the slope it
    is meant to vary); with fewer than half the replicates valid the interval is NaN.
    """
    slope = loglog_slope(sizes, point)
    with np.errstate(invalid="ignore", divide="ignore"):
        usable = np.isfinite(point) & (point > 0)
        valid = np.all(~usable[None] | (np.isfinite(reps) & (reps > 0)), axis=-1)
    rep_slopes = np.where(valid, loglog_slope(sizes, np.where(usable[None], reps, np.nan)),
                          np.nan)
    lo, hi = interval(rep_slopes)
    enough = valid.mean(axis=0) >= 0.5
    return slope, np.where(enough, lo, np.nan), np.where(enough, hi, np.nan)


def holds(value: float, lo: float, hi: float, half_width: float) -> bool:
    """The interval holds ``value`` and is narrow enough to say so."""
    return bool(np.isfinite(lo) and lo <= value <= hi and (hi - lo) / 2 <= half_width)


def spearman(x, y) -> float:
    """Spearman rank correlation of the finite pairs: the sign of the change for two (±1, 0),
    NaN for fewer."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return math.nan
    if ok.sum() == 2:
        (x0, x1), (y0, y1) = x[ok], y[ok]
        return float(np.sign((x1 - x0) * (y1 - y0)))
    from scipy.stats import spearmanr

    return float(spearmanr(x[ok], y[ok]).statistic)


def completeness(table: dict, sizes, rates, expected: int) -> dict:
    """Counts per cell and the cells that are missing (none finished) or thin (< ``THIN``,
    or fewer than ``expected`` when that is smaller), and the failures."""
    grid = grid_of(table, sizes, rates)
    count = grid.count()
    bar = min(THIN, expected)
    status = np.asarray(table["status"]).astype(str) if len(table.get("status", ())) else []
    failed = int(np.sum(status == "failed")) if len(status) else 0
    missing = [(float(r), float(d)) for i, r in enumerate(grid.rates)
               for j, d in enumerate(grid.sizes) if count[i, j] == 0]
    thin = [(float(r), float(d), int(count[i, j])) for i, r in enumerate(grid.rates)
            for j, d in enumerate(grid.sizes) if 0 < count[i, j] < bar]
    return {"count": count, "missing": missing, "thin": thin, "failed": failed,
            "expected": expected, "sizes": grid.sizes, "rates": grid.rates}
