"""Statistics of a campaign's results per (size, rate) cell; pure functions, no I/O.

For a cell with n finished realizations x_1..x_n (normally sigma_N in Pa):

* mean  x̄ and sample standard deviation s (ddof = 1), CoV = s / x̄;
* confidence interval of the mean (Student t):  x̄ ± t_{(1+c)/2, n-1} s / √n;
* confidence interval of the standard deviation (chi-square, normal sample):
  [ s √((n-1)/χ²_{(1+c)/2, n-1}),  s √((n-1)/χ²_{(1-c)/2, n-1}) ].

Both intervals are exact for normal data; for the mildly skewed strength distributions of a
campaign they are the usual approximations (the t interval is robust, the chi-square interval
less so, see ``docs/decisions/campaign.md``).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from ratescale.errors import InputError

#: Keys of :func:`cell_statistics`, in order.
STAT_KEYS = ("count", "mean", "std", "cov", "mean_ci_low", "mean_ci_high", "std_ci_low",
             "std_ci_high")


def cell_statistics(values: np.ndarray, confidence: float = 0.95) -> dict[str, float]:
    """Count, mean, std, CoV and confidence intervals of one sample.

    Parameters
    ----------
    values : ndarray, shape (n,)
        Finite sample values (NaN entries are ignored).
    confidence : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    dict
        :data:`STAT_KEYS`; quantities that need n >= 2 (std, CoV, intervals) are NaN below.
    """
    if not 0.0 < confidence < 1.0:
        raise InputError(f"confidence = {confidence!r} must lie in (0, 1)")
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    n = x.size
    out = dict.fromkeys(STAT_KEYS, math.nan)
    out["count"] = float(n)
    if n == 0:
        return out
    mean = float(np.mean(x))
    out["mean"] = mean
    if n < 2:
        return out
    std = float(np.std(x, ddof=1))
    out["std"] = std
    out["cov"] = std / mean if mean != 0 else math.nan
    # scipy.special, not scipy.stats: same quantiles, a fraction of the import time.
    from scipy.special import chdtri, stdtrit

    upper_q = 0.5 * (1.0 + confidence)
    half = float(stdtrit(n - 1, upper_q)) * std / math.sqrt(n)
    out["mean_ci_low"], out["mean_ci_high"] = mean - half, mean + half
    # chdtri(df, p) is the chi-square quantile of upper tail p, i.e. chi2.ppf(1 - p).
    out["std_ci_low"] = std * math.sqrt((n - 1) / float(chdtri(n - 1, 1.0 - upper_q)))
    out["std_ci_high"] = std * math.sqrt((n - 1) / float(chdtri(n - 1, upper_q)))
    return out


def summarize(table: Mapping[str, np.ndarray], value: str = "nominal_strength_pa",
              confidence: float = 0.95) -> dict[str, np.ndarray]:
    """Per-(size, rate) statistics of column ``value`` over the finished rows of ``table``.

    Parameters
    ----------
    table : Mapping of str to ndarray
        As returned by :meth:`ratescale.campaign.store.Store.table`: needs ``size_m``,
        ``rate_per_s``, ``status`` and ``value``; rows whose status is not ``"done"`` are
        ignored.
    value : str
        The column to summarise.
    confidence : float
        Two-sided level of the intervals.

    Returns
    -------
    dict of str to ndarray, each shape (n_cells,)
        ``size_m``, ``rate_per_s``, then :data:`STAT_KEYS`; cells sorted by size then rate;
        only cells with at least one row (done or failed) appear; ``n_failed`` counts the
        failed rows of the cell.
    """
    for key in ("size_m", "rate_per_s", "status"):
        if key not in table:
            raise InputError(f"table has no column {key!r}; columns: {', '.join(table)}")
    sizes = np.asarray(table["size_m"], dtype=float)
    rates = np.asarray(table["rate_per_s"], dtype=float)
    status = np.asarray(table["status"])
    if value in table:
        column = np.asarray(table[value], dtype=float)
    elif np.any(status == "done"):
        raise InputError(f"table has no column {value!r}; columns: {', '.join(table)}")
    else:  # only failures so far: every cell has count 0
        column = np.full(sizes.shape, np.nan)
    out: dict[str, list] = {"size_m": [], "rate_per_s": [], **{k: [] for k in STAT_KEYS},
                            "n_failed": []}
    for size, rate in sorted(set(zip(sizes.tolist(), rates.tolist()))):
        in_cell = (sizes == size) & (rates == rate)
        row = cell_statistics(column[in_cell & (status == "done")], confidence)
        out["size_m"].append(size)
        out["rate_per_s"].append(rate)
        for k in STAT_KEYS:
            out[k].append(row[k])
        out["n_failed"].append(float(np.count_nonzero(in_cell & (status == "failed"))))
    result = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    result["count"] = result["count"].astype(np.int64)
    result["n_failed"] = result["n_failed"].astype(np.int64)
    return result


def remaining_cost(table: Mapping[str, np.ndarray], status_rows: list[dict]) -> dict[str, float]:
    """CPU time spent and an estimate of what the remaining tasks need.

    Each cell's remaining tasks are costed at the median ``task_cpu_s`` of its finished ones;
    a cell with none finished yet is left out of the estimate and counted in
    ``cells_unestimated``.

    Parameters
    ----------
    table : Mapping of str to ndarray
        :meth:`Store.table` (``size_m``, ``rate_per_s``, ``status``, ``task_cpu_s``).
    status_rows : list of dict
        :meth:`Store.status`: ``size_m``, ``rate_per_s``, ``remaining`` per cell.

    Returns
    -------
    dict
        ``spent_cpu_s``, ``remaining_cpu_s`` (estimate), ``cells_unestimated``,
        ``tasks_unestimated``.
    """
    sizes = np.asarray(table.get("size_m", []), dtype=float)
    rates = np.asarray(table.get("rate_per_s", []), dtype=float)
    done = np.asarray(table.get("status", []), dtype=str) == "done"
    cpu = np.asarray(table.get("task_cpu_s", []), dtype=float)
    spent = float(np.nansum(cpu[done])) if done.size else 0.0
    remaining, cells, tasks = 0.0, 0, 0
    for row in status_rows:
        if not row["remaining"]:
            continue
        here = (done & np.isclose(sizes, row["size_m"], rtol=1e-6, atol=0.0)
                & np.isclose(rates, row["rate_per_s"], rtol=1e-6, atol=0.0))
        finite = cpu[here][np.isfinite(cpu[here])]
        if finite.size:
            remaining += float(np.median(finite)) * row["remaining"]
        else:
            cells += 1
            tasks += int(row["remaining"])
    return {"spent_cpu_s": spent, "remaining_cpu_s": remaining, "cells_unestimated": cells,
            "tasks_unestimated": tasks}
