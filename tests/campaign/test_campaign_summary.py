"""Per-cell statistics: closed forms, coverage of the intervals, grouping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from ratescale.campaign.summary import cell_statistics, summarize
from ratescale.errors import InputError


def test_matches_textbook_formulas():
    x = np.random.default_rng(0).normal(100.0, 7.0, 23)
    n, mean, s = x.size, x.mean(), x.std(ddof=1)
    r = cell_statistics(x, 0.9)
    assert r["count"] == n and r["mean"] == pytest.approx(mean) and r["std"] == pytest.approx(s)
    assert r["cov"] == pytest.approx(s / mean)
    half = stats.t.ppf(0.95, n - 1) * s / math.sqrt(n)
    assert (r["mean_ci_low"], r["mean_ci_high"]) == pytest.approx((mean - half, mean + half))
    lo, hi = s * np.sqrt((n - 1) / stats.chi2.ppf([0.95, 0.05], n - 1))
    assert (r["std_ci_low"], r["std_ci_high"]) == pytest.approx((lo, hi))


def test_interval_coverage_monte_carlo():
    # 4000 normal samples of n = 8: the coverage estimate of a 95 % interval has sd
    # sqrt(0.95·0.05/4000) = 0.0034; a 4.5 sd band fails with probability < 1e-5.
    rng = np.random.default_rng(42)
    hits_mean = hits_std = 0
    trials = 4000
    for _ in range(trials):
        r = cell_statistics(rng.normal(3.0, 2.0, 8))
        hits_mean += r["mean_ci_low"] <= 3.0 <= r["mean_ci_high"]
        hits_std += r["std_ci_low"] <= 2.0 <= r["std_ci_high"]
    band = 4.5 * math.sqrt(0.95 * 0.05 / trials)
    assert abs(hits_mean / trials - 0.95) < band
    assert abs(hits_std / trials - 0.95) < band


def test_small_samples_and_nan():
    assert cell_statistics([]) ["count"] == 0 and math.isnan(cell_statistics([])["mean"])
    one = cell_statistics([5.0, np.nan])
    assert one["count"] == 1 and one["mean"] == 5.0 and math.isnan(one["std"])
    with pytest.raises(InputError, match="confidence"):
        cell_statistics([1.0, 2.0], confidence=1.5)


def test_summarize_groups_cells_and_ignores_failures():
    table = {
        "size_m": np.array([1e-4, 1e-4, 5e-5, 5e-5, 5e-5, 1e-4]),
        "rate_per_s": np.array([1.0, 1.0, 1.0, 1.0, 10.0, 1.0]),
        "status": np.array(["done", "done", "done", "failed", "done", "done"]),
        "nominal_strength_pa": np.array([1.0, 2.0, 3.0, np.nan, 4.0, 6.0]),
    }
    s = summarize(table)
    np.testing.assert_array_equal(s["size_m"], [5e-5, 5e-5, 1e-4])
    np.testing.assert_array_equal(s["rate_per_s"], [1.0, 10.0, 1.0])
    np.testing.assert_array_equal(s["count"], [1, 1, 3])
    np.testing.assert_array_equal(s["n_failed"], [1, 0, 0])
    assert s["mean"][2] == pytest.approx(3.0) and s["std"][2] == pytest.approx(np.std([1, 2, 6], ddof=1))
    with pytest.raises(InputError, match="no column 'x'"):
        summarize(table, value="x")


def test_summarize_with_only_failures():
    table = {"size_m": np.array([1e-4]), "rate_per_s": np.array([1.0]),
             "status": np.array(["failed"])}
    s = summarize(table)
    assert s["count"].tolist() == [0] and s["n_failed"].tolist() == [1]


def test_remaining_cost_uses_each_cells_median():
    from ratescale.campaign.summary import remaining_cost

    table = {"size_m": np.array([1.0, 1.0, 1.0, 2.0]), "rate_per_s": np.array([1.0] * 4),
             "status": np.array(["done", "done", "failed", "done"]),
             "task_cpu_s": np.array([10.0, 30.0, 99.0, 5.0])}
    rows = [{"size_m": 1.0, "rate_per_s": 1.0, "remaining": 3},
            {"size_m": 2.0, "rate_per_s": 1.0, "remaining": 0},
            {"size_m": 3.0, "rate_per_s": 1.0, "remaining": 4}]
    cost = remaining_cost(table, rows)
    # spent: the finished tasks only; remaining: 3 × median(10, 30) = 60, the empty cell apart
    assert cost == {"spent_cpu_s": 45.0, "remaining_cpu_s": 60.0, "cells_unestimated": 1,
                    "tasks_unestimated": 4}
