"""Benchmark of the Gauss–Weibull random field (``ratescale.meso.fields``).

Random facet centroids in a D × D × 10 µm box with the facet counts of the paper's specimens
(spec §9: ≈ 450, 2000, 8200, 34000, 160000 facets for D = 50 … 800 µm). For each size: the
median wall time of the basis (grid + 1-D eigen-decompositions + truncation), of the EOLE
projection, of the transform, and of a whole ``sample`` call that builds its own basis.
Target (issue 3): the 800 µm field in ≤ 5 s on the 2-core machine.

Run: ``.venv/bin/python benchmarks/bench_fields.py`` → table + ``results/fields.json``.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from _common import median_time, save

from ratescale.meso import fields as F

CASES = [(50e-6, 450), (100e-6, 2000), (200e-6, 8200), (400e-6, 34000), (800e-6, 160000)]
THICKNESS = 10e-6


def main() -> int:
    spec2 = F.FieldSpec()
    F.marginal(spec2)  # the marginal is cached per spec: solve it once, outside the timings
    rows = []
    for dimension in (2, 3):
        spec = F.FieldSpec(dimension=dimension)
        for d, m in CASES:
            size = np.array([d, d, THICKNESS])
            x = np.random.default_rng(0).uniform(0, 1, (m, 3)) * size
            basis = F.field_basis(size, spec)
            g = F.gaussian_field(x, size, spec, np.random.default_rng(1), basis=basis)
            repeat = 5 if m < 50000 else 3
            t_basis = median_time(lambda: F.field_basis(size, spec), repeat=repeat)
            t_proj = median_time(
                lambda: F.gaussian_field(x, size, spec, np.random.default_rng(1), basis=basis),
                repeat=repeat,
            )
            t_tr = median_time(lambda: F.to_marginal(g, spec), repeat=repeat)
            t_all = median_time(
                lambda: F.sample(x, size, spec, np.random.default_rng(1)), repeat=repeat
            )
            used = [int(basis.modes[:, k].max()) + 1 for k in range(dimension)]
            rows.append(
                {
                    "dimension": dimension,
                    "size_um": d * 1e6,
                    "facets": m,
                    "grid": list(basis.grid_shape),
                    "modes": basis.n_modes,
                    "modes_per_axis": used,
                    "kept_fraction": basis.kept_fraction,
                    "basis_s": t_basis,
                    "projection_s": t_proj,
                    "transform_s": t_tr,
                    "sample_s": t_all,
                }
            )
            r = rows[-1]
            print(
                f"{dimension}D {r['size_um']:6.0f} µm {m:7d} facets grid {'x'.join(map(str, r['grid'])):>11}"
                f" modes {r['modes']:6d} (per axis {'x'.join(map(str, used))})"
                f"  basis {t_basis:7.4f} s  EOLE {t_proj:7.4f} s  transform {t_tr:7.4f} s"
                f"  sample {t_all:7.4f} s",
                flush=True,
            )
    two = [r for r in rows if r["dimension"] == 2]
    slope = np.polyfit(
        [math.log(r["facets"]) for r in two[2:]], [math.log(r["sample_s"]) for r in two[2:]], 1
    )[0]
    print(f"2D: log-log slope of sample time vs facets (200–800 µm): {slope:.2f}")
    path = save(
        "fields",
        {
            "note": "medians; 2-core machine shared with other engineers' tests (contention)",
            "rows": rows,
            "slope_sample_vs_facets_2d_200_800um": slope,
        },
    )
    print(f"wrote {path}")
    worst = max(r["sample_s"] for r in two if r["size_um"] == 800)
    return 0 if worst <= 5.0 else 1


if __name__ == "__main__":
    sys.exit(main())
