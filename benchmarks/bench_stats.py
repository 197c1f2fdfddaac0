"""Benchmark of the weakest-link statistics (targets: ≤ 5 ms per point, ≤ 1 s per
200-size curve).

Cold = fresh distribution objects and an empty graft-root cache (what an optimiser that
changes the model parameters sees); warm = repeated calls with the same parameters.
Prints a table and writes ``benchmarks/results/stats.json``. Timings are medians; the
machine is shared, so expect noise.
"""

from __future__ import annotations

import sys
import pathlib

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import median_time, save  # noqa: E402

from ratescale.stats import GraftedGaussWeibull, example_model  # noqa: E402
from ratescale.stats import weakest_link as wl  # noqa: E402


def main() -> int:
    model = example_model()
    sizes = np.geomspace(50e-6, 10e-3, 200)
    rows = []

    def point(size, rate):
        s = model.strength(size, rate)  # a fresh distribution: moments not yet cached
        return s.mean(), s.std()

    def cold(fn):
        def run():
            wl._grafted.cache_clear()
            fn()
        return run

    cases = [
        ("mean+std one point D=100um rate=1", lambda: point(1e-4, 1.0)),
        ("mean+std one point D=100um rate=1e4", lambda: point(1e-4, 1e4)),
        ("mean one point via model.mean", lambda: model.mean(1e-4, 2e4)),
        ("curve 200 sizes rate=1", lambda: model.mean_std(sizes, 1.0)),
        ("curve 200 sizes rate=1e4", lambda: model.mean_std(sizes, 1e4)),
        ("curve 200 sizes rate=3e4 (200 distinct RVEs)", lambda: model.mean_std(sizes, 3e4)),
        ("grid 200 sizes x 10 rates",
         lambda: model.mean_std(sizes[:, None], np.array(model.rate_functions.rate)[None, :])),
        ("GraftedGaussWeibull.from_moments",
         lambda: GraftedGaussWeibull.from_moments(mean=1, cov=0.2, m=30, p_gr=5e-4)),
    ]
    h = GraftedGaussWeibull.from_moments(mean=1, cov=0.2, m=30, p_gr=5e-4)
    z = np.random.default_rng(0).standard_normal(165_000)
    cases.append(("ppf_from_normal, 165k facets", lambda: h.ppf_from_normal(z)))
    for name, fn in cases:
        t_cold = median_time(cold(fn), repeat=7)
        t_warm = median_time(fn, repeat=7)
        rows.append({"case": name, "cold_s": t_cold, "warm_s": t_warm})
    print(f"{'case':<48} {'cold [ms]':>10} {'warm [ms]':>10}")
    for r in rows:
        print(f"{r['case']:<48} {r['cold_s'] * 1e3:10.3f} {r['warm_s'] * 1e3:10.3f}")
    out = save("stats", {"note": "medians of 7 runs",
                         "targets": {"point_s": 5e-3, "curve_200_s": 1.0}, "rows": rows})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
