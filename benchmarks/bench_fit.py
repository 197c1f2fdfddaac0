"""Wall time of the calibration on a paper-sized synthetic table.

5 sizes (50-800 um) x 10 rates (the paper's, 1 to 2e5 /s) x 70 realizations, sampled from an
illustrative model with the statistics module. Wall times:

* the mean-curve fit alone (the paper's procedure; median of 3),
* the maximum-likelihood point fit (no uncertainty: ``bootstrap=0``, 2 Laplace draws, no
  widening; median of 3),
* the default ``FitOptions`` (ML, 20 bootstrap resamples, widened draws: what ``ratescale fit``
  runs; one run),
* ``bootstrap=0`` (ML, 200 draws of the observed-information uncertainty, widened; one run).

The table also reports how well the fit recovers the generating model's mean and std curves.
Run: ``.venv/bin/python benchmarks/bench_fit.py``.
"""

from __future__ import annotations

import time

import numpy as np

from _common import median_time, save

from ratescale.stats import calibrate as cal
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.strength_table import StrengthTable
from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

SIZES = np.array([50, 100, 200, 400, 800]) * 1e-6
RATES = [1.0, 1e3, 2.5e3, 5e3, 7.5e3, 1e4, 3e4, 5e4, 1e5, 2e5]
TRUTH = RateDependentWeakestLink(
    StaticRVE(l0=50e-6, m=30.0, p_gr=5e-4, mu=130e6, delta=26e6),
    RateFunctions(rate=RATES,
                  l0=[50e-6, 50e-6, 52e-6, 55e-6, 58e-6, 60e-6, 80e-6, 120e-6, 1e3, 1e3],
                  f=[1, 1.02, 1.05, 1.1, 1.15, 1.2, 1.2, 1.2, 1.2, 1.2],
                  g=[1, 0.9, 0.8, 0.6, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5],
                  p=[1, 1.05, 1.1, 1.2, 1.25, 1.3, 1.5, 1.7, 2.0, 2.4],
                  q=[1, 0.99, 0.98, 0.96, 0.94, 0.92, 0.9, 0.88, 0.85, 0.84]))


def table(n=70, seed=1) -> StrengthTable:
    rng = np.random.default_rng(seed)
    rows = [np.c_[np.full(n, d), np.full(n, r), TRUTH.strength(d, r).sample(size=n, rng=rng)]
            for r in RATES for d in SIZES]
    a = np.vstack(rows)
    return StrengthTable.from_arrays(a[:, 0], a[:, 1], a[:, 2])


def main() -> None:
    t = table()
    mean_only = FitOptions(maximum_likelihood=False)
    point_ml = FitOptions(bootstrap=0, covariance_draws=2, widen=False)
    laplace = FitOptions(bootstrap=0)
    t_mean = median_time(lambda: cal.fit_table(t, mean_only), repeat=3, warmup=1)
    t_ml = median_time(lambda: cal.fit_table(t, point_ml, rng=np.random.default_rng(0)),
                       repeat=3, warmup=0)

    def once(options):
        start = time.perf_counter()
        result = cal.fit_table(t, options, rng=np.random.default_rng(0))
        return result, time.perf_counter() - start

    res, t_default = once(FitOptions())
    _, t_laplace = once(laplace)
    mean_err, std_err = [], []
    for rf in res.rate_fits:
        m, s = TRUTH.mean_std(rf.sizes, rf.rate)
        mean_err.append(np.max(np.abs(rf.model_mean - m) / rf.se))
        std_err.append(np.sqrt(np.mean(((rf.model_std - s) / s) ** 2)))
    print("calibration, 5 sizes x 10 rates x 70 realizations (3500 rows)")
    print(f"{'step':<46}{'wall (s)':>10}")
    print(f"{'mean-curve fit (paper), median of 3':<46}{t_mean:>10.2f}")
    print(f"{'ML point fit, median of 3':<46}{t_ml:>10.2f}")
    print(f"{'defaults: ML + 20 bootstrap resamples, widened':<46}{t_default:>10.1f}")
    print(f"{'bootstrap 0: ML + 200 Laplace draws, widened':<46}{t_laplace:>10.1f}")
    print("\nrecovery of the generating model, per rate:")
    print(f"{'rate (1/s)':>10} {'max |mean err|/SE':>18} {'RMS rel err std':>16}  fixed")
    for rf, me, se in zip(res.rate_fits, mean_err, std_err):
        print(f"{rf.rate:>10g} {me:>18.2f} {se:>16.1%}  {', '.join(sorted(rf.fixed))}")
    path = save("fit", {"rows": len(t), "sizes": len(SIZES), "rates": len(RATES),
                        "mean_fit_s": t_mean, "ml_point_fit_s": t_ml,
                        "default_fit_s": t_default, "laplace_fit_s": t_laplace,
                        "max_mean_error_over_se": [float(x) for x in mean_err],
                        "std_rms_relative_error": [float(x) for x in std_err]})
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
