"""Held-out sizes: today's calibration against the joint-fit variants, on the shipped grid.

Fits on some sizes of ``validation/paper/store`` (5 sizes x 10 rates x 70 realizations) and
compares with the sizes it did not see, cell by cell, with the same judge for every variant
(:class:`ratescale.stats.holdout.HeldOutCheck`):

* case A: train 50-400 um, test 800 um;
* case B: train 50-200 um, test 400 and 800 um;
* case C (sensitivity, grip bias at 50 um): train 100-400 um, test 800 um.

Variants: today's ``ratescale fit`` (``held_out_check``, parameters ``mean`` and ``ml``) and the
presets of :func:`ratescale.stats.joint_fit.presets` (the paper's nesting with smooth rate
functions, with and without the field-correlated bundle; the bundle-of-chains structure;
WLS of means and stds, means only, maximum likelihood). Each prints one table per case (per
rate and test size: mean error %, in SE of the held-out mean, std ratio, whether the 95 %
intervals contain the held-out mean and std, the mean interval's half-width) and a summary
row, then the full-grid calibration time of each joint variant (one thread) and the profile
interval of l0s of the recommended one. Writes ``benchmarks/results/heldout_<date>.json``.

Run: ``.venv/bin/python benchmarks/heldout_variants.py [--variants a,b] [--cases A,B,C]
[--no-today]``. One thread (BLAS pinned).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import save  # noqa: E402

from ratescale.campaign.store import open_store  # noqa: E402
from ratescale.stats.holdout import held_out_check  # noqa: E402
from ratescale.stats.joint_fit import held_out_joint, joint_fit, presets, profile_l0s  # noqa: E402

from ratescale.stats.strength_table import table_from_store  # noqa: E402

STORE = pathlib.Path(__file__).resolve().parents[1] / "validation" / "paper" / "store"
UM = 1e-6
CASES = {"A": ([50, 100, 200, 400], [800]),
         "B": ([50, 100, 200], [400, 800]),
         "C": ([100, 200, 400], [800])}
RECOMMENDED = "chains"
TARGETS = {"A": {"worst_mean_error": 0.015, "std_ratio": (0.75, 1.33), "covered": 18,
                 "half_width": 0.03},
           "B": {"worst_mean_error": 0.03, "std_ratio": (0.65, 1.5), "covered": 17}}


def _threads_one():
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(1)
    except ImportError:  # pragma: no cover
        return None


def _table_rows(check) -> list[str]:
    rows = ["| rate (1/s) | D (um) | mean (MPa) | pred (MPa) | err % | err/SE | std ratio | "
            "mean in | std in | half-width % |", "|---|---|---|---|---|---|---|---|---|---|"]
    for c in check.cells:
        rows.append(f"| {c.rate_per_s:g} | {c.size_m / UM:g} | {c.mean_pa / 1e6:.2f} | "
                    f"{c.predicted_mean_pa / 1e6:.2f} | {100 * c.mean_error:+.2f} | "
                    f"{c.mean_error_se:+.1f} | {c.std_ratio:.2f} | {_yn(c.mean_covered)} | "
                    f"{_yn(c.std_covered)} | {100 * c.mean_half_width:.2f} |")
    return rows


def _yn(v):
    return "-" if v is None else ("yes" if v else "NO")


def _summary(check, at_size=None) -> dict:
    """The judge's summary, over all test cells or the cells of one size."""
    from ratescale.stats.holdout import HeldOutCheck

    if at_size is not None:
        cells = tuple(c for c in check.cells if abs(c.size_m - at_size) < 1e-9 * at_size)
        check = HeldOutCheck(check.train_sizes_m, (at_size,), check.parameters, cells)
    return check.summary()


def _summary_row(name, s, seconds, loso=None, meets=None) -> str:
    hw = s["mean_half_width"]
    lo = "-" if loso is None else f"{100 * loso:.2f}"
    ok = "-" if meets is None else ("yes" if meets else "no")
    return (f"| {name} | {100 * abs(s['worst_mean_error']):.2f} "
            f"({s['worst_mean_error_at']['rate_per_s']:g}/s) | {s['std_ratio_min']:.2f}-"
            f"{s['std_ratio_max']:.2f} | {s['intervals_containing']}/{s['intervals_judged']} | "
            f"{'-' if hw is None else f'{100 * hw:.2f}'} | {lo} | {ok} | {seconds:.1f} |")


def _meets(case, s) -> bool | None:
    t = TARGETS.get(case)
    if t is None:
        return None
    ok = (abs(s["worst_mean_error"]) <= t["worst_mean_error"]
          and t["std_ratio"][0] <= s["std_ratio_min"] and s["std_ratio_max"] <= t["std_ratio"][1]
          and s["intervals_containing"] >= t["covered"])
    if "half_width" in t:
        ok = ok and s["mean_half_width"] is not None and s["mean_half_width"] <= t["half_width"]
    return bool(ok)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", default=",".join(presets()))
    ap.add_argument("--cases", default="A,B,C")
    ap.add_argument("--no-today", action="store_true", help="skip today's calibration")
    ap.add_argument("--no-profile", action="store_true")
    args = ap.parse_args()
    limiter = _threads_one()
    warnings.simplefilter("ignore")
    started = time.perf_counter()
    table = table_from_store(open_store(STORE))
    names = [v for v in args.variants.split(",") if v]
    pre = presets()
    out = {"store": str(STORE.relative_to(STORE.parents[2])), "specimens": len(table),
           "targets": {k: {kk: vv for kk, vv in v.items()} for k, v in TARGETS.items()},
           "cases": {}, "full_grid": {}, "recommended": RECOMMENDED}
    for case in [c for c in args.cases.split(",") if c]:
        train_um, test_um = CASES[case]
        train, test = [d * UM for d in train_um], [d * UM for d in test_um]
        print(f"\n## Case {case}: train {', '.join(map(str, train_um))} um -> test "
              f"{', '.join(map(str, test_um))} um\n")
        results = {}
        runs = [] if args.no_today else [("today-mean", None), ("today-ml", None)]
        runs += [(n, pre[n]) for n in names]
        for name, opts in runs:
            t0 = time.perf_counter()
            if opts is None:
                check = held_out_check(table, train, test, parameters=name.split("-")[1])
                extra = {}
            else:
                check, ex = held_out_joint(table, train, test, opts, label=name)
                fit = ex["fit"]
                extra = {"fit_seconds": ex["fit_seconds"],
                         "model_form_seconds": ex["model_form_seconds"],
                         "fit": fit.summary(), "budgets": ex["budgets"],
                         "model_form": None if ex["model_form"] is None else {
                             "left_out_size_m": ex["model_form"].left_out_size,
                             "mean_log_error": ex["model_form"].mean_log_error.tolist(),
                             "std_log_error": ex["model_form"].std_log_error.tolist(),
                             "mean_band_sd": np.sqrt(ex["model_form"].mean_var).tolist(),
                             "std_band_sd": np.sqrt(ex["model_form"].std_var).tolist()}}
                if ex["model_form"] is not None:
                    # what the training sizes alone say: rms of the log errors of the means at
                    # the left-out largest training size, over the rates
                    extra["loso_rms"] = float(np.sqrt(np.mean(
                        ex["model_form"].mean_log_error ** 2)))
            seconds = time.perf_counter() - t0
            s_all = check.summary()
            s_800 = _summary(check, 800 * UM)
            results[name] = {"seconds": seconds, "summary": s_all, "summary_800um": s_800,
                             "meets_targets": _meets(case, s_800), **extra,
                             "cells": [c.to_dict() for c in check.cells]}
            print(f"### {name} ({seconds:.1f} s)\n")
            print("\n".join(_table_rows(check)))
            print()
        print(f"### Case {case} summary (cells at 800 um; the judge's numbers)\n")
        print("| variant | worst abs mean error % | std ratio | intervals containing | mean "
              "half-width % | LOSO rms mean err % (training only) | meets targets | run s |")
        print("|---|---|---|---|---|---|---|---|")
        for name, r in results.items():
            print(_summary_row(name, r["summary_800um"], r["seconds"], r.get("loso_rms"),
                               r["meets_targets"]))
        if len(CASES[case][1]) > 1:
            print(f"\nall test sizes ({', '.join(map(str, test_um))} um):\n")
            for name, r in results.items():
                print(_summary_row(name, r["summary"], r["seconds"], r.get("loso_rms")))
        out["cases"][case] = {"train_um": train_um, "test_um": test_um, "variants": results}
    print("\n## Calibration of the whole grid (all 5 sizes), one thread\n")
    print("| variant | objective value | parameters | seconds | l0s (um) |")
    print("|---|---|---|---|---|")
    for name in names:
        fit = joint_fit(table, pre[name])
        out["full_grid"][name] = fit.summary()
        print(f"| {name} | {fit.objective:.1f} | {len(fit.names)} | {fit.seconds:.2f} | "
              f"{fit.model.l0s / UM:.2f} |")
        if name == RECOMMENDED and not args.no_profile:
            t0 = time.perf_counter()
            prof = profile_l0s(fit)
            out["full_grid"][name]["profile_l0s"] = {
                "l0s_m": prof.l0s.tolist(), "objective": prof.objective.tolist(),
                "interval_m": list(prof.interval), "scaled_interval_m": list(prof.scaled_interval),
                "seconds": time.perf_counter() - t0}
            print(f"|   profile l0s 95 %: [{prof.interval[0] / UM:.2f}, "
                  f"{prof.interval[1] / UM:.2f}] um (scaled by chi2/dof: "
                  f"[{prof.scaled_interval[0] / UM:.2f}, {prof.scaled_interval[1] / UM:.2f}]); "
                  f"{time.perf_counter() - t0:.1f} s | | | |")
    out["total_seconds"] = time.perf_counter() - started
    out["threads"] = "1 (OMP/OPENBLAS/MKL pinned" + (", threadpoolctl)" if limiter else ")")
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    path = save(f"heldout_{date}", out)
    print(f"\nwritten {path} ({out['total_seconds']:.0f} s in all)")


if __name__ == "__main__":
    main()
