"""Wall time of ``ratescale fit TABLE --parameters ml`` on a large synthetic strength table.

N rows (default 1e5) in 16 cells: 4 sizes (50-400 um) x 4 rates (1 to 1e5 /s), N/16
specimens per cell, sampled with a fixed seed from a known model (:data:`TRUTH`). Type-I
censoring: at each rate a specimen stronger than the 92nd percentile of that rate's sample is
recorded at that stress, unbroken (about 8 % of the rows, mostly the small sizes). The table is
written as a CSV and fitted as the CLI does (:func:`ratescale.cli.fit.run_fit` with
``parameters="ml"`` and the defaults: ML fit, 20 bootstrap resamples, widened draws, the model
file and the fit report written). Reports the median of ``--repeat`` (3) wall times, the
machine, the CPU time (on a shared machine the steadier number), and how far the fitted
parameters of the repeats lie apart; writes ``results/ml_fit_<UTC date>.json``
(``ml_fit_<date>_1e+06.json`` for ``--rows 1e6``), with the command, the machine, the thread
settings and the load average.

Run on one core::

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 \\
        .venv/bin/python benchmarks/bench_ml_fit.py [--rows 100000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import statistics
import tempfile
import time

import numpy as np

from _common import machine, save

from ratescale.stats.weakest_link import RateDependentWeakestLink, RateFunctions, StaticRVE

SIZES_UM = (50.0, 100.0, 200.0, 400.0)
RATES = (1.0, 1e3, 1e4, 1e5)
TRUTH = RateDependentWeakestLink(
    StaticRVE(l0=50e-6, m=30.0, p_gr=5e-4, mu=130e6, delta=26e6),
    RateFunctions(rate=list(RATES), l0=[50e-6, 50e-6, 60e-6, 1e3],
                  f=[1, 1.02, 1.2, 1.2], g=[1, 0.9, 0.5, 0.5], p=[1, 1.05, 1.3, 2.0],
                  q=[1, 0.99, 0.92, 0.85]))
#: Fraction of each rate's sample below the censoring stress.
CENSOR_QUANTILE = 0.92
_THREADS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def make_table(rows: int = 100_000, seed: int = 20261218):
    """(size_um, rate_per_s, strength_MPa, censored) arrays of ``rows`` specimens (16 cells)."""
    rng = np.random.default_rng(seed)
    per = max(rows // (len(SIZES_UM) * len(RATES)), 1)
    size, rate, strength, cens = [], [], [], []
    for r in RATES:
        x = np.stack([TRUTH.strength(d * 1e-6, r).sample(size=per, rng=rng) for d in SIZES_UM])
        limit = float(np.quantile(x, CENSOR_QUANTILE))
        size.append(np.repeat(SIZES_UM, per))
        rate.append(np.full(x.size, r))
        strength.append(np.minimum(x, limit).ravel() / 1e6)
        cens.append((x > limit).ravel())
    return (np.concatenate(size), np.concatenate(rate), np.concatenate(strength),
            np.concatenate(cens))


def write_csv(path: pathlib.Path, rows: int, seed: int = 20261218) -> pathlib.Path:
    """The synthetic table as a ``ratescale fit`` CSV (strengths to 0.01 kPa)."""
    d, r, s, c = make_table(rows, seed)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# SYNTHETIC DATA sampled from benchmarks/bench_ml_fit.py TRUTH\n")
        fh.write("size_um,rate_per_s,strength_MPa,censored\n")
        for row in zip(d, r, s, c.astype(int)):
            fh.write(f"{row[0]:g},{row[1]:g},{row[2]:.5f},{row[3]}\n")
    return path


def fit_once(csv: pathlib.Path, out: pathlib.Path) -> tuple[float, float, dict]:
    """One ``ratescale fit CSV --parameters ml --out OUT`` (the CLI's run_fit, reading the CSV
    and writing the model and the report): wall and CPU seconds, the model document."""
    from ratescale.cli.fit import run_fit

    start, cpu = time.perf_counter(), time.process_time()
    run_fit(str(csv), str(out), parameters="ml")
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return wall, cpu, json.loads(out.read_text())


def _parameters(doc: dict) -> dict:
    out = {f"static.{k}": float(v) for k, v in doc["static_rve"].items()}
    rf = doc["rate_functions"]
    for k in ("l0", "f", "g", "p", "q"):
        for rate, v in zip(rf["rate"], rf[k]):
            out[f"{k}@{rate:g}"] = float(v)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=float, default=1e5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=20261218)
    ap.add_argument("--no-save", action="store_true", help="print only, write no result file")
    args = ap.parse_args()
    rows = int(args.rows)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        csv = write_csv(tmp / "table.csv", rows, args.seed)
        times, cpus, params = [], [], []
        for i in range(args.repeat):
            wall, cpu, doc = fit_once(csv, tmp / f"m{i}.json")
            times.append(wall)
            cpus.append(cpu)
            params.append(_parameters(doc))
            print(f"run {i + 1}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
        spread = max(abs(p[k] / params[0][k] - 1.0) for p in params for k in p)
    mach = machine()
    print(f"ratescale fit --parameters ml, {rows} rows (16 cells), default bootstrap 20")
    print(f"median of {args.repeat}: {statistics.median(times):.1f} s wall "
          f"(runs {', '.join(f'{t:.1f}' for t in times)}), "
          f"{statistics.median(cpus):.1f} s CPU; {mach['cpu']}, {mach['cores']} cores")
    if args.no_save:
        return
    # results/ml_fit_<date>.json for the default 1e5 rows, ml_fit_<date>_1e+06.json etc.
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    name = f"ml_fit_{date}" + ("" if rows == 100_000 else f"_{rows:.0e}")
    path = save(name, {"rows": rows, "cells": len(SIZES_UM) * len(RATES),
                       "censored_fraction": round(1.0 - CENSOR_QUANTILE, 3),
                       "threads": {k: os.environ.get(k) for k in _THREADS},
                       "median_wall_s": statistics.median(times), "wall_s": times,
                       "median_cpu_s": statistics.median(cpus), "cpu_s": cpus,
                       "repeat_parameter_spread": spread, "parameters": params[0]})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
