"""Curve thinning of compact campaign records and the execution order in rounds."""

from __future__ import annotations

import numpy as np
import pytest

from ratescale.campaign.tasks import Task, in_rounds, thin_curves, thin_indices


def _softening_curve(m: int = 5000):
    """Linear rise to a peak, then a drop at nearly constant strain (a snap-back), then a tail."""
    rise = np.linspace(0.0, 1.0, m // 2)
    drop = np.linspace(1.0, 0.2, m // 4)
    tail = np.linspace(0.2, 0.1, m - m // 2 - m // 4)
    stress = np.concatenate([rise, drop, tail])
    strain = np.concatenate([rise, 1.0 + 1e-4 * np.linspace(0, 1, m // 4),
                             np.linspace(1.0001, 1.5, tail.size)])
    return strain, stress


def test_thinning_keeps_ends_and_peak_and_spreads_along_the_arc():
    strain, stress = _softening_curve()
    idx = thin_indices(strain, stress, 60)
    assert idx.size <= 60 and idx[0] == 0 and idx[-1] == strain.size - 1
    assert np.argmax(stress) in idx
    assert np.all(np.diff(idx) > 0)
    # The drop at constant strain is ~0.8 of the normalised arc length 2.8 (rise 1.41, drop 0.8,
    # tail 1.0): even spacing puts ~60·0.8/3.2 ≈ 15 points on it, strain alone would put ~0.
    on_drop = np.sum((stress[idx] < 1.0) & (stress[idx] > 0.2) & (strain[idx] < 1.0002))
    assert on_drop >= 10
    # Every full point lies within one arc-length spacing of the thinned polyline: the
    # interpolation error in stress along the rise and the tail is below the spacing 3.2/59.
    rows = (strain < 1.0) | (strain > 1.0002)
    interp = np.interp(strain[rows], strain[idx], stress[idx])
    assert np.max(np.abs(interp - stress[rows])) < 3.2 / 59


def test_short_curves_and_other_columns():
    assert np.array_equal(thin_indices(np.arange(5.0), np.arange(5.0), 10), np.arange(5))
    with pytest.raises(ValueError):
        thin_indices(np.arange(5.0), np.arange(5.0), 2)
    strain, stress = _softening_curve(1000)
    out = thin_curves({"strain": strain, "stress_pa": stress, "time_s": strain * 2}, 50)
    assert {v.dtype for v in out.values()} == {np.dtype(np.float32)}
    np.testing.assert_array_equal(out["time_s"], (out["strain"].astype(float) * 2).astype(np.float32))
    # No stress–strain pair: evenly spaced rows.
    assert thin_curves({"a": np.arange(101.0)}, 11)["a"].tolist() == list(range(0, 101, 10))
    full = thin_curves({"a": np.arange(100.0)}, 0)["a"]
    assert full.dtype == np.float64 and full.size == 100


def test_rounds_fill_every_cell_before_the_next_realization():
    tasks = [Task(f"t{i}{j}{k}", i, j, k, size, rate, 0, False)
             for i, size in enumerate((50e-6, 800e-6)) for j, rate in enumerate((1.0, 1e4))
             for k in range(3)]
    order = in_rounds(tasks)
    assert [t.realization for t in order] == [0] * 4 + [1] * 4 + [2] * 4
    # Within a round: largest specimen first, then the lower rate.
    assert [(t.size_m, t.rate_per_s) for t in order[:4]] == [
        (800e-6, 1.0), (800e-6, 1e4), (50e-6, 1.0), (50e-6, 1e4)]
