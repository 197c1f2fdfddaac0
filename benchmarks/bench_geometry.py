"""Benchmark of ``meso.geometry.generate``: wall time and peak memory from 50 um to 800 um.

Specimens D x D x 10 um with l_min = 6 um (the paper's). For each size: the median wall time
of ``generate`` in this process (after one warm-up, which also loads the numba cache), and the
peak resident memory of a fresh subprocess that imports the package and generates one
specimen (``ru_maxrss``; the import baseline is measured the same way and reported apart).
Prints a table, the log-log slope of time against bodies, and writes
``benchmarks/results/geometry.json``.

    .venv/bin/python benchmarks/bench_geometry.py [--quick]
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from _common import median_time, save

SIZES_UM = (50, 100, 200, 400, 800)
REPEATS = {50: 5, 100: 5, 200: 5, 400: 3, 800: 3}

_CHILD = """
import resource, sys, numpy as np
from ratescale.meso.geometry import generate
D = float(sys.argv[1]) * 1e-6
if D > 0:
    generate((D, D, 10e-6), 6e-6, np.random.default_rng(0))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def peak_rss(size_um: float) -> int:
    """Peak resident bytes of a subprocess generating one specimen (0: imports only)."""
    out = subprocess.run([sys.executable, "-c", _CHILD, str(size_um)], check=True,
                         capture_output=True, text=True).stdout
    return int(out.split()[-1])


def main(argv: list[str]) -> int:
    from ratescale.meso.geometry import generate

    sizes = SIZES_UM[:3] if "--quick" in argv else SIZES_UM
    generate((50e-6, 50e-6, 10e-6), 6e-6, np.random.default_rng(0))  # numba cache, imports
    base = peak_rss(0)
    rows = []
    print(f"{'D (um)':>7} {'bodies':>7} {'facets':>8} {'density (um^-3)':>16} "
          f"{'median (s)':>11} {'peak RSS (MB)':>14} {'above import (MB)':>18}")
    for d in sizes:
        size = (d * 1e-6, d * 1e-6, 10e-6)
        seeds = iter(range(1000))
        meso = generate(size, 6e-6, np.random.default_rng(0))
        t = median_time(lambda: generate(size, 6e-6, np.random.default_rng(next(seeds))),
                        repeat=REPEATS[d], warmup=0)
        rss = peak_rss(d)
        row = {"size_um": d, "bodies": meso.n_bodies, "facets": meso.n_facets,
               "density_um3": meso.generation["nucleus_density"] * 1e-18,
               "median_s": t, "repeats": REPEATS[d], "peak_rss_bytes": rss,
               "peak_above_import_bytes": rss - base}
        rows.append(row)
        print(f"{d:7d} {row['bodies']:7d} {row['facets']:8d} {row['density_um3']:16.5f} "
              f"{t:11.2f} {rss / 1e6:14.0f} {(rss - base) / 1e6:18.0f}", flush=True)
    b = np.log([r["bodies"] for r in rows])
    s = np.log([r["median_s"] for r in rows])
    slope_all = float(np.polyfit(b, s, 1)[0])
    slope_large = float(np.polyfit(b[-3:], s[-3:], 1)[0]) if len(rows) >= 3 else slope_all
    print(f"log-log slope of time vs bodies: {slope_all:.2f} (all sizes), "
          f"{slope_large:.2f} (three largest)")
    print(f"import baseline RSS {base / 1e6:.0f} MB; load average {os.getloadavg()[0]:.2f}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}")
    path = save("geometry", {"l_min_um": 6, "thickness_um": 10, "rows": rows,
                             "import_rss_bytes": base, "slope_all": slope_all,
                             "slope_three_largest": slope_large,
                             "targets": {"800um_time_s": 20, "800um_peak_bytes": 2e9},
                             "note": "medians"})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
