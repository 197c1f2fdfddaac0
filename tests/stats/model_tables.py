"""Strength tables drawn from the bundled model, shared by the statistics tests."""

from __future__ import annotations

import numpy as np
from ratescale.stats import example_model

#: The cells of :func:`write_model_table`.
SIZES_UM = (50, 100, 200, 400)
RATES = (1.0, 1e4)


def write_model_table(path, per_cell: int, seed: int = 3):
    """A CSV of ``per_cell`` strengths per (size, rate) cell drawn from the bundled model by
    its inverse cdf (uniforms in 0.02 … 0.98, so no draw lands in a far tail)."""
    model = example_model()
    rng = np.random.default_rng(seed)
    rows = ["size_um,rate_per_s,strength_MPa"]
    for rate in RATES:
        for size in SIZES_UM:
            strength = model.strength(size=size * 1e-6, rate=rate)
            for u in rng.uniform(0.02, 0.98, per_cell):
                rows.append(f"{size},{rate:g},{strength.ppf(u) / 1e6:.6f}")
    path.write_text("\n".join(rows) + "\n")
    return path
