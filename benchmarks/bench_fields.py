"""Benchmark of the Gauss–Weibull random field (``ratescale.meso.fields``).

Random facet centroids in a D × D × 10 µm box with the facet counts of the paper's specimens
(spec §9: ≈ 450, 2000, 8200, 34000, 160000 facets for D = 50 … 800 µm). For each size: the
median wall time of the basis (grid + 1-D eigen-decompositions + truncation), of the EOLE
projection, of the transform, and of a whole ``sample`` call that builds its own basis.
Target: the 800 µm field in ≤ 5 s on the 2-core machine.

Run: ``.venv/bin/python benchmarks/bench_fields.py`` → table + ``results/fields.json``.
The script measures twice: with the BLAS threads of the calling environment, and in a child
process with ``OPENBLAS_NUM_THREADS=1`` (what ``campaign.runner`` sets for its workers).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np

from _common import median_time, save

from ratescale.meso import fields as F

CASES = [(50e-6, 450), (100e-6, 2000), (200e-6, 8200), (400e-6, 34000), (800e-6, 160000)]
THICKNESS = 10e-6


def measure() -> list[dict]:
    spec2 = F.FieldSpec()
    F.marginal(spec2)  # the marginal is cached per spec: solve it once, outside the timings
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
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
                    "blas_threads": threads,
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
                f"BLAS threads {threads:>7} {dimension}D {r['size_um']:4.0f} µm {m:6d} facets"
                f" grid {'x'.join(map(str, r['grid'])):>10} modes {r['modes']:5d}"
                f" ({'x'.join(map(str, used))})  basis {t_basis:.4f} s  EOLE {t_proj:.4f} s"
                f"  transform {t_tr:.4f} s  sample {t_all:.4f} s",
                flush=True,
            )
    return rows


def main() -> int:
    if os.environ.get("_BENCH_FIELDS_CHILD"):
        print("JSON " + json.dumps(measure()))
        return 0
    rows = measure()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", _BENCH_FIELDS_CHILD="1")
    child = subprocess.run(
        [sys.executable, __file__], env=env, capture_output=True, text=True, check=True
    )
    for line in child.stdout.splitlines():
        if line.startswith("JSON "):
            rows += json.loads(line[5:])
        else:
            print(line, flush=True)
    summary = {}
    for threads in sorted({r["blas_threads"] for r in rows}):
        two = [r for r in rows if r["dimension"] == 2 and r["blas_threads"] == threads]
        slope = np.polyfit(
            [math.log(r["facets"]) for r in two[2:]],
            [math.log(r["sample_s"]) for r in two[2:]],
            1,
        )[0]
        summary[threads] = slope
        print(f"BLAS threads {threads}: 2D log-log slope of sample time vs facets, 200–800 µm: "
              f"{slope:.2f}")
    path = save(
        "fields",
        {
            "note": "medians",
            "rows": rows,
            "slope_sample_vs_facets_2d_200_800um": summary,
        },
    )
    print(f"wrote {path}")
    worst = max(r["sample_s"] for r in rows if r["size_um"] == 800 and r["dimension"] == 2)
    return 0 if worst <= 5.0 else 1


if __name__ == "__main__":
    sys.exit(main())
