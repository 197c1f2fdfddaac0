"""Synthetic strength tables drawn from a joint model, shared by the joint-fit tests."""

from __future__ import annotations

import numpy as np

from ratescale.stats.strength_table import StrengthTable


def sample_table(model, sizes, rates, count: int = 40, seed: int = 7) -> StrengthTable:
    """``count`` strengths per (size, rate) cell drawn from ``model``'s cell distributions."""
    rng = np.random.default_rng(seed)
    size, rate, strength = [], [], []
    for r in rates:
        cd = model.cell(np.array(sizes), r)
        for j, d in enumerate(sizes):
            x = cd.sample(j, count, rng)
            size += [d] * x.size
            rate += [r] * x.size
            strength += list(x)
    return StrengthTable.from_arrays(size, rate, strength)
